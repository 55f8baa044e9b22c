"""Files in and out: TOML input, the run's raw stream, CSV records, ``fields.csv``, JSON.

Formats
-------
- CSV (``timeseries.csv``): a header line of column names (no ``#``), then one line per
  sample, every value as ``%.17g`` (17 significant digits: each float64 reads back bit for
  bit).
- Raw stream (``timeseries.raw``, while a run goes): the rows as float64, native byte order,
  ``ncols`` values a row, no header; appended a block of rows at a time, so a reader sees
  whole rows or none.
- ``fields.csv`` (written by the catenary FMU): ``time, pantograph_x``, then the carrier wire
  ``carrier@<x>`` and the contact wire ``contact@<x>`` at each node position ``x`` [m].
- JSON results are written whole or not at all (a temporary file renamed).
"""

from __future__ import annotations

import io
import json
import math
import os
import tomllib
from array import array
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from master.errors import CaseError

#: 17 significant digits: every double reads back bit for bit
FLOAT_FMT = "%.17g"
#: rows per write of the raw stream (~25 KB at 16 columns)
BLOCK_ROWS = 200
#: rows per write of a paced run (``run --realtime``): a write of BLOCK_ROWS rows of the 33
#: columns (53 kB) took longer than a 100 us step on this project's machine, and its step
#: missed its deadline every 200 steps; 8 rows (2 kB) take a few microseconds
PACED_BLOCK_ROWS = 8


# ------------------------------------------------------------------ TOML in
def read_toml(path: Path, what: str = "file", error: type[Exception] = CaseError) -> dict:
    """The TOML table of ``path``; ``error`` (a :class:`CaseError` by default) with one line
    naming the file and the problem where it is missing, unreadable or not valid TOML."""
    return parse_toml(read_text(path, what, error), f"{what} {str(path)!r}", error)


def parse_toml(text: str, where: str, error: type[Exception] = CaseError) -> dict:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise error(f"{where} is not valid TOML: {err}") from None


def read_text(path: Path, what: str, error: type[Exception] = CaseError) -> str:
    """The UTF-8 text of ``path``; ``error`` with one line where it is missing, a folder,
    unreadable or not UTF-8."""
    try:
        return Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise error(f"{what} {str(path)!r} does not exist") from None
    except (OSError, UnicodeDecodeError) as err:
        raise error(f"{what} {str(path)!r} cannot be read: {err}") from None


