"""What an FMU's Python needs from the host, checked first (each adapter script imports this
module before anything else): a pythonfmu FMU runs in the host's interpreter (docs/fmi.md), so
numpy and scipy must be installed where the host runs. Where one is missing the FMU cannot be
instantiated, and the ImportError raised here says so in one line, with the fix; the C loader
puts pythonfmu's report of it through the host's logger (fmus/native/loader.c)."""

from __future__ import annotations

import importlib

#: the packages every FMU imports, and what the check imports of each
REQUIRED = {"numpy": "numpy", "scipy": "scipy.linalg"}


def check(required: dict[str, str] = REQUIRED) -> None:
    """ImportError naming the missing packages, the Python and the fix, where any is missing."""
    import sys

    missing = []
    for package, module in required.items():
        try:
            importlib.import_module(module)
        except ImportError as err:
            missing.append(f"{package} ({err})")
    if missing:
        raise ImportError(
            f"this FMU needs {', '.join(required)} in the Python that runs it ({sys.executable}, "
            f"Python {sys.version.split()[0]}), which lacks {'; '.join(missing)}: install them "
            f"there (pip install {' '.join(required)})"
        )


check()
