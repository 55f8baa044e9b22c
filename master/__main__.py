"""``python -m master``: the command line (:mod:`master.cli`); the process ends through
:func:`master.cli.hard_exit`, which says why."""

from master.cli import entry

entry()
