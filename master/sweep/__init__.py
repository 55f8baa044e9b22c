"""Parameter sweeps on Dask (``python -m master sweep``): the sweep file, the results table
and plots, the client (:mod:`.runner`); the runs, in warm worker processes (:mod:`.worker`)."""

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
