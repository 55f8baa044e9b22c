"""Bad input is refused before anything is written (issue 13): one line ``error: <what>:
<why>``, exit code 2, no traceback, and an earlier result folder left byte for byte as it
was. One test per class of input; fuzz tests of the case loader, the ``--set`` parser and
:func:`master.run.prepare`."""

from __future__ import annotations

import datetime
import json
import math
import random
import zipfile
from pathlib import Path

import pytest
import tomli_w

from master.case import SIMULATION_KEYS, load_case
from master.errors import CaseError
from tests.cli_helpers import cli as _cli
from tests.cli_helpers import cli_in_process
from tests.cli_helpers import refused as _refused

REPO = Path(__file__).resolve().parent.parent
SHORT = ["--set", "simulation.t_end=0.3"]


def _tree(folder: Path) -> dict:
    """Every file under ``folder`` (relative path -> bytes)."""
    return {
        str(p.relative_to(folder)): p.read_bytes()
        for p in sorted(folder.rglob("*"))
        if p.is_file() and not p.is_symlink()
    }


# ------------------------------------------------------------------ no FMU needed
@pytest.fixture
def no_fmus(tmp_path):
    """An empty FMU folder: a test that reached the FMUs would build there (and take long)."""
    return tmp_path / "no_fmus_needed"


def _unreadable(tmp_path: Path, name: str) -> Path:
    """A file that cannot be read, also for root: a link to /proc/self/mem (EIO)."""
    if not Path("/proc/self/mem").exists():
        pytest.skip("needs /proc/self/mem")
    link = tmp_path / name
    link.symlink_to("/proc/self/mem")
    return link


@pytest.mark.parametrize("kind", ["directory", "not-utf-8", "unreadable", "missing"])
@pytest.mark.parametrize("command", ["run", "sweep"])
def test_unreadable_case_or_sweep_file(tmp_path, no_fmus, command, kind):
    """A case or sweep file that is a folder, not UTF-8, unreadable or missing."""
    path = tmp_path / "bad.toml"
    if kind == "directory":
        path.mkdir()
    elif kind == "not-utf-8":
        path.write_bytes(b'name = "\xff\xfe"\n')
    elif kind == "unreadable":
        path = _unreadable(tmp_path, "bad.toml")
    before = _tree(tmp_path)
    r = cli_in_process([command, str(path), "--out", str(tmp_path / "out")], tmp_path, no_fmus)
    _refused(r, "bad.toml")
    assert _tree(tmp_path) == before


@pytest.mark.parametrize(
    "text, words",
    [
        ('simulation = "abc"', ["simulation", "must be a table"]),
        ('catenary = "abc"', ["catenary", "must be a table"]),
        ("pantograph = 5", ["pantograph", "must be a table"]),
        ("simulation = [1, 2]", ["simulation", "must be a table", "[1, 2]"]),
        ('[pantograph]\nvariables = "x"', ["pantograph.variables", "table of names"]),
        ("[pantograph.variables]\nforce = 'F'", ["force", "not an interface variable"]),
        ("[pantograph]\nmodel = 3", ["pantograph.model", "must be a string"]),
        ("[pantograph]\nparameter_set = [1]", ["parameter_set", "must be a string"]),
        ("description = 5", ["description", "must be a string"]),
        ("[simulation]\nfields_interval = -0.1", ["fields_interval", ">= 0"]),
        ("[simulation]\nsnapshot_time = -1.0", ["snapshot_time", ">= 0"]),
        ("[simulation]\nt_end = true", ["t_end", "finite number"]),
        ("[simulation]\nt_end = nan", ["t_end", "finite number"]),
        ("[simulation]\nanalysis_window = [1.0]", ["analysis_window", "[t0, t1]"]),
    ],
)
def test_bad_table_or_value_in_a_case_file(tmp_path, no_fmus, text, words):
    """A table given as a string or a list, a value of the wrong kind, negative times."""
    case = tmp_path / "c.toml"
    case.write_text(text + "\n")
    r = cli_in_process(["run", str(case), "--out", str(tmp_path / "out")], tmp_path, no_fmus)
    _refused(r, *words)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "item, words",
    [
        ("simulation=[1, 2]", ["whole [simulation] table", "simulation.t_end=5"]),
        ("catenary=5", ["whole [catenary] table"]),
        ("speed_kmh=300", ["must start with simulation."]),
        ("simulation.t_end", ["table.key=value"]),
        ("simulation.fields_interval=-1", ["fields_interval", ">= 0"]),
        ("simulation.snapshot_time=-0.5", ["snapshot_time", ">= 0"]),
        ('simulation.coupling="newton"', ["coupling", "jacobi"]),
    ],
)
def test_bad_set(tmp_path, no_fmus, item, words):
    r = cli_in_process(["run", "--set", item, "--out", str(tmp_path / "out")], tmp_path, no_fmus)
    _refused(r, *words)
    assert not (tmp_path / "out").exists()


