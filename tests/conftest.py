"""Shared test set-up.

The test process loads many pythonfmu FMU instances; pythonfmu 0.7.0's binary corrupts the heap
in that case and glibc may abort while the interpreter shuts down (master.cli.hard_exit says
how often). The session's exit status is kept and the process ends with it through
``master.cli.hard_exit`` once pytest
has written its report, so that a crash in the interpreter's finalisation cannot turn a
passing run into a failing one (or the reverse)."""

import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
_status = {}


@pytest.fixture(scope="session")
def all_fmus(tmp_path_factory):
    """All FMUs, built once per session with the project's build command (in a subprocess, so
    that this process's sys.path and sys.modules stay untouched by the builder).

    This is the session's only FMU build: every test that needs the FMUs uses this folder (one
    that needs its own copy copies the files from here), and ``PANTOCAT_FMU_DIR`` points here
    for the rest of the session, so that runs in this process and in subprocesses find them
    instead of building into the per-user cache (``master.registry.ensure_fmus``)."""
    out = tmp_path_factory.mktemp("all_fmus")
    run = subprocess.run(
        [sys.executable, "-m", "fmus.build", "--out", str(out)],
        cwd=REPO,
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr + run.stdout
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("PANTOCAT_FMU_DIR", str(out))
        yield out


@pytest.fixture(autouse=True)
def _fmu_tests_use_the_session_fmus(request):
    """A test marked ``fmu`` gets the session's FMUs (and ``PANTOCAT_FMU_DIR``) even where it
    does not ask for the folder, e.g. one that calls ``ensure_fmus`` or starts ``python -m
    master run``. Module-scoped fixtures that run FMUs are set up before this one: they ask
    for ``all_fmus`` themselves."""
    if request.node.get_closest_marker("fmu") is not None:
        request.getfixturevalue("all_fmus")


def pytest_collection_modifyitems(config, items):
    """A test that uses the built FMUs is marked ``fmu``, so that the fast tier (``-m "not fmu
    and not slow"``) never builds them."""
    unmarked = [
        item.nodeid
        for item in items
        if "all_fmus" in getattr(item, "fixturenames", ())
        and item.get_closest_marker("fmu") is None
    ]
    if unmarked:
        raise pytest.UsageError(
            "tests that use the FMUs (all_fmus) must be marked "
            f"@pytest.mark.fmu: {', '.join(unmarked)}"
        )


def pytest_sessionfinish(session, exitstatus):
    _status["code"] = int(exitstatus)


def pytest_unconfigure(config):
    if "code" in _status:
        from master.cli import hard_exit

        hard_exit(_status["code"])
