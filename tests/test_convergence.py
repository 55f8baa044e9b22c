"""The convergence study (master/studies/convergence.py): its order, extrapolation and error
estimates against sequences of known order, and one small study through the command line."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from master.studies.convergence import SAFETY, estimate


@pytest.mark.parametrize("order", [1.0, 2.0, 3.0])
def test_estimate_recovers_a_known_order(order):
    """f(h) = 7 + 3 h^p on h = 1, 1/2, 1/4, 1/8: the order p, the limit 7, the error of the
    coarsest grid 3 and the grid convergence index of the finest (1.25 times its true error,
    exactly, when the order is exact)."""
    values = [7.0 + 3.0 * h**order for h in (1.0, 0.5, 0.25, 0.125)]
    est = estimate(values)
    assert est["monotone"]
    assert est["order"] == pytest.approx(order, rel=1e-9)
    assert est["extrapolated"] == pytest.approx(7.0, abs=1e-9)
    assert est["error_default"] == pytest.approx(3.0, rel=1e-9)
    assert est["error_finest"] == pytest.approx(SAFETY * 3.0 * 0.125**order, rel=1e-9)


def test_estimate_does_not_extrapolate_oscillating_values():
    """Differences of changing sign (not in the asymptotic range): no order, no extrapolated
    value; the error of the case's grid is bounded by the spread of the levels."""
    est = estimate([10.0, 12.0, 11.0, 11.6])
    assert not est["monotone"] and est["order"] is None and est["extrapolated"] is None
    assert est["error_default"] == pytest.approx(2.0)
    assert est["error_finest"] == pytest.approx(0.6)


def test_estimate_of_a_converged_statistic():
    est = estimate([0.0, 0.0, 0.0])
    assert est["error_default"] == 0.0 and est["error_finest"] == 0.0


@pytest.mark.fmu
@pytest.mark.slow
def test_convergence_command_on_a_short_ls_case(all_fmus, tmp_path):
    """Three grids and dt / 2 alone of a short LS run: convergence.json with a value per level
    for every statistic, the levels' dx and dt halved together, the runs' folders, the table,
    a figure per statistic; the levels' runs are ordinary runs whose summaries hold the
    values the table gives."""
    out = tmp_path / "conv"
    env = {"PANTOCAT_FMU_DIR": str(all_fmus)}
    import os

    r = subprocess.run(
        [sys.executable, "-m", "master", "convergence", "thesis-tc1-ls", "--out", str(out),
         "--set", "simulation.t_end=0.6", "--set", "simulation.analysis_window=[0.2, 0.6]",
         "--set", "catenary.spans=4", "--set", "catenary.start_position=90.0"],
        capture_output=True, text=True, env=dict(os.environ, **env), cwd=tmp_path,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    res = json.loads((out / "convergence.json").read_text())
    assert [(lv["dx"], lv["dt"]) for lv in res["levels"]] == [
        (0.4, 7e-4), (0.2, 3.5e-4), (0.1, 1.75e-4), (0.4, 3.5e-4)
    ]  # fmt: skip
    for key, est in res["statistics"].items():
        assert len(est["values"]) == 3, key
        assert (out / f"convergence_{key}.png").stat().st_size > 5000
    s = json.loads((out / "dx0.1-dt0.000175" / "summary.json").read_text())
    assert res["statistics"]["std"]["values"][2] == s["contact_force"]["std"]
    assert "| standard deviation [N] |" in r.stdout
