"""``python -m master``: the command line (:mod:`master.cli`)."""

from master.cli import entry

entry()
