"""The fast tier's budget check (tests/conftest.py, FastTierBudget): a session that selects
exactly the fast tier prints what it took and fails when that is over the budget in
pyproject.toml; any other selection is not checked."""

import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
FAST = ["-m", "not fmu and not slow"]
#: each test runs pytest sessions of its own (2-4 s each, the kernels loaded in every one):
#: in the README's command, not in the tier they check
pytestmark = pytest.mark.slow


def _pytest(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-n", "0", "-p", "no:cacheprovider", *args,
         "tests/test_docs.py::test_every_block_is_known"],
        cwd=REPO, capture_output=True, text=True, timeout=300,
    )  # fmt: skip


def test_the_fast_tier_fails_past_its_budget():
    """Within the budget: exit 0 and the measure printed; over it (a budget of 1 ms): exit 1
    with a line saying so, although every test passed."""
    ok = _pytest(*FAST)
    assert ok.returncode == 0, ok.stdout[-2000:]
    assert "fast tier: " in ok.stdout and "FAILED fast tier" not in ok.stdout, ok.stdout
    over = _pytest(*FAST, "-o", "fast_tier_budget_s=0.001")
    assert over.returncode == 1, over.stdout[-2000:]
    assert "FAILED fast tier: " in over.stdout and "grew past its budget" in over.stdout
    assert "1 passed" in over.stdout


def test_another_selection_is_not_checked():
    other = _pytest("-m", "not fmu", "-o", "fast_tier_budget_s=0.001")
    assert other.returncode == 0, other.stdout[-2000:]
    assert "fast tier" not in other.stdout
