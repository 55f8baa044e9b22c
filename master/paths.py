"""Where the project writes what it builds: the FMUs and the compiled co-simulation loop.

Never into the package (an installed package may be read-only, and a checkout is not the
only place it runs from): into a per-user cache folder (platformdirs' ``user_cache_path``,
e.g. ``~/.cache/pantocat/<version>/`` on Linux), one per package version, or where the user
says:

- the FMUs: ``--fmu-dir DIR`` on the command line, else ``PANTOCAT_FMU_DIR``, else
  ``<cache>/fmus``;
- the compiled loop: ``<cache>/native`` (or a temporary folder where that is not writable).
"""

from __future__ import annotations

import os
from pathlib import Path

from master import __version__

#: set by ``--fmu-dir`` (master.cli): wins over the environment
_FMU_DIR: list[Path] = []


def cache_dir() -> Path:
    """This version's per-user cache folder (not created here)."""
    from platformdirs import user_cache_path

    return user_cache_path("pantocat", appauthor=False) / __version__


def set_fmu_dir(folder: Path | str | None) -> None:
    """Use ``folder`` for the FMUs in this process (``--fmu-dir``); None: the default again.
    Exported as ``PANTOCAT_FMU_DIR`` too, so that the processes a run or a sweep starts use
    the same FMUs."""
    _FMU_DIR.clear()
    if folder is not None:
        path = Path(folder).expanduser().resolve()
        _FMU_DIR.append(path)
        os.environ["PANTOCAT_FMU_DIR"] = str(path)


def fmu_dir() -> Path:
    """The folder of the built-in FMUs (see the module's docstring for the order)."""
    if _FMU_DIR:
        return _FMU_DIR[0]
    env = os.environ.get("PANTOCAT_FMU_DIR", "").strip()
    if env:
        return Path(env).expanduser()
    return cache_dir() / "fmus"


def native_dirs() -> list[Path]:
    """Folders to compile native helpers into, the first that is writable wins."""
    import tempfile

    return [cache_dir() / "native", Path(tempfile.gettempdir()) / f"pantocat-{__version__}"]


if __name__ == "__main__":  # ``python -m master.paths``: the FMU folder (build_fmus.sh)
    print(fmu_dir())
