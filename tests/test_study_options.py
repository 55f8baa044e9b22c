"""The study commands refuse a bad option before their first run: one line ``error: ...``,
exit 2, nothing written, no FMU built (tests/cli_helpers.py). Every run entry point of the
studies raises here, so that a refusal that came only after a run started (or never) fails the
test at once instead of running the study."""

import pytest

from tests.cli_helpers import cli_in_process, refused


@pytest.fixture(autouse=True)
def no_study_runs(monkeypatch):
    """The studies' runs (the in-process couplings, the cost per step, the reflection
    table) raise: a test here never runs one."""
    import fmus.catenary.waves
    from master.studies import accuracy, cores, domain

    def ran(*args, **kwargs):
        raise AssertionError("a study run started before the input was checked")

    for name in ("run_coupled", "step_cost", "core_run"):
        monkeypatch.setattr(accuracy, name, ran)
    monkeypatch.setattr(cores, "core_run", ran)
    monkeypatch.setattr(domain, "ProcessPoolExecutor", ran)
    monkeypatch.setattr(fmus.catenary.waves, "reflection_table", ran)


def _refused_before_anything(tmp_path, args, words):
    fmu_dir, out = tmp_path / "no_fmus_needed", tmp_path / "out"
    refused(cli_in_process([*args, "--out", out], tmp_path, fmu_dir), *words)
    assert not out.exists() and not fmu_dir.exists()


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["accuracy", "--t-end", "0"], ["--t-end", "'0'", "> 0", "60"]),
        (["accuracy", "--t-end", "-1"], ["--t-end", "> 0"]),
        (["accuracy", "--t-end", "nan"], ["--t-end", "'nan'", "60"]),
        (["accuracy", "--t-end", "inf"], ["--t-end", "60"]),
        (["accuracy", "--t-end", "1e9"], ["--t-end", "60"]),
        (["accuracy", "--speeds", "250", "--t-end", "1e9"], ["--t-end", "60"]),
        (["accuracy", "--speeds", "250", "--domains", "0"], ["--domains", "'0'", "1-16"]),
        (["accuracy", "--speeds", "250", "--domains", "4.5"], ["--domains", "'4.5'", "whole"]),
        (["accuracy", "--speeds", "0"], ["--speeds", "'0'", "finite and > 0"]),
        (["accuracy", "--speeds", "250", "-100"], ["--speeds", "'-100'", "> 0"]),
    ],
)
def test_a_numeric_option_out_of_its_range_is_refused_while_parsing(tmp_path, args, words):
    """0, negative, nan, inf and huge values of the studies' numbers (before: a
    ZeroDivisionError, an IndexError, a ValueError or an OverflowError traceback, or a run
    without end): the option, the value and its limit, in argparse's refusal."""
    _refused_before_anything(tmp_path, args, [*words, "(pantocat accuracy --help)"])


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["accuracy", "--t-end", "1"], ["t_end = 1 s", "analysis window 2-10 s", "from 10 to"]),
        (["accuracy", "--t-end", "12"], ["t_end = 12 s", "LS reference", "from 10 to"]),
        (["accuracy", "--speeds", "250", "--t-end", "1"], ["TC1 at 250 km/h", "[2.0, 1.0]"]),
        (["accuracy", "--speeds", "250", "--t-end", "1", "--cases", "mixed-spans"],
         ["mixed-spans at 250 km/h", "analysis_window"]),
        (["accuracy", "--speeds", "250", "500"], ["TC1 at 500 km/h", "wave speed"]),
        (["accuracy", "--speeds", "250", "--cases", "TC1", "mixed-spans", "--t-end", "13",
          "--grid", "thesis"],
         ["mixed-spans at 250 km/h", "beyond the line"]),
        (["accuracy", "--domains", "4"], ["--domains needs --speeds"]),
        (["accuracy", "--speeds", "250", "900", "--domains", "4"], ["speed_kmh = 900", "wave"]),
        (["accuracy", "--speeds", "250", "--domains", "4", "--t-end", "0.5"],
         ["analysis_window", "[1.0, 0.5]"]),
    ],
)  # fmt: skip
def test_a_study_whose_runs_could_not_be_analysed_is_refused_before_the_first(
    tmp_path, args, words
):
    """A t_end that leaves the accuracy study's analysis window empty or its LS reference
    off its line, and a speed envelope where one (case, speed) pair's case would be refused
    (an empty window, a speed above the wave speed, a run beyond its line): refused before the
    first run, naming the pair (before: a traceback after the runs, or the pairs before it
    run first)."""
    _refused_before_anything(tmp_path, args, words)


@pytest.mark.parametrize(
    ("speed", "words"),
    [
        ("nan", ["speed_kmh = nan", "finite"]),
        ("inf", ["speed_kmh = inf", "finite"]),
        ("-1", ["speed_kmh = -1", ">= 0"]),
        ("1e9", ["wave speed"]),
        ("400", ["90 %"]),
    ],
)
def test_reflection_speed_is_the_ss_s_to_check(tmp_path, speed, words):
    """reflection --speed-kmh goes through the SS's own checks (before: a root finder's
    traceback, or a study of a negative speed)."""
    _refused_before_anything(tmp_path, ["reflection", "--speed-kmh", speed], words)


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["accuracy", "--t-end", "abc"], ["--t-end: 'abc' must be",
                                          "(pantocat accuracy --help)"]),
        (["accuracy", "--no-such-option"], ["--no-such-option", "unrecognized",
                                            "(pantocat accuracy --help)"]),
        (["convergence", "thesis-tc1", "--levels", "x"], ["--levels", "'x'",
                                                          "(pantocat convergence --help)"]),
        (["convergence"], ["required: case", "(pantocat convergence --help)"]),
        (["validate", "en50318", "--speed", "0"], ["--speed: invalid choice", "250.0, 300.0"]),
        (["validate", "--spans", "4"], ["required: standard", "(pantocat validate --help)"]),
        (["spacing", "--spacings"], ["--spacings: expected at least one argument"]),
        (["compare", "--set"], ["--set: expected one argument", "(pantocat compare --help)"]),
        (["report", "nosuch"], ["study: invalid choice: 'nosuch'", "(pantocat report --help)"]),
        (["serve", "thesis-tc1", "--port", "0", "--rig-timeout", "nan"],
         ["--rig-timeout: 'nan' must be", "(pantocat serve --help)"]),
        (["nosuch"], ["command: invalid choice: 'nosuch'", "(pantocat --help)"]),
        (["--verbose=3", "cases"], ["--verbose", "(pantocat --help)"]),
    ],
)  # fmt: skip
def test_a_usage_error_is_one_line(tmp_path, args, words):
    """argparse's own refusals (a type's, an unknown option, a missing argument or value, an
    invalid choice), of every command and the top parser: one line naming the option and
    what is wrong, with the command's --help to read, exit 2 (before: argparse's usage lines
    and ``pantocat CMD: error: argument ...``)."""
    _refused_before_anything(tmp_path, args, words)


def test_no_command_is_one_line(tmp_path):
    refused(cli_in_process([], tmp_path), "required: command", "(pantocat --help)")
