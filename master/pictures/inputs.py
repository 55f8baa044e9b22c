"""The record of the files a run read (``inputs.json`` in its folder): each input file's path
and content hash, written by the run when it starts, checked by whatever reads a finished
run's inputs again.

A run's folder holds what its pictures need of the run itself (``case.toml``, the geometry
record ``catenary_geometry.npz``), but ``case.toml`` names files outside it: the line file and
the CSV tables beside it (``supports_csv``, ``irregularity_csv``, :func:`fmus.catenary.line.
read_line`), a pantograph FMU given by path. Such a file edited after the run makes
``case.toml`` mean another run; :func:`check_line_files` refuses it (one line naming the file)
where a picture would read it, instead of drawing a run that never happened.

``inputs.json``: ``{"files": [{"key", "path", "sha256", "bytes"}, ...]}``, ``key`` the case's
key that named the file (``catenary.line_file``, ``catenary.line_file.irregularity_csv``,
``pantograph.model``, ``pantographs.2.model``), ``path`` absolute.
"""

from __future__ import annotations

import hashlib
import json
import tomllib
from pathlib import Path

from master.errors import CaseError

#: the run folder's record of its input files
INPUTS_FILE = "inputs.json"

#: the case key that names the line file (the other keys of the line's files start with it)
LINE_KEY = "catenary.line_file"

#: a line file's keys that name a CSV beside it (:func:`fmus.catenary.line.read_line`)
LINE_CSV_KEYS = ("supports_csv", "irregularity_csv")


def sha256(path: Path) -> str:
    """The file's SHA-256, hex."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def line_files(catenary: dict) -> list[tuple[str, Path]]:
    """(key, absolute path) of the files a case's ``[catenary]`` table makes the catenary
    read: its line file (a built-in one too; a path whether or not the file is there now) and
    the CSV tables it names beside it; none without a line file."""
    from fmus.catenary.line import builtin_lines

    line = catenary.get("line_file", catenary.get("line"))
    if not isinstance(line, str) or not line:
        return []
    path = builtin_lines().get(line) or Path(line).expanduser()
    path = path.resolve()
    files = [(LINE_KEY, path)]
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return files  # it names no more (reading it says why)
    for key in LINE_CSV_KEYS:
        name = data.get(key)
        if isinstance(name, str) and name:
            files.append((f"{LINE_KEY}.{key}", (path.parent / name).resolve()))
    return files


def input_files(case) -> list[tuple[str, Path]]:
    """(key, absolute path) of every file outside the run's folder that a run of ``case``
    reads: :func:`line_files` and each pantograph FMU given by path."""
    from master.registry import BUILTIN_PANTOGRAPHS

    files = line_files(case.catenary)
    for k, pan in enumerate(case.pantographs, 1):
        if pan.model not in BUILTIN_PANTOGRAPHS:
            key = "pantograph.model" if k == 1 else f"pantographs.{k}.model"
            files.append((key, Path(pan.model).resolve()))
    return files


def record(case) -> dict:
    """``inputs.json``'s content for a run of ``case``: each of :func:`input_files` that is a
    file, with its hash and size (read now: call it when the run reads them)."""
    files = []
    for key, path in input_files(case):
        if path.is_file():
            files.append(
                {"key": key, "path": str(path), "sha256": sha256(path),
                 "bytes": path.stat().st_size}
            )  # fmt: skip
    return {"files": files}


def read(run_dir: Path) -> dict[str, dict]:
    """The run's record, by key; CaseError (one line naming the file) where the folder has
    none or it is not one."""
    path = Path(run_dir) / INPUTS_FILE
    fix = "run the case again (it writes the record when it starts)"
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        entries = {e["key"]: e for e in data["files"]}
        if not all(isinstance(e.get("path"), str) and isinstance(e.get("sha256"), str)
                   for e in entries.values()):  # fmt: skip
            raise ValueError("an entry without a path or a sha256")
    except FileNotFoundError:
        raise CaseError(
            f"{path} is missing: the record of the files the run read (without it a changed "
            f"line file would be drawn as if the run had used it); {fix}"
        ) from None
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as err:
        why = err.strerror if isinstance(err, OSError) else f"not a record of inputs ({err})"
        raise CaseError(f"{path}: {why}; {fix}") from None
    return entries


def check_line_files(run_dir: Path, catenary: dict) -> None:
    """CaseError (one line naming the file) where a file that the ``[catenary]`` table of
    the run's ``case.toml`` makes the catenary read is not the one the run read: changed or
    gone since, or not in the run's record (case.toml edited to name another). Before the
    case is loaded: loading reads the line."""
    recorded = read(run_dir)
    named = dict(line_files(catenary))
    for key, path in named.items():
        was = recorded.get(key)
        if was is None or Path(was["path"]) != path:
            raise CaseError(
                f"{Path(run_dir) / 'case.toml'} names {key} = {str(path)!r}, the run read "
                f"{'none' if was is None else repr(was['path'])} ({INPUTS_FILE}): not the run's "
                "line; run the case again"
            )
        if not path.is_file() or sha256(path) != was["sha256"]:
            how = "is gone" if not path.is_file() else "has changed"
            raise CaseError(
                f"{path} ({key} of the run in {run_dir}) {how} since the run read it (its "
                f"{INPUTS_FILE}): the pictures would show a line the run did not simulate; "
                "put it back as the run read it, or run the case again"
            )
    for key, was in recorded.items():  # a file the run read that case.toml names no more
        if key.startswith(LINE_KEY) and key not in named:
            raise CaseError(
                f"{Path(run_dir) / 'case.toml'} names no {key}, the run read {was['path']!r} "
                f"({INPUTS_FILE}): case.toml or its line file was changed after the run; run "
                "the case again"
            )
