"""argparse ``type`` functions of the commands' options: a value that does not convert, is not
finite or is outside the option's range is refused while the command line is parsed, before
anything runs or is written, in one line that names the option, the value and the limit
(``error: --t-end: 'nan' must be ...``, :class:`master.cli.Parser`).

The limits that depend on several values together (a speed against the wave speed, a run's
end against its analysis window) are the cases' and the models' own checks, made by each
command before its first run.
"""

from __future__ import annotations

import argparse
import math


def option(convert, ok, must: str):
    """An argparse ``type``: ``convert(text)`` where that is ``ok``, else the usage error
    "'TEXT' must be MUST"."""

    def parse(text: str):
        try:
            value = convert(text)
        except ValueError:
            value = None
        if value is None or not ok(value):
            raise argparse.ArgumentTypeError(f"{text!r} must be {must}")
        return value

    return parse


def positive(what: str, most: float | None = None, note: str = ""):
    """A number > 0, finite or at most ``most``: ``what`` says of what ("a number of seconds"),
    ``note`` follows the limit in the message."""
    if most is None:
        must, ok = f"{what}, finite and > 0", lambda x: 0 < x < math.inf
    else:
        must, ok = f"{what} > 0 and at most {most:.15g}", lambda x: 0 < x <= most
    return option(float, ok, f"{must} {note}".rstrip())


def whole(what: str, least: int, most: int):
    """A whole number from ``least`` to ``most``: ``what`` says of what ("a number of spans")."""
    return option(int, lambda n: least <= n <= most, f"{what}, a whole number {least}-{most}")
