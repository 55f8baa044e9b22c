"""Shared test set-up.

The test process loads many pythonfmu FMU instances; pythonfmu 0.7.0's binary corrupts the heap
in that case and glibc may abort while the interpreter shuts down (see master/__main__.py).
The session's exit status is kept and the process ends with it through ``os._exit`` once pytest
has written its report, so that a crash in the interpreter's finalisation cannot turn a
passing run into a failing one (or the reverse)."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
_status = {}


@pytest.fixture(scope="session")
def all_fmus(tmp_path_factory):
    """All FMUs built once per session with the project's build command (in a subprocess)."""
    out = tmp_path_factory.mktemp("all_fmus")
    run = subprocess.run([sys.executable, "-m", "fmus.build", "--out", str(out)], cwd=REPO,
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr + run.stdout
    return out


def pytest_sessionfinish(session, exitstatus):
    _status["code"] = int(exitstatus)


def pytest_unconfigure(config):
    if "code" in _status:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_status["code"])
