"""The two kinds of failure the command line reports as one line (``master.cli``).

- :class:`CaseError`: bad input (a case, a key, a value, a file): exit code 2, and nothing
  written.
- :class:`CoSimError`: a run that started and failed (an FMU call failed, a build failed):
  exit code 1; what was computed so far is kept.
"""


class CaseError(ValueError):
    """A case that cannot run: the message says what is wrong and what is valid."""


class CoSimError(RuntimeError):
    """A failed FMU call: names the FMU, the call, the simulated time and the FMU's reason."""