NAMES = {
    "parent": "../../evil",
    "separator": "a/b",
    "backslash": "a\\b",
    "absolute": "/tmp/pantocat-evil",
    "drive": "C:evil",
    "dots": "..",
    "hidden": ".hidden",
    "trailing-dot": "name.",
    "space-first": " name",
    "control": "tab\there",
    "newline": "two\nlines",
    "windows": "what?",
    "empty": "",
    "long": "x" * 5000,
}


@pytest.mark.parametrize("name", NAMES.values(), ids=NAMES.keys())
def test_unsafe_case_name_is_refused(tmp_path, no_fmus, name):
    """A case name names its output folder runs/<name>: anything that would leave runs/ or
    is unsafe as one folder name is refused, and nothing is written anywhere."""
    work = tmp_path / "work"
    work.mkdir()
    (work / "c.toml").write_text(tomli_w.dumps({"name": name}))
    before = _tree(tmp_path)
    r = cli_in_process(["run", "c.toml"], work, no_fmus)
    _refused(r, "name")
    assert _tree(tmp_path) == before
    assert not Path("/tmp/pantocat-evil").exists()


@pytest.mark.parametrize("name", ["../x", "/abs", "a\\b", ".hidden", "y" * 5000])
def test_unsafe_sweep_name_is_refused(tmp_path, no_fmus, name):
    """A sweep's name names runs/sweep-<name> and each run's case: the same rule."""
    sweep = f'name = {json.dumps(name)}\nbase = "thesis-tc1"\n[parameters]\n'
    (tmp_path / "s.toml").write_text(sweep + "catenary.speed_kmh = [250.0]\n")
    before = _tree(tmp_path)
    r = cli_in_process(["sweep", "s.toml"], tmp_path, no_fmus)
    _refused(r, "the name of the sweep")
    assert _tree(tmp_path) == before


def test_name_rule():
    """The rule in one place (master.case.check_name): safe names pass unchanged."""
    from master.case import check_name

    for ok in ("thesis-tc1", "en50318", "sweep-a-run_003", "Fall 2 (v=250)", "Öl+Draht", "a.b"):
        assert check_name(ok) == ok
    for bad in NAMES.values():
        with pytest.raises(CaseError):
            check_name(bad)
    with pytest.raises(CaseError, match="must be a string"):
        check_name(5)


def test_out_is_a_file_or_unwritable(tmp_path, no_fmus):
    """--out that is a file, below a file, or in a folder that cannot be written."""
    file = tmp_path / "file"
    file.write_text("keep me")
    for out, words in (
        (file, ["is a file"]),
        (file / "sub", ["is a file"]),
        (Path("/proc/self/pantocat-out"), ["not writable"]),
    ):
        r = cli_in_process(["run", "--out", str(out), *SHORT], tmp_path, no_fmus)
        _refused(r, "output folder", *words)
    assert file.read_text() == "keep me"


