"""The study commands (compare, validate, report) on shortened runs: they run end to end
through the FMUs and write JSON files of the documented schema."""

import json
import re
from pathlib import Path

import numpy as np
import pytest

from master.post import EN50318_RANGES
from tests.cli_helpers import cli

REPO = Path(__file__).resolve().parent.parent
QUANTITIES = ("mean", "std", "stat_max", "stat_min", "max", "min", "uplift_mm", "loss_percent")


def _cli(args, fmu_dir, cwd):
    return cli(args, cwd, fmu_dir)


@pytest.fixture(scope="session")
def fmus(all_fmus):
    return all_fmus


@pytest.mark.fmu
def test_compare_schema(fmus, tmp_path):
    """`compare` on a 1.5 s TC2: compare.json has the fits (finite, <= 1), both wall times and
    the figures; the LS reference starts at the SS's position relative to the masts."""
    out = tmp_path / "cmp"
    r = _cli(
        ["compare", "thesis-tc2", "--out", str(out), "--set", "simulation.t_end=1.5"],
        fmus,
        tmp_path,
    )
    assert r.returncode == 0, r.stderr
    res = json.loads((out / "compare.json").read_text())
    assert res["fit"]["head_displacement"] > 0.5
    assert res["summary"]["LS"]["formulation"] == "LS"
    assert res["ls_spans"] == 16
    for name in (
        "head_displacement.png",
        "contact_force.png",
        "psd.png",
        "contact_wire_fit.png",
        "wires.png",
    ):
        assert (out / name).stat().st_size > 0
    ss = json.loads((out / "SS" / "summary.json").read_text())
    ls = json.loads((out / "LS" / "summary.json").read_text())
    assert ss["steps"] == ls["steps"]
    assert res["wall_time_s"] == {"SS": ss["wall_time_s"], "LS": ls["wall_time_s"]}
    # the fits are eq. (4.1), normalised, of the two runs' time series (written out here)
    series = {
        f: np.genfromtxt(out / f / "timeseries.csv", delimiter=",", names=True)
        for f in ("SS", "LS")
    }
    for key, col in (
        ("head_displacement", "head_displacement"),
        ("contact_force", "contact_force_filtered"),
    ):
        x, ref = series["SS"][col], series["LS"][col]
        expected = 1.0 - np.sum((x - ref) ** 2) / np.sum((ref - ref.mean()) ** 2)
        assert res["fit"][key] == pytest.approx(expected, rel=1e-9, abs=1e-12), key
    # the same position relative to the masts: the LS pantograph starts at 2 spans + 30 m
    ls_case = (out / "LS" / "case.toml").read_text()
    assert "start_position = 150.0" in ls_case
    # the reference keeps its slackening droppers even though the thesis's SS has none
    assert "slack_droppers = false" not in ls_case
    assert "slack_droppers = false" in (out / "SS" / "case.toml").read_text()


def _parse_tables(stdout: str) -> dict:
    """`validate`'s printed tables: {"250 km/h, LS": {"rows": {quantity: (unit, lo, hi, value,
    result)}, "overall": (result, passed, total)}}, and the verdict line under "verdict"."""
    tables: dict = {}
    current = None
    for line in stdout.splitlines():
        if m := re.fullmatch(r"(\d+) km/h, (LS|SS):", line):
            current = tables[f"{m[1]} km/h, {m[2]}"] = {"rows": {}}
        elif m := re.fullmatch(r"overall: (PASS|FAIL) \((\d+)/(\d+) pass\)", line):
            current["overall"] = (m[1], int(m[2]), int(m[3]))
            current = None
        elif current is not None and (
            m := re.fullmatch(r"(\w+)\s+(N|mm|%)\s+(\S+) \.\. (\S+)\s+(\S+)\s+(PASS|FAIL)", line)
        ):
            current["rows"][m[1]] = (m[2], float(m[3]), float(m[4]), float(m[5]), m[6])
        elif line.endswith("en50318.json"):
            tables["verdict"] = line
    return tables


