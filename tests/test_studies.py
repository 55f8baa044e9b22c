"""The study commands (compare, validate, report) on shortened runs: they run end to end
through the FMUs and write JSON files of the documented schema."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
QUANTITIES = ("mean", "std", "stat_max", "stat_min", "max", "min", "uplift_mm", "loss_percent")


def _cli(args, fmu_dir, cwd):
    env = dict(os.environ, PANTOCAT_FMU_DIR=str(fmu_dir))
    return subprocess.run([sys.executable, "-m", "master", *args], cwd=cwd, env=env,
                          capture_output=True, text=True)


@pytest.fixture(scope="module")
def fmus(all_fmus):
    return all_fmus


@pytest.mark.fmu
def test_compare_schema(fmus, tmp_path):
    """`compare` on a 1.5 s TC2: compare.json has the fits (finite, <= 1), both wall times and
    the figures; the LS reference starts at the SS's position relative to the masts."""
    out = tmp_path / "cmp"
    r = _cli(["compare", "thesis-tc2", "--out", str(out), "--set", "simulation.t_end=1.5"],
             fmus, tmp_path)
    assert r.returncode == 0, r.stderr
    res = json.loads((out / "compare.json").read_text())
    for key in ("head_displacement", "contact_force"):
        assert -10 < res["fit"][key] <= 1.0
    assert res["fit"]["head_displacement"] > 0.5
    assert res["wall_time_s"]["SS"] > 0 and res["wall_time_s"]["LS"] > 0
    assert res["summary"]["LS"]["formulation"] == "LS"
    assert res["ls_spans"] == 16
    for name in ("head_displacement.png", "contact_force.png", "psd.png",
                 "contact_wire_fit.png", "wires.png"):
        assert (out / name).stat().st_size > 0
    ss = json.loads((out / "SS" / "summary.json").read_text())
    ls = json.loads((out / "LS" / "summary.json").read_text())
    assert ss["steps"] == ls["steps"]
    # the same position relative to the masts: the LS pantograph starts at 2 spans + 30 m
    ls_case = (out / "LS" / "case.toml").read_text()
    assert "pantograph_position = 150.0" in ls_case
    # the reference keeps its slackening droppers even though the thesis's SS has none
    assert "slack_droppers = false" not in ls_case
    assert "slack_droppers = false" in (out / "SS" / "case.toml").read_text()


@pytest.mark.fmu
def test_validate_schema(fmus, tmp_path):
    """`validate en50318` on a shortened line (4 spans, 250 km/h): en50318.json holds, per speed
    and formulation, the eight quantities with value, range and pass; the exit code is 0 only
    if every LS quantity passes."""
    out = tmp_path / "val"
    r = _cli(["validate", "en50318", "--out", str(out), "--spans", "4", "--speed", "250"],
             fmus, tmp_path)
    res = json.loads((out / "en50318.json").read_text())
    assert set(res["250"]) == {"LS", "SS"}
    for form in ("LS", "SS"):
        for q in QUANTITIES:
            entry = res["250"][form][q]
            assert set(entry) == {"value", "range", "pass"}
            lo, hi = entry["range"]
            assert entry["pass"] == (lo <= entry["value"] <= hi)
    ls_pass = all(res["250"]["LS"][q]["pass"] for q in QUANTITIES)
    assert res["all_ls_pass"] == ls_pass
    assert r.returncode == (0 if ls_pass else 1), r.stderr
    assert "mean" in r.stdout and "PASS" in r.stdout or "FAIL" in r.stdout
    # the mean contact force of the reference model is its 120 N static force, within 5%
    assert res["250"]["LS"]["mean"]["value"] == pytest.approx(120.0, rel=0.05)


def test_validate_bad_spans(tmp_path):
    """An odd or too short line is refused with one line naming the limit."""
    r = _cli(["validate", "en50318", "--spans", "3"], tmp_path, tmp_path)
    assert r.returncode == 2 and "even and >= 4" in r.stderr


@pytest.mark.fmu
@pytest.mark.slow
def test_report_thesis_quick(fmus, tmp_path):
    """`report thesis --quick` (3 s runs) writes report.md with every row of the thesis's
    chapter-4 table (thesis value and ours), the reasons section, the figures it links, and
    report.json with the runtime-per-step study for 1..16 spans."""
    out = tmp_path / "rep"
    r = _cli(["report", "thesis", "--quick", "--out", str(out)], fmus, tmp_path)
    assert r.returncode == 0, r.stderr
    md = (out / "report.md").read_text()
    for text in ("mean contact force", "fit SS vs LS, head displacement",
                 "fit SS vs LS, contact force 0-20 Hz", "PSD peak, span passing",
                 "PSD peak, droppers", "runtime of the run (10 s simulated), SS",
                 "runtime of the run (10 s simulated), LS",
                 "TC3", "crossover", "Why ours differs"):
        assert text in md, text
    for link in ("tc1/head_displacement.png", "tc2/contact_wire_fit.png", "runtime_vs_spans.png"):
        assert (out / link).stat().st_size > 0
    rep = json.loads((out / "report.json").read_text())
    assert sorted(int(k) for k in rep["runtime_study"]["ls_us"]) == list(range(1, 17))
    assert len(rep["table"]) == 11