# ------------------------------------------------------------------ fuzz: loader, --set
def _random_value(rng: random.Random, depth: int = 0):
    """A random TOML value of any type."""
    kind = rng.choice(
        ["int", "float", "special", "bool", "str", "list", "table", "datetime", "date", "time"]
    )
    if kind == "int":
        return rng.choice([0, 1, -1, 7, 10**6, -(2**40), 2**62])
    if kind == "float":
        return rng.choice([0.0, -0.0, 1e-9, 0.3, 2.5, -3.0, 1e300, 7e-4, 14.0])
    if kind == "special":
        return rng.choice([math.inf, -math.inf, math.nan])
    if kind == "bool":
        return rng.choice([True, False])
    if kind == "str":
        return rng.choice(["", "abc", "SS", "LS", "jacobi", "Ünïcødé", "a/b", "1.5", "x" * 300])
    if kind == "list":
        if depth > 1:
            return []
        return [_random_value(rng, depth + 1) for _ in range(rng.randint(0, 3))]
    if kind == "table":
        if depth > 1:
            return {}
        return {rng.choice(["a", "t0", "é"]): _random_value(rng, depth + 1)}
    if kind == "datetime":
        return datetime.datetime(2020, 1, 2, 3, 4, 5)
    if kind == "date":
        return datetime.date(2020, 1, 2)
    return datetime.time(3, 4, 5)


CATENARY_SAMPLE = [
    "formulation",
    "spans",
    "slack_droppers",
    "speed_kmh",
    "contact_wire.tension",
    "droppers.count",
    "dropper_positions",
    "dt",
    "boundary",
    "sped_kmh",
    "spëed",
]
PANTOGRAPH_SAMPLE = [
    "model",
    "parameter_set",
    "static_uplift",
    "head.mass",
    "variables.contact_force",
    "variables",
    "dt",
    "hed.mass",
]


def _fuzz_items(seed: int, n: int):
    """(table, key, value) triples: every simulation key and a sample of the others."""
    rng = random.Random(seed)
    keys = [("simulation", k) for k in SIMULATION_KEYS]
    keys += [("catenary", k) for k in CATENARY_SAMPLE] + [
        ("pantograph", k) for k in PANTOGRAPH_SAMPLE
    ]
    for i in range(n):
        table, key = keys[i % len(keys)]
        yield table, key, _random_value(rng)