@pytest.mark.fmu
def test_validate_schema(fmus, tmp_path):
    """`validate en50318` on a shortened line (4 spans, 250 km/h): en50318.json holds, per speed
    and formulation, the eight quantities with the run's value (its summary.json), the
    standard's range and pass; the printed tables show the same numbers, PASS or FAIL per row
    and the count; the exit code is 0 only if every LS quantity passes."""
    out = tmp_path / "val"
    r = _cli(
        ["validate", "en50318", "--out", str(out), "--spans", "4", "--speed", "250"], fmus, tmp_path
    )
    res = json.loads((out / "en50318.json").read_text())
    assert set(res["250"]) == {"LS", "SS"}
    tables = _parse_tables(r.stdout)
    assert set(tables) == {"250 km/h, LS", "250 km/h, SS", "verdict"}, r.stdout
    for form in ("LS", "SS"):
        summary = json.loads((out / f"{form}-250" / "summary.json").read_text())
        values = dict(summary["contact_force"], uplift_mm=summary["uplift_at_support_max_mm"])
        table = tables[f"250 km/h, {form}"]
        assert list(table["rows"]) == list(QUANTITIES)
        for q in QUANTITIES:
            entry = res["250"][form][q]
            assert set(entry) == {"value", "range", "pass"}
            assert entry["value"] == values[q], (form, q)
            assert tuple(entry["range"]) == EN50318_RANGES["250"][q], (form, q)
            lo, hi = entry["range"]
            assert entry["pass"] == (lo <= entry["value"] <= hi)
            unit, t_lo, t_hi, t_value, result = table["rows"][q]
            assert unit == ("mm" if q == "uplift_mm" else "%" if q == "loss_percent" else "N")
            assert (t_lo, t_hi) == (lo, hi)
            # two decimals (a small non-zero value in e-notation, 3 significant digits)
            assert t_value == pytest.approx(entry["value"], abs=0.005, rel=5e-3), (form, q)
            assert result == ("PASS" if entry["pass"] else "FAIL"), (form, q)
        n_pass = sum(res["250"][form][q]["pass"] for q in QUANTITIES)
        assert table["overall"] == ("PASS" if n_pass == 8 else "FAIL", n_pass, 8)
    ls_pass = all(res["250"]["LS"][q]["pass"] for q in QUANTITIES)
    assert res["all_ls_pass"] == ls_pass
    assert r.returncode == (0 if ls_pass else 1), r.stderr
    assert tables["verdict"] == (
        ("every LS quantity passes" if ls_pass else "some LS quantities fail")
        + f"; results in {out}/en50318.json"
    )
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
    for text in (
        "mean contact force",
        "fit SS vs LS, head displacement",
        "fit SS vs LS, contact force 0-20 Hz",
        "PSD peak, span passing",
        "PSD peak, droppers",
        "runtime of the run (10 s simulated), SS",
        "runtime of the run (10 s simulated), LS",
        "TC3",
        "crossover",
        "Why ours differs",
    ):
        assert text in md, text
    for link in ("tc1/head_displacement.png", "tc2/contact_wire_fit.png", "runtime_vs_spans.png"):
        assert (out / link).stat().st_size > 0
    rep = json.loads((out / "report.json").read_text())
    assert sorted(int(k) for k in rep["runtime_study"]["ls_us"]) == list(range(1, 17))
    assert len(rep["table"]) == 11


@pytest.mark.parametrize(
    "speed, t_end, spans", [(250.0, 10.0, 16), (300.0, 10.0, 18), (350.0, 10.0, 20)]
)
def test_compare_sizes_its_reference_line_to_the_run(speed, t_end, spans):
    """The LS reference of `compare` is long enough for the run with a span to spare: 16 spans
    at 250 km/h for 10 s (the thesis's line), more above (a 10 s compare at 300 km/h failed on
    a line of 16 spans, 960 m, which the pantograph starting at 150 m leaves after 9.7 s)."""
    from master.case import load_case
    from master.studies.compare import ls_case

    eff = load_case("thesis-tc2", [f"catenary.speed_kmh={speed}", f"simulation.t_end={t_end}"])
    ls = ls_case(eff)
    start, n = ls.catenary["start_position"], ls.catenary["spans"]
    assert n == spans
    assert start + speed / 3.6 * t_end + 60.0 <= n * 60.0


