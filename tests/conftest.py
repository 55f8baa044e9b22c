"""Shared test set-up: the FMUs, built once per session, and the rule that tests using them
are marked ``fmu``.

The test process loads many FMU instances and ends normally: pythonfmu 0.7.0's exit-time
write into freed memory, which aborted such processes now and then, is ordered away by the
FMUs' C loader (docs/fmi.md), and tests/test_master.py checks that such processes exit
cleanly."""

import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent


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