def _toml_value(value) -> str:
    """``value`` as the right-hand side of a TOML line (what --set takes), inline."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return (
            "nan"
            if math.isnan(value)
            else ("inf" if value > 0 else "-inf")
            if math.isinf(value)
            else repr(value)
        )
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return (
            "{ " + ", ".join(f"{json.dumps(k)} = {_toml_value(v)}" for k, v in value.items()) + " }"
        )
    return value.isoformat()


def _loads_or_case_error(fn):
    try:
        return fn()
    except CaseError as err:
        text = str(err)
        assert text and "\n" not in text, repr(text)
        return None


@pytest.mark.slow
def test_fuzz_case_loader_and_set_parser(tmp_path):
    """Random TOML values of every type for every simulation key and a sample of the
    catenary and pantograph keys, in a case file and through --set: each either loads or
    raises CaseError with one line; never another exception."""
    loaded = refused = 0
    for i, (table, key, value) in enumerate(_fuzz_items(seed=13, n=600)):
        head, _, rest = key.partition(".")
        nested = {head: {rest: value}} if rest and table != "simulation" else {key: value}
        path = tmp_path / f"f{i}.toml"
        path.write_text(tomli_w.dumps({table: nested}))
        for case, sets in (
            (path, []),
            ("thesis-tc1", [f"{table}.{key}={_toml_value(value)}"]),
            ("thesis-tc1", [f"{table}.{key}={value!s}"]),
        ):
            if _loads_or_case_error(lambda c=case, s=sets: load_case(c, s)) is None:
                refused += 1
            else:
                loaded += 1
    assert loaded and refused  # both kinds of outcome were met


#: the keys whose one value is a list of numbers
LIST_KEYS = ("simulation.analysis_window", "catenary.dropper_positions")


def _one_run_value(key: str, value) -> bool:
    """Whether ``value`` can be one run's value of ``key``: a number (finite), a boolean or a
    string, or for the keys that take a list, a list of finite numbers."""
    if isinstance(value, list):
        return key in LIST_KEYS and all(
            _one_run_value("", x) and not isinstance(x, bool | str) for x in value
        )
    if isinstance(value, float):
        return math.isfinite(value)
    return isinstance(value, bool | int | str)


@pytest.mark.slow
def test_fuzz_sweep_values():
    """Random TOML values in a sweep: as a value of a parameter's list (alone and after a good
    one), as the whole value, as a range's start and in [overrides], for every simulation key
    and the sample of the others. Each sweep is refused with one line (SweepError) or accepted;
    an accepted sweep's every value can be one run's (no table, no nested list, no NaN or inf:
    issue 29) and every run loads as a case or is refused with one line."""
    from master.sweep import SweepError, parse_sweep

    accepted = refused = 0
    for table, key, value in _fuzz_items(seed=29, n=300):
        key = f"{table}.{key}"
        good = {"simulation.analysis_window": [1.0, 2.0], "simulation.plots": False}.get(key, 1.0)
        for parameters, overrides in (
            ({key: [value]}, {}),
            ({key: [good, value]}, {}),
            ({key: value}, {}),
            ({key: {"start": value, "stop": 2, "step": 1}}, {}),
            ({"catenary.speed_kmh": [250.0]}, {key: value}),
        ):
            data = {"base": "thesis-tc1", "parameters": parameters, "overrides": overrides}
            try:
                sweep = parse_sweep(data)
            except SweepError as err:
                assert str(err) and "\n" not in str(err), repr(str(err))
                refused += 1
                continue
            accepted += 1
            for k, values in [
                *sweep.parameters.items(),
                *((k, [v]) for k, v in sweep.overrides.items()),
            ]:
                assert all(_one_run_value(k, v) for v in values), (k, values)
            for run in sweep.iter_runs():
                _loads_or_case_error(lambda b=sweep.base, r=run: load_case(b, list(r.sets)))
    assert accepted and refused  # both kinds of outcome were met


# ------------------------------------------------------------------ with the FMUs
@pytest.fixture(scope="module")
def earlier(all_fmus, tmp_path_factory):
    """An earlier result folder (a short run with fields.csv and plots) and its bytes."""
    base = tmp_path_factory.mktemp("earlier")
    out = base / "result"
    r = _cli(["run", "--out", str(out), *SHORT], base, all_fmus)
    assert r.returncode == 0, r.stderr
    return base, out, _tree(out)


@pytest.fixture(scope="module")
def ssp_file(all_fmus, tmp_path_factory):
    base = tmp_path_factory.mktemp("ssp")
    ssp = base / "tc1.ssp"
    r = _cli(["export-ssp", "thesis-tc1", "--out", str(ssp), *SHORT], base, all_fmus)
    assert r.returncode == 0, r.stderr
    return ssp


def _edit_ssp(src: Path, dst: Path, edit=None, drop: str | None = None) -> Path:
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            if item.filename == drop:
                continue
            data = zin.read(item.filename)
            if item.filename == "SystemStructure.ssd" and edit is not None:
                data = edit(data.decode()).encode()
            zout.writestr(item, data)
    return dst


REJECTED = {
    "unknown-catenary-key": (["--set", "catenary.sped_kmh=300"], ["sped_kmh", "did you mean"]),
    "unicode-key": (["--set", "catenary.spëed_kmh=300"], ["spëed_kmh", "did you mean 'speed_kmh'"]),
    "unknown-pantograph-key": (["--set", "pantograph.hed.mass=7"], ["hed.mass", "head.mass"]),
    "integer-as-float": (["--set", "catenary.spans=1.5"], ["catenary.spans", "whole number"]),
    "integer-as-bool": (["--set", "catenary.spans=true"], ["catenary.spans", "whole number"]),
    "bool-as-string": (["--set", 'catenary.slack_droppers="no"'], ["true or false"]),
    "real-as-bool": (["--set", "catenary.contact_wire.tension=true"], ["must be a number"]),
    "other-models-set": (["--set", 'pantograph.parameter_set="dsa380"'], ["3mass", "2mass"]),
    "mapped-name-missing": (
        ["--set", 'pantograph.variables.contact_force="F"'],
        ["has no input 'F'", "mapped from contact_force"],
    ),
    "output-interval-not-multiple": (
        ["--set", "simulation.output_interval=0.001"],
        ["output_interval", "0.0007 s (1 step) or 0.0014 s (2 steps)"],
    ),
    "output-interval-below-step": (
        ["--set", "simulation.output_interval=0.0001"],
        ["output_interval", "nearest"],
    ),
    "step-not-multiple": (["--set", "simulation.step=0.001"], ["step", "whole multiple"]),
    "t-end-under-16-samples": (["--set", "simulation.t_end=0.01"], ["15 samples", "t_end"]),
    "t-end-under-one-step": (["--set", "simulation.t_end=0.0001"], ["t_end", "one step"]),
    "few-samples-by-interval": (
        ["--set", "simulation.output_interval=0.021", "--set", "simulation.cutoff_hz=5"],
        ["samples", "too few"],
    ),
    "cutoff-above-nyquist": (["--set", "simulation.cutoff_hz=800"], ["cutoff_hz", "Nyquist"]),
    "interval-nyquist-below-cutoff": (
        ["--set", "simulation.output_interval=0.07"],
        ["cutoff_hz", "Nyquist", "7.14286"],
    ),
    "window-without-two-samples": (
        ["--set", "simulation.analysis_window=[0.1, 0.1005]"],
        ["analysis window", "holds 1"],
    ),
    "window-of-no-sample": (
        [
            "--set",
            "simulation.output_interval=0.014",
            "--set",
            "simulation.cutoff_hz=10",
            "--set",
            "simulation.analysis_window=[0.1, 0.11]",
        ],
        ["analysis_window", "holds no sample"],
    ),
    "window-beyond-t-end": (
        ["--set", "simulation.analysis_window=[0.1, 5.0]"],
        ["analysis_window", "t_end"],
    ),
    "negative-fields-interval": (["--set", "simulation.fields_interval=-0.1"], [">= 0"]),
    "catenary-as-pantograph": (["--pantograph", "{fmus}/catenary.fmu"], ["is a catenary"]),
    "pantograph-not-an-fmu": (["--pantograph", "{base}/notes.fmu"], ["is not an FMU"]),
    "pantograph-a-folder": (["--pantograph", "{base}/folder.fmu"], ["is not a file"]),
    "pantograph-missing": (["--pantograph", "{base}/missing.fmu"], ["missing.fmu"]),
}


@pytest.mark.fmu
@pytest.mark.parametrize("args, words", REJECTED.values(), ids=REJECTED.keys())
def test_rejected_input_leaves_the_earlier_result(all_fmus, earlier, args, words):
    """Every class of input found bad by the run's checks (prepare): exit 2, one line,
    and the earlier result in the output folder byte for byte as it was."""
    base, out, before = earlier
    (base / "notes.fmu").write_text("not a zip")
    (base / "folder.fmu").mkdir(exist_ok=True)
    args = [a.format(fmus=all_fmus, base=base) for a in args]
    r = _cli(["run", "--out", str(out), *SHORT, *args], base, all_fmus)
    _refused(r, *words)
    assert _tree(out) == before


@pytest.mark.fmu
def test_fmu_dir_a_file(all_fmus, earlier):
    """PANTOCAT_FMU_DIR set to a file: one line saying so (not a Python list)."""
    base, out, before = earlier
    (base / "notes.fmu").write_text("not a zip")
    r = _cli(["run", "--out", str(out), *SHORT], base, base / "notes.fmu")
    _refused(r, "FMU folder", "is a file, not a folder")
    assert "[" not in r.stderr
    assert _tree(out) == before


@pytest.mark.fmu
@pytest.mark.parametrize(
    "kind, words",
    [
        ("missing-fmu", ["has no", "resources/pantograph_2mass.fmu"]),
        ("stop-time", ["stopTime", "'ten' is not a number"]),
        ("step", ["baseStepSize", "is not a number"]),
        ("json", ["annotation is not valid JSON"]),
        ("json-list", ["must be a JSON object"]),
        ("value", ["is not a valid Real"]),
        ("name", ["name", "holds '/'"]),
        ("not-a-zip", ["not an SSP package"]),
    ],
)
def test_broken_ssp_leaves_the_earlier_result(all_fmus, earlier, ssp_file, kind, words):
    """An .ssp with a missing FMU, a non-numeric stopTime or step, broken annotation JSON,
    a non-numeric value, an unsafe name, or no zip at all."""
    import re

    base, out, before = earlier
    bad = base / f"{kind}.ssp"
    edits = {
        "stop-time": lambda x: re.sub(r'stopTime="[^"]*"', 'stopTime="ten"', x),
        "step": lambda x: re.sub(r'baseStepSize="[^"]*"', 'baseStepSize="fast"', x),
        "json": lambda x: re.sub(r"(<pantocat:Simulation>)\{", r"\1{{", x),
        "json-list": lambda x: re.sub(
            r"<pantocat:Simulation>[^<]*<", "<pantocat:Simulation>[1, 2]<", x
        ),
        "value": lambda x: x.replace('name="speed_kmh">\n', 'name="speed_kmh">\n', 1).replace(
            'value="250.0"', 'value="fast"', 1
        ),
        "name": lambda x: x.replace('name="thesis-tc1"', 'name="../../evil"'),
    }
    if kind == "missing-fmu":
        _edit_ssp(ssp_file, bad, drop="resources/pantograph_2mass.fmu")
    elif kind == "not-a-zip":
        bad.write_text("no zip")
    else:
        _edit_ssp(ssp_file, bad, edit=edits[kind])
    r = _cli(["run", str(bad), "--out", str(out)], base, all_fmus)
    _refused(r, *words)
    assert _tree(out) == before
    assert not (base / "evil").exists()


@pytest.mark.fmu
def test_export_ssp_out_a_folder_or_unwritable(all_fmus, tmp_path):
    for out, words in ((tmp_path, ["is a folder"]), (Path("/proc/self/x.ssp"), ["not writable"])):
        r = _cli(["export-ssp", "thesis-tc1", "--out", str(out), *SHORT], tmp_path, all_fmus)
        _refused(r, "SSP file", *words)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.fmu
def test_t_end_not_a_whole_number_of_steps_is_said(all_fmus, tmp_path):
    """t_end = 0.1 s with dt = 0.7 ms: the run says how many steps it makes and where it
    ends (the FMUs' stop time), and the summary records it."""
    out = tmp_path / "r"
    r = _cli(
        ["run", "--out", str(out), "--set", "simulation.t_end=0.1", "--no-post-workers"],
        tmp_path,
        all_fmus,
    )
    assert r.returncode == 0, r.stderr
    assert "note: simulation.t_end = 0.1 s is not a whole number of steps" in r.stderr
    assert "143 steps and ends at t = 0.1001 s" in r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert (s["t_end"], s["steps"]) == (0.1, 143)
    assert s["t_stop"] == pytest.approx(0.1001, abs=1e-12)


@pytest.mark.fmu
def test_fuzz_prepare(all_fmus, tmp_path):
    """The fuzz of the loader carried on through prepare (the checks against the FMUs'
    modelDescriptions): each either gives a plan or CaseError with one line, and writes
    nothing."""
    from master.run import prepare

    out = tmp_path / "out"
    planned = refused = 0
    for table, key, value in _fuzz_items(seed=31, n=250):
        case = _loads_or_case_error(
            lambda table=table, key=key, value=value: load_case(
                "thesis-tc1", ["simulation.t_end=0.3", f"{table}.{key}={_toml_value(value)}"]
            )
        )
        if case is None:
            refused += 1
            continue
        if _loads_or_case_error(lambda case=case: prepare(case, out)) is None:
            refused += 1
        else:
            planned += 1
    assert planned and refused
    assert not out.exists()


@pytest.mark.fmu
@pytest.mark.parametrize("case", ["thesis-tc1", "stitched-ls", "en50318-double"])
def test_prepare_builds_the_catenary_model_once(all_fmus, tmp_path, monkeypatch, case):
    """The master builds the catenary model once per run, where it validates the case's
    values (the FMU builds its own): prepare makes one, in the SS, on an LS line file and
    with two pantographs."""
    import fmus.catenary.moving as moving
    from master.run import prepare

    built, make = [], moving.make_catenary

    def counted(params, *args, **kwargs):
        built.append(params.formulation)
        return make(params, *args, **kwargs)

    monkeypatch.setattr(moving, "make_catenary", counted)
    prepare(load_case(case), tmp_path / "out")
    assert len(built) == 1, built


def test_one_meaning_per_position_key():
    """start_position is where the pantograph is on the line at t = 0 in both formulations;
    pantograph_position its place in the SS's moving domain only (the catenary FMU refuses it
    in the LS, naming start_position)."""
    from fmus.catenary.params import params_from_values

    ls = params_from_values({"formulation": "LS", "start_position": 30.0})
    assert ls.pantograph_position == ls.start_position == 30.0
    ss = params_from_values({"formulation": "SS", "start_position": 30.0})
    assert ss.pantograph_position == pytest.approx(240.05)  # the SS default place (8 spans, dx 0.1)
    assert ss.start_position == pytest.approx(30.0)  # at the start line's 30 m
    placed = params_from_values({"pantograph_position": 40.0, "start_position": 100.0})
    assert (placed.pantograph_position, placed.start_offset) == (40.0, 60.0)
    with pytest.raises(ValueError, match="give the start on the line as start_position"):
        params_from_values({"formulation": "LS", "pantograph_position": 30.0})


@pytest.mark.parametrize(
    "case, switch",
    [("en50318", 'catenary.formulation="SS"'), ("thesis-tc1", 'catenary.formulation="LS"')],
)
def test_switching_formulation_keeps_the_place_on_the_line(tmp_path, no_fmus, case, switch):
    """A case switched to the other formulation: the pantograph starts at the same place in
    the span; the en50318 case's 30 m (the LS start) does not become a place 30 m into the SS
    domain (the SS keeps its validated default placement); the SS-only keys of an SS case
    switched to LS are dropped, each with a note, and are absent from the effective case."""
    from master.registry import catenary_values
    from master.run.plan import check_values_and_times

    # TC1 as an LS is a line of its 1 span: a run that stays on it
    short = ["simulation.t_end=0.4"] if case == "thesis-tc1" else []
    eff = load_case(case, [switch, *short])
    checked = check_values_and_times(eff)
    params, notes = checked.cat_params, checked.notes
    span = params.span
    original = catenary_values(load_case(case))[1]
    assert params.start_position % span == pytest.approx(original.start_position % span)
    if case == "en50318":
        assert params.pantograph_position == pytest.approx(params.spans * span / 2 + params.dx / 2)
        assert not [n for n in notes if n.startswith("catenary.")]
    else:
        dropped = ("pantograph_position", "boundary")
        assert all(k not in eff.catenary for k in dropped)
        for key in dropped:
            assert any(n.startswith(f"catenary.{key} = ") and "the LS ignores it" in n
                       for n in notes), notes  # fmt: skip


@pytest.mark.parametrize(
    "command",
    [
        ["compare", "thesis-tc1"],
        ["validate", "en50318"],
        ["accuracy"],
        ["convergence", "thesis-tc1"],
        ["reflection"],
        ["spacing"],
        ["report", "thesis"],
    ],
    ids=lambda c: c[0],
)
def test_a_study_refuses_a_file_as_its_output_folder(tmp_path, no_fmus, command):
    """Every study's --out is its folder: a file above it is one line and exit 2 before
    anything runs (it was an OSError traceback, exit 1), and the file is left as it was."""
    blocker = tmp_path / "a-file"
    blocker.write_text("keep me")
    r = cli_in_process([*command, "--out", str(blocker / "below")], tmp_path, no_fmus)
    _refused(r, "is a file, not a folder")
    assert blocker.read_text() == "keep me"


def test_a_study_with_bad_arguments_writes_nothing(tmp_path):
    """A study's own checks come before its folder is made: bad arguments leave no folder."""
    from master.studies.convergence import convergence
    from master.studies.validate import validate_en50318

    with pytest.raises(CaseError):
        validate_en50318(tmp_path / "v", spans=3)
    with pytest.raises(CaseError):
        convergence(load_case("thesis-tc1"), tmp_path / "c", levels=9)
    assert list(tmp_path.iterdir()) == []


#: a line file that reads (three spans, a stitch wire, a CSV-free irregularity-free line): the
#: fuzz below replaces one value, table or list of it at a time
LINE_BASE = {
    "description": "three spans",
    "catenary": {"dropper_stiffness": 1e5},
    "defaults": {"dropper_count": 9, "presag_ratio": 0.001, "carrier_height": 1.2},
    "masses": {"carrier_clamp": 0.165},
    "span": [{"length": 60.0}, {"length": 66.0, "dropper_end_distance": 4.0}, {"length": 54.0}],
    "support": [{}, {"stiffness": 1e6}, {"steady_arm_mass": 1.0}, {}],
}


def _fuzzed_lines(seed: int, n: int):
    """LINE_BASE with one entry (a top-level key, a key of a table, of a span or a support,
    an unknown key) set to a random TOML value, ``n`` times."""
    import copy

    rng = random.Random(seed)
    for _ in range(n):
        data = copy.deepcopy(LINE_BASE)
        where = rng.choice(["top", "catenary", "defaults", "masses", "span", "support"])
        if where == "top":
            keys = ["description", "catenary", "defaults", "masses", "span", "support",
                    "supports_csv", "irregularity_csv", "source", "spam"]  # fmt: skip
            data[rng.choice(keys)] = _random_value(rng)
        elif where in ("span", "support"):
            entry = rng.choice(data[where])
            keys = ["length", "droppers", "dropper_count", "dropper_lengths", "presag", "spam"]
            if where == "support":
                keys = ["position", "carrier_height", "contact_height", "stiffness",
                        "steady_arm_mass", "stitch_length", "spam"]  # fmt: skip
            entry[rng.choice(keys)] = _random_value(rng)
        else:
            data[where][rng.choice([*data[where], "gravity", "spam"])] = _random_value(rng)
        yield data


def test_fuzz_line_files(tmp_path):
    """Random values of every TOML type in every place of a line file (a table, a list of
    tables, a span's or a support's key, a file name): ``lines FILE`` describes the line
    (exit 0) or refuses it in one line (exit 2), never a traceback."""
    drawn = refused = 0
    for i, data in enumerate(_fuzzed_lines(seed=29, n=150)):
        path = tmp_path / f"l{i}.toml"
        path.write_text(tomli_w.dumps(data))
        r = cli_in_process(["lines", path], tmp_path)
        if r.returncode == 0:
            drawn += 1
        else:
            _refused(r, f"line file l{i}.toml")
            refused += 1
    assert drawn and refused  # both kinds of outcome were met


def test_a_pantograph_fmu_given_relative_is_held_absolute(tmp_path, monkeypatch):
    """A pantograph FMU's path, given relative (--set, a case file: read from the current
    folder), is held absolute in the effective case, so that its case.toml runs again from
    any other folder (issue 29: it was kept as given); built-in names stay names."""
    monkeypatch.chdir(tmp_path)
    eff = load_case("thesis-tc1", ['pantograph.model="fmus/own.fmu"'])
    assert eff.pantograph.model == str(tmp_path / "fmus" / "own.fmu")
    assert load_case("thesis-tc1", ['pantograph.model="3mass"']).pantograph.model == "3mass"


@pytest.mark.parametrize("case, spans", [("thesis-tc1-ls", 16), ("en50318", 10)])
def test_an_ls_run_past_its_periodic_line_is_refused(tmp_path, no_fmus, case, spans):
    """The LS of the periodic line has an end too: a t_end that takes the pantograph past it
    is refused before anything runs (issue 29: only line files were checked, the periodic LS
    failed in the middle of its run), with the longest t_end that fits."""
    r = cli_in_process(["run", case, "--t-end", "20", "--out", tmp_path / "out"], tmp_path, no_fmus)
    _refused(r, f"beyond the line of {spans} spans", "give simulation.t_end <=", "catenary.spans")
    assert not (tmp_path / "out").exists() and not no_fmus.exists()