@pytest.mark.fmu
@pytest.mark.slow
def test_envelope_ls_reference_is_an_fmu_run(all_fmus, tmp_path, monkeypatch):
    """The speed envelope's EN 50318 LS statistics (in-process cores) are those of the FMU run
    of the same case (to round-off): validate's reference case with more line behind its
    start; and its rows hold a fit and a relative difference per statistic."""
    from master.run import run_case
    from master.studies.accuracy import ENVELOPE_STATISTICS, envelope_en_ls, envelope_study

    monkeypatch.setenv("PANTOCAT_FMU_DIR", str(all_fmus))
    res = envelope_study(tmp_path / "env", [250.0], cases=("EN50318",))
    (row,) = res["rows"]
    ls = envelope_en_ls(250.0)
    assert (ls.catenary["spans"], ls.catenary["start_position"]) == (14, 270.0)
    summary = run_case(ls, tmp_path / "ls", quiet=True)
    for key in ENVELOPE_STATISTICS:
        assert row["ls"][key] == pytest.approx(summary["contact_force"][key], rel=1e-7, abs=1e-6)
        assert row[f"rel_{key}"] == pytest.approx(
            (row["ss"][key] - row["ls"][key]) / abs(row["ls"][key])
        )
    assert 0.8 < row["fit_head_displacement"] <= 1.0 and row["v_over_c"] == pytest.approx(
        250.0 / 3.6 / 121.7, rel=0.01
    )
    assert (tmp_path / "env" / "envelope.png").stat().st_size > 10000


def test_validate_says_when_the_ss_is_outside_its_envelope():
    """The SS's table at a speed outside its validated envelope carries the envelope's line;
    the rows stay as they are (the parser reads them)."""
    from master.studies.validate import format_tables

    q = {"value": 30.0, "range": [0.0, 50.0], "pass": True}
    result = {"300": {"SS": {"std": q, "_run": {"envelope_warning": "v/c = 0.68 ... above 0.6"}},
                      "LS": {"std": q, "_run": {}}}}  # fmt: skip
    text = format_tables(result)
    assert "300 km/h, SS:\n(outside the SS's envelope: v/c = 0.68 ... above 0.6)" in text
    assert "envelope" not in text.split("300 km/h, LS:")[1]
    assert _parse_tables(text)["300 km/h, SS"]["rows"]["std"][3] == 30.0


@pytest.mark.fmu
@pytest.mark.slow
def test_validate_error_bars_are_the_convergence_study(fmus, tmp_path):
    """`validate en50318 --error-bars` (4 spans, 250 km/h): each quantity's error is the
    convergence study's estimate for the case's grid (its convergence.json), and the tables
    print it in a last column."""
    out = tmp_path / "val"
    r = _cli(["validate", "en50318", "--out", str(out), "--spans", "4", "--speed", "250",
              "--error-bars"], fmus, tmp_path)  # fmt: skip
    res = json.loads((out / "en50318.json").read_text())
    assert "numerical error" in r.stdout
    for form in ("LS", "SS"):
        conv = json.loads((out / f"convergence-{form}-250" / "convergence.json").read_text())
        for q in QUANTITIES:
            entry, est = res["250"][form][q], conv["statistics"][q]
            assert entry["error"] == est["error_default"], (form, q)
            assert entry["error_monotone"] == est["monotone"]
            # the error bar is never smaller than what halving dt alone moves
            dt_move = abs(est["dt_half_alone"] - est["values"][conv["case_level"]])
            assert entry["error"] >= dt_move - 1e-12
            assert (
                entry["error_dt"]
                == est["dt_dominated"]
                == (dt_move > 0 and entry["error"] == dt_move)
            )
            # the middle of the convergence study's levels is the validate run itself
            assert conv["case_level"] == 1 and conv["levels"][1]["dx"] == 0.1  # the default
            assert est["values"][1] == pytest.approx(entry["value"], rel=1e-12, abs=1e-12)
        assert f"+- {res['250'][form]['std']['error']:.2f}" in r.stdout


def test_assessment_table_with_error_column():
    from master.post.stats import format_assessment_table

    plain = format_assessment_table({"std": {"value": 30.0, "range": (26.0, 31.0), "pass": True}})
    assert "numerical error" not in plain
    text = format_assessment_table(
        {"std": {"value": 30.0, "range": (26.0, 31.0), "pass": True, "error": 0.5}}
    )
    assert text.splitlines()[0].endswith("numerical error")
    assert text.splitlines()[2].split() == [
        "std",
        "N",
        "26",
        "..",
        "31",
        "30.00",
        "PASS",
        "+-",
        "0.50",
    ]
