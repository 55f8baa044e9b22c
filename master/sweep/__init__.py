"""Parameter sweeps on Dask (``python -m master sweep``): the sweep file, its runs (each a
``python -m master run`` process started by a Dask worker), the results table and plots;
everything is in :mod:`.runner`."""

from master.sweep.runner import (
    WALL_COLUMNS,
    Sweep,
    SweepError,
    builtin_sweeps,
    default_workers,
    expand_values,
    load_sweep,
    local_cluster,
    parse_sweep,
    run_sweep,
)

__all__ = [
    "WALL_COLUMNS",
    "Sweep",
    "SweepError",
    "builtin_sweeps",
    "default_workers",
    "expand_values",
    "load_sweep",
    "local_cluster",
    "parse_sweep",
    "run_sweep",
]