# ------------------------------------------------------------------ where files go
def check_creatable(path: Path, what: str, shown: Path | None = None) -> None:
    """CaseError where the folder ``path`` cannot be made or written: its nearest existing
    ancestor is a file, or this user cannot write there: os.access, then a nameless temporary
    file made and gone at once (for root, whom os.access allows everything, in /proc or /sys;
    nothing is left). ``shown``: the path the message names (default ``path``)."""
    import tempfile

    name = str(shown if shown is not None else path)
    probe = Path(path)
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise CaseError(f"{what} {name!r}: {str(probe)!r} is a file, not a folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise CaseError(f"{what} {name!r}: {str(probe)!r} is not writable")
    try:
        tempfile.TemporaryFile(dir=probe).close()
    except OSError as err:
        raise CaseError(
            f"{what} {name!r}: {str(probe)!r} is not writable ({err.strerror or err})"
        ) from None


def check_output_file(path: Path, what: str, suffix: str, magic: bytes | None = None) -> Path:
    """``path`` where a file ending in ``suffix`` (".png") can be written there, else
    CaseError in one line: a folder, another suffix, a folder that does not exist or is a
    file, a folder that cannot be written (:func:`check_creatable`), or (``magic``: the first
    bytes of such a file) an existing file that does not start with them, which is not
    replaced. Nothing is written."""
    path = Path(path)
    if path.is_dir():
        raise CaseError(
            f"{what} {str(path)!r} is a folder, not a file: give a file name (it must end in "
            f"{suffix})"
        )
    if path.suffix.lower() != suffix:
        raise CaseError(f"{what} {str(path)!r} must end in {suffix}")
    folder = path.parent
    if not folder.is_dir():
        why = "is a file, not a folder" if folder.exists() else "does not exist"
        raise CaseError(f"{what} {str(path)!r}: its folder {str(folder)!r} {why}")
    check_creatable(folder, what, shown=path)
    if magic is not None and path.exists():
        try:
            with open(path, "rb") as fh:
                head = fh.read(len(magic))
        except OSError as err:
            raise CaseError(f"{what} {str(path)!r} cannot be read ({err.strerror})") from None
        if head != magic:
            raise CaseError(
                f"{what} {str(path)!r} exists and is not a {suffix} file: it is not replaced; "
                "give another name, or remove it first"
            )
    return path


# ------------------------------------------------------------------ JSON out
def write_json(path: Path, data: dict) -> None:
    """``data`` as indented JSON at ``path``, there whole or not at all."""
    write_text(path, json.dumps(data, indent=2))


def make_folder(path: Path, what: str = "output folder") -> Path:
    """The folder ``path``, made where missing (with its parents); CaseError naming it where it
    cannot be (:func:`check_creatable`: a file in the way, no write permission) or making it
    fails, instead of an OSError from the first write."""
    check_creatable(path, what)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise CaseError(f"{what} {str(path)!r}: {err.strerror or err}") from None
    return path


def write_text(path: Path, text: str) -> Path:
    """``text`` (UTF-8) at ``path``, there whole or not at all: written to ``path.tmp`` and
    renamed over it (the temporary file removed where that fails)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


# ------------------------------------------------------------------ raw stream
class RawRecorder:
    """Appends recorded rows (``ncols`` floats each) to a raw float64 file, one ``write``
    every ``block`` rows; the file is the stream the output pipeline follows."""

    def __init__(self, path: Path, ncols: int, block: int = BLOCK_ROWS):
        self.path = Path(path)
        self.ncols = int(ncols)
        self._limit = self.ncols * int(block)
        self._buf = array("d")
        # None once closed
        self._fh: io.FileIO | None = open(  # noqa: SIM115 - closed in close()
            self.path, "wb", buffering=0
        )

    def record(self, row) -> None:
        buf = self._buf
        buf.extend(row)
        if len(buf) >= self._limit:
            assert self._fh is not None, "record after close"
            self._fh.write(buf)
            del buf[:]

    def record_block(self, rows: np.ndarray) -> None:
        """Append a block of rows (a C-contiguous 2-D float64 array of ``ncols`` columns)."""
        assert self._fh is not None, "record_block after close"
        if self._buf:
            self._fh.write(self._buf)
            del self._buf[:]
        self._fh.write(np.ascontiguousarray(rows, dtype=np.float64).tobytes())

    def close(self) -> None:
        if self._fh is not None:
            if self._buf:
                self._fh.write(self._buf)
                del self._buf[:]
            self._fh.close()
            self._fh = None


def read_raw(
    path: Path, ncols: int, columns: list[int], every: int = 1, chunk_rows: int = 4096
) -> np.ndarray:
    """Columns ``columns`` of every ``every``-th row of a raw file, read in chunks (the whole
    file is never in memory)."""
    out = []
    row_bytes = 8 * ncols
    start = 0  # index of the next row to read
    with open(path, "rb") as fh:
        while True:
            data = fh.read(row_bytes * chunk_rows)
            n = len(data) // row_bytes
            if n == 0:
                break
            block = np.frombuffer(data, dtype=np.float64, count=n * ncols).reshape(n, ncols)
            first = (-start) % every
            out.append(block[first::every][:, columns].copy())
            start += n
    return np.concatenate(out) if out else np.empty((0, len(columns)))


def read_raw_band(path: Path, ncols: int, column: int, size: int, chunk_rows: int = 4096):
    """(first row index of each bin, min, max) of one column of a raw file in bins of ``size``
    rows (a last partial bin is left out), read in chunks."""
    chunk_rows = max(size, chunk_rows // size * size)  # whole bins per chunk
    lo, hi = [], []
    row_bytes = 8 * ncols
    with open(path, "rb") as fh:
        while True:
            data = fh.read(row_bytes * chunk_rows)
            n = len(data) // row_bytes // size * size
            if n == 0:
                break
            y = np.frombuffer(data, dtype=np.float64, count=n * ncols).reshape(n, ncols)[:, column]
            blocks = y.reshape(-1, size)
            lo.append(blocks.min(axis=1))
            hi.append(blocks.max(axis=1))
            if len(data) < row_bytes * chunk_rows:
                break
    lo_all = np.concatenate(lo) if lo else np.empty(0)
    return np.arange(lo_all.size) * size, lo_all, np.concatenate(hi) if hi else np.empty(0)


# ------------------------------------------------------------------ CSV records
def check_names(names: Sequence[str]) -> list[str]:
    """Column names that round-trip through the CSV header; ValueError otherwise."""
    names = [str(n) for n in names]
    if not names:
        raise ValueError("need at least one column name")
    for n in names:
        if not n or n != n.strip() or any(c in n for c in ",\n\r\"'"):
            raise ValueError(
                f"column name {n!r} is not allowed: names must be non-empty, without "
                "surrounding spaces, commas, quotes or line breaks"
            )
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"duplicate column names: {', '.join(dup)}")
    return names


def read_timeseries_csv(path: Path | str) -> dict[str, NDArray[np.float64]]:
    """``{name: float64 array}`` of a CSV record, in the file's column order. A file with a
    header and no rows gives empty arrays. ValueError (one line naming the file and the row)
    for a file that is missing, not UTF-8 text, without a header, with a row of the wrong
    length (a file cut short) or a value that is not a number."""
    try:
        with open(path, encoding="utf-8") as fh:
            header = fh.readline().rstrip("\r\n")
            lines = [ln for ln in fh if ln.strip()]
    except (OSError, UnicodeDecodeError) as err:
        raise ValueError(f"{path} cannot be read: {err}") from None
    if not header:
        raise ValueError(f"{path}: no header line of column names")
    names = header.split(",")
    if not lines:
        return {n: np.empty(0) for n in names}
    for row, line in enumerate(lines, 1):
        if line.count(",") != len(names) - 1:
            raise ValueError(
                f"{path} row {row} has {line.count(',') + 1} values, the header "
                f"{len(names)}" + ("" if line.endswith("\n") else " (the file is cut short)")
            )
    try:
        data = np.loadtxt(lines, delimiter=",", dtype=float, ndmin=2)
    except ValueError as err:
        raise ValueError(f"{path} holds a value that is not a number ({err})") from None
    return {n: data[:, i].copy() for i, n in enumerate(names)}


def add_filtered_column(path: Path, filtered: np.ndarray) -> None:
    """Insert ``contact_force_filtered`` as the third column of the CSV at ``path`` (a new
    file renamed over the old one: the CSV is whole before and after)."""
    path = Path(path)
    tmp = path.with_suffix(".tmp")
    with open(path) as src, open(tmp, "w") as dst:
        head = src.readline().rstrip("\n").split(",")
        head.insert(2, "contact_force_filtered")
        dst.write(",".join(head) + "\n")
        for value, line in zip(filtered, src, strict=True):
            cells = line.rstrip("\n").split(",")
            cells.insert(2, f"{value:.17g}")
            dst.write(",".join(cells) + "\n")
    os.replace(tmp, path)


# ------------------------------------------------------------------ fields.csv
@dataclass(frozen=True)
class Fields:
    """Snapshots of both wires: ``time`` and ``pantograph_x`` (n_t), node positions ``x`` (n)
    [m], ``carrier`` and ``contact`` (n_t x n) vertical positions [m]; ``stitch_x`` (m) and
    ``stitch`` (n_t x m): the stitch wires' nodes (m = 0 on a line without them)."""

    time: np.ndarray
    pantograph_x: np.ndarray
    x: np.ndarray
    carrier: np.ndarray
    contact: np.ndarray
    stitch_x: np.ndarray
    stitch: np.ndarray


def fields_header(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(node positions [m], stitch-wire node positions [m]) of a ``fields.csv``, from its
    header: ``time, pantograph_x, carrier@X..., contact@X..., stitch@X...``; ValueError for a
    file that is not one."""
    with open(path) as fh:
        header = fh.readline().strip().split(",")
    kinds = [h.split("@")[0] for h in header[2:]]
    n = kinds.count("carrier")
    if (
        header[:2] != ["time", "pantograph_x"]
        or n == 0
        or kinds != ["carrier"] * n + ["contact"] * n + ["stitch"] * (len(kinds) - 2 * n)
    ):
        raise ValueError(
            f"{path} is not a fields file (time, pantograph_x, carrier@X..., contact@X..., "
            "stitch@X...)"
        )
    try:
        at = np.array([float(h.split("@")[1]) for h in header[2:]])
    except (IndexError, ValueError):
        raise ValueError(f"{path} has a malformed header (carrier@X columns)") from None
    return at[:n], at[2 * n :]


def read_fields(path: Path) -> Fields:
    """Every snapshot of a ``fields.csv``."""
    x, sx = fields_header(path)
    n, m = x.size, sx.size
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return Fields(data[:, 0], data[:, 1], x, data[:, 2 : 2 + n], data[:, 2 + n : 2 + 2 * n],
                  sx, data[:, 2 + 2 * n : 2 + 2 * n + m])  # fmt: skip


def iter_fields(path: Path, every: int = 1, t0: float = -math.inf, t1: float = math.inf):
    """The rows of a ``fields.csv`` one at a time, as (time, pantograph_x, w_carrier,
    w_contact, w_stitch): every ``every``-th row with t0 <= time <= t1, read line by line (a
    long file is never held whole). A last line cut short (a run killed while it wrote) ends
    the iteration; ValueError (naming the line) for any other row that is not one."""
    x, sx = fields_header(path)
    n = x.size
    width = 2 + 2 * n + sx.size
    with open(path) as fh:
        fh.readline()
        k = -1
        for number, line in enumerate(fh, 2):
            try:
                t = float(line.split(",", 1)[0])
                if t < t0:
                    continue
                if t > t1:
                    break
                k += 1
                if k % every:
                    continue
                vals = np.array(line.split(","), dtype=float)
            except ValueError:
                if not line.endswith("\n"):
                    break  # the last line, cut short
                raise ValueError(
                    f"{path} line {number} holds a value that is not a number"
                ) from None
            if vals.size != width:
                if line.endswith("\n"):
                    raise ValueError(
                        f"{path} line {number} has {vals.size} values, the header {width}"
                    )
                break
            yield (float(vals[0]), float(vals[1]), vals[2 : 2 + n], vals[2 + n : 2 + 2 * n],
                   vals[2 + 2 * n :])  # fmt: skip


def fields_times(path: Path) -> np.ndarray:
    """The times [s] of a ``fields.csv``'s rows, its first column alone (the rows are not
    parsed); ValueError naming a line whose time is not a number."""
    fields_header(path)
    out = []
    with open(path) as fh:
        fh.readline()
        for number, line in enumerate(fh, 2):
            try:
                out.append(float(line.split(",", 1)[0]))
            except ValueError:
                raise ValueError(f"{path} line {number}: its time is not a number") from None
    return np.array(out)


def read_snapshot(path: Path, time_s: float):
    """(time, pantograph_x, x, w_carrier, w_contact) of the ``fields.csv`` row nearest
    ``time_s``, read line by line up to it (a long file is not read whole)."""
    with open(path) as fh:
        fh.readline()
        best, best_dt = None, float("inf")
        for line in fh:
            t = float(line.split(",", 1)[0])
            if abs(t - time_s) < best_dt:
                best, best_dt = line, abs(t - time_s)
            elif t > time_s:
                break
    if best is None:
        raise ValueError(f"{path} has no snapshot")
    vals = np.array([float(v) for v in best.split(",")])
    x, _ = fields_header(path)
    n = x.size
    return vals[0], vals[1], x, vals[2 : 2 + n], vals[2 + n : 2 + 2 * n]
