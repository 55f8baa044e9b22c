"""A run's output folder: the files a run writes there, who owns the folder, and its lock.

A run owns its folder (docs/cases.md, "The output folder"): it refuses a folder holding the
results of another case (unless ``force``), holds an exclusive ``flock`` on the folder for as
long as it writes, and removes what an earlier run wrote (only :data:`RUN_FILES` and
:data:`RUN_DIRS`) before it writes its own.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tomllib
from pathlib import Path

from master.errors import CaseError
from master.files import check_creatable
from master.pictures.inputs import INPUTS_FILE
from master.pictures.scene import GEOMETRY_FILE

#: what a run writes into its folder: removed when a run takes the folder, so that no file
#: of an earlier run stays beside the new results
RUN_FILES = (
    "timeseries.csv",
    "realtime.csv",
    "timeseries.raw",
    "timeseries.filtered.raw",
    "timeseries.tmp",
    "fields.csv",
    "summary.json",
    "summary.json.tmp",
    "case.toml",
    GEOMETRY_FILE,
    INPUTS_FILE,
    "contact_force.png",
    "head_displacement.png",
    "psd.png",
    "wires.png",
    "uplift.png",
    "contact_force_pantographs.png",
    "contact_force_histogram.png",
    "animation.mp4",
    "animation.gif",
    "report.html",
    "report.html.tmp",
)
RUN_DIRS = ("ssp",)


def check_out(out: Path) -> None:
    """CaseError where ``out`` cannot be the output folder: a file, below a file, or in a
    folder this user cannot write to (checked with os.access; nothing is created)."""
    if out.exists() and not out.is_dir():
        raise CaseError(f"output folder {str(out)!r}: it is a file, not a folder")
    check_creatable(out, "output folder")


def check_owner(out: Path, name: str, force: bool) -> None:
    """CaseError where ``out`` holds the results of another case (its ``case.toml`` names
    another case, or there are results without a readable one) and ``force`` is not set."""
    if force or not out.is_dir():
        return
    case_file = out / "case.toml"
    other: str | None = None
    if case_file.is_file():
        try:
            other = str(tomllib.loads(case_file.read_text(encoding="utf-8")).get("name", "?"))
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
            other = "?"
    elif any((out / f).exists() for f in RUN_FILES):
        other = "?"
    if other is not None and other != name:
        which = "an unknown case" if other == "?" else f"case {other!r}"
        raise CaseError(
            f"output folder {str(out)!r} holds the results of {which}, not of {name!r}; "
            "give --force to replace them, or another --out"
        )


class FolderLock:
    """An exclusive ``flock`` on the output folder itself (no lock file) for as long as a run
    writes into it; released when the run ends or its process dies. Where flock is missing
    (not POSIX), no lock."""

    def __init__(self, folder: Path):
        self.fd: int | None = None
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX
            return
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise CaseError(
                f"output folder {str(folder)!r} is in use by another run (it holds the "
                "folder's lock); wait for it to end or choose another --out"
            ) from None
        self.fd = fd

    def release(self) -> None:
        if self.fd is not None:
            os.close(self.fd)  # closing the descriptor releases the flock
            self.fd = None


def clear(out: Path) -> None:
    """Remove what an earlier run wrote into ``out`` (only the files a run writes)."""
    for name in RUN_FILES:
        (out / name).unlink(missing_ok=True)
    for name in RUN_DIRS:
        if (out / name).is_dir():
            shutil.rmtree(out / name)


@contextlib.contextmanager
def taken(out: Path, name: str, force: bool):
    """The output folder made and held (:class:`FolderLock`) for the duration, checked again
    under the lock (another run may have taken it since the checks) and cleared of an
    earlier run's files: how ``run``, ``serve`` and ``rig`` take their folder, after every
    check of their input."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        lock = FolderLock(out)
    except OSError as err:
        raise CaseError(f"output folder {str(out)!r} cannot be made: {err.strerror}") from None
    try:
        check_owner(out, name, force)
        clear(out)
        yield
    finally:
        lock.release()
