"""SSP export/import: the package's structure, the master running the package (identical to the
case), and an independent importer (libcosim through libcosimpy) running it."""

import json
import subprocess
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest

REPO = Path(__file__).resolve().parent.parent
SHORT = ["--set", "simulation.t_end=0.3", "--set", "simulation.fields_interval=0"]
NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
}


def _run(args, cwd):
    done = subprocess.run(
        [sys.executable, *args], cwd=cwd, capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stderr[-3000:] + done.stdout[-2000:]
    return done


@pytest.fixture(scope="module")
def runs(tmp_path_factory, all_fmus):
    """thesis-tc1 shortened: the package, the master's run of the case and of the package
    (the session's FMUs: all_fmus sets PANTOCAT_FMU_DIR, which the commands inherit)."""
    tmp = tmp_path_factory.mktemp("ssp")
    ssp = tmp / "tc1.ssp"
    _run(["-m", "master", "export-ssp", "thesis-tc1", *SHORT, "--out", str(ssp)], REPO)
    _run(["-m", "master", "run", "thesis-tc1", *SHORT, "--out", str(tmp / "case")], REPO)
    _run(["-m", "master", "run", str(ssp), "--out", str(tmp / "from_ssp")], REPO)
    return tmp, ssp


def _series(folder):
    return np.genfromtxt(folder / "timeseries.csv", delimiter=",", names=True)


@pytest.mark.fmu
def test_ssp_package_structure(runs):
    _, ssp = runs
    with zipfile.ZipFile(ssp) as z:
        names = set(z.namelist())
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    assert {
        "SystemStructure.ssd",
        "resources/catenary.fmu",
        "resources/pantograph_2mass.fmu",
    } <= names
    comps = {c.get("name"): c for c in root.iterfind(".//ssd:Component", NS)}
    assert set(comps) == {"catenary", "pantograph"}
    conns = {
        (c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
        for c in root.iterfind(".//ssd:Connection", NS)
    }
    assert conns == {
        ("pantograph", "head_displacement", "catenary", "head_displacement"),
        ("catenary", "contact_force", "pantograph", "contact_force"),
    }

    def value(comp, name):
        p = comps[comp].find(f".//ssv:Parameter[@name='{name}']", NS)
        return p[0].get("value")

    assert float(value("catenary", "speed_kmh")) == 250.0
    assert value("catenary", "formulation") == "SS"
    assert float(value("pantograph", "static_uplift")) == 260.0
    exp = root.find("ssd:DefaultExperiment", NS)
    assert float(exp.get("stopTime")) == 0.3
    assert float(exp.find(".//osp:FixedStepAlgorithm", NS).get("baseStepSize")) == 7e-4


@pytest.mark.fmu
def test_master_runs_the_package_as_the_case(runs):
    """python -m master run X.ssp gives the case's run exactly (every column, every row)."""
    tmp, _ = runs
    a, b = _series(tmp / "case"), _series(tmp / "from_ssp")
    assert a.dtype.names == b.dtype.names and len(a) == 430
    for name in a.dtype.names:
        assert np.array_equal(a[name], b[name]), name


@pytest.mark.fmu
def test_libcosim_runs_the_package(runs):
    """libcosim (C++, through libcosimpy) imports and runs the package.

    libcosim exchanges values at the step ends: the pantograph steps from t_k with the contact
    force read after the previous step, F(w_{k-1}, wire state k), where the master gives it
    F(w_k, wire state k) (the catenary's direct feedthrough resolved at the communication
    point). (1) An fmpy loop of the package in libcosim's order gives libcosim's values to
    1e-9 (exactly, seen). (2) Against the master the force then differs by about
    k_cont |w_k - w_{k-1}| = k_cont |v| h (50e3 N/m x 0.12 m/s x 7e-4 s = 4 N at the largest
    head speed of this run; 2.3 N seen), and the head follows: tolerance 5 N on the force
    (7 % of its peak), 1 mm on the head displacement (6 % of its range; 0.8 mm seen), 1 N on
    the mean force."""
    tmp, ssp = runs
    lc, dl = tmp / "libcosim.json", tmp / "delayed.json"
    _run([str(REPO / "tests" / "ssp_hosts.py"), "libcosim", str(ssp), str(lc), "0.3", "7e-4"], tmp)
    _run([str(REPO / "tests" / "ssp_hosts.py"), "delayed", str(ssp), str(dl)], REPO)
    r, d = np.array(json.loads(lc.read_text())), np.array(json.loads(dl.read_text()))
    assert r.shape == d.shape == (430, 3)
    # row 0: libcosim's observer has no values before the first step
    np.testing.assert_allclose(r[1:, 1], d[1:, 1], rtol=0, atol=1e-9)
    np.testing.assert_allclose(r[1:, 2], d[1:, 2], rtol=0, atol=1e-12)
    m = _series(tmp / "case")
    force, head = m["contact_force"][1:], m["head_displacement"][1:]
    assert np.max(np.abs(r[1:, 1] - force)) < 5.0
    assert np.max(np.abs(r[1:, 2] - head)) < 1e-3
    assert abs(np.mean(r[1:, 1]) - np.mean(force)) < 1.0
    assert np.max(np.abs(r[1:, 1] - force)) > 1e-3  # the delay is there (not the master's run)


def _ecos(tmp):
    """The ecos CLI of the ecospy wheel (a C++ host), copied with the run bit; None if absent
    or if a library it links is missing (libtbb12 is checked by the test's mark)."""
    try:
        import ecospy
    except ImportError:
        return None
    src = Path(ecospy.__file__).parent / "binaries"
    if not (src / "ecos").exists():
        return None
    dest = tmp / "ecos_bin"
    dest.mkdir(exist_ok=True)
    for name in ("ecos", "proxyfmu", "libecosc.so"):
        if (src / name).exists():
            (dest / name).write_bytes((src / name).read_bytes())
            (dest / name).chmod(0o755)
    ldd = subprocess.run(
        ["ldd", str(dest / "ecos")],
        capture_output=True,
        text=True,
        env={"LD_LIBRARY_PATH": str(dest), "PATH": "/usr/bin:/bin"},
    )
    return None if "not found" in ldd.stdout else dest


@pytest.mark.fmu
@pytest.mark.system_package("libtbb12")
def test_ecos_cli_runs_the_package_with_no_python_environment(runs):
    """The ecos command-line tool (C++, no Python of its own) runs the package with a bare
    environment (no PYTHONHOME/PYTHONPATH/LD_PRELOAD: the FMUs' C loader) and applies the
    parameter set "case". It exchanges at step ends as libcosim does: the pantograph's input
    and output columns equal libcosim's to the CSV's printed precision (six decimals;
    5e-7 seen). Its catenary::contact_force column is read after the new head displacement was set
    (the direct feedthrough), not what the pantograph got."""
    tmp, ssp = runs
    ecos = _ecos(tmp)
    if ecos is None:
        pytest.skip(
            "ecospy's ecos CLI is not installed (the test extra: pip install -e '.[test]') "
            "or a library it links is missing"
        )
    work = tmp / "ecos"
    work.mkdir(exist_ok=True)
    env = {"PATH": "/usr/bin:/bin", "HOME": str(tmp), "LD_LIBRARY_PATH": str(ecos)}
    done = subprocess.run(
        [
            str(ecos / "ecos"),
            "simulate",
            "--path",
            str(ssp),
            "--stopTime",
            "0.3003",
            "--stepSize",
            "7e-4",
            "--noParallel",
            "--parameterSet",
            "case",
        ],
        cwd=work,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-2000:] + done.stdout[-2000:]
    csvs = list(work.glob("*.csv"))
    assert len(csvs) == 1, done.stdout[-2000:]
    rows = [line.split(",") for line in csvs[0].read_text().splitlines()]
    head = [c.strip() for c in rows[0]]
    cols = [
        head.index(c)
        for c in ("time", "pantograph::contact_force[REAL]", "pantograph::head_displacement[REAL]")
    ]
    e = np.array([[float(r[i]) for i in cols] for r in rows[1:]])
    lc = tmp / "libcosim_for_ecos.json"
    _run([str(REPO / "tests" / "ssp_hosts.py"), "libcosim", str(ssp), str(lc), "0.3", "7e-4"], tmp)
    r = np.array(json.loads(lc.read_text()))
    n = len(e)
    assert n >= 420 and np.max(np.abs(e[:, 1])) > 10.0  # values, not zeros (proxy mode)
    np.testing.assert_allclose(e[1:, 0], r[1:n, 0], atol=1e-12)
    # the CSV has six decimals: half a unit of the last one is 5e-7
    np.testing.assert_allclose(e[1:, 1], r[1:n, 1], rtol=0, atol=6e-7)
    np.testing.assert_allclose(e[1:, 2], r[1:n, 2], rtol=0, atol=6e-7)


def test_a_component_without_source_is_a_case_error(tmp_path):
    """A malformed package (a component with no ``source``) is refused with a CaseError that
    names the component, not a TypeError from joining the path with None."""
    from master.errors import CaseError
    from master.ssp import load_ssp

    d = "http://ssp-standard.org/SSP1/SystemStructureDescription"
    ssd = (
        f'<ssd:SystemStructureDescription xmlns:ssd="{d}" name="x"><ssd:System name="x">'
        "<ssd:Elements>"
        '<ssd:Component name="catenary" source="resources/catenary.fmu"><ssd:Connectors>'
        '<ssd:Connector name="head_displacement" kind="input"/></ssd:Connectors>'
        "</ssd:Component>"
        '<ssd:Component name="pantograph"/>'
        "</ssd:Elements></ssd:System></ssd:SystemStructureDescription>"
    )
    path = tmp_path / "bad.ssp"
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("SystemStructure.ssd", ssd)
    with pytest.raises(CaseError, match="'pantograph' has no source"):
        load_ssp(path, extract_to=tmp_path / "out")


@pytest.mark.fmu
@pytest.mark.slow
def test_a_train_package_runs_in_the_master_and_in_libcosim(all_fmus, tmp_path):
    """en50318-double-250 (two pantographs, SS) shortened: the package holds the catenary and
    two pantograph components wired to head_displacement / contact_force and their [2]
    variables; the master runs it as the case (every column equal); libcosim runs it, each
    pantograph's force and head within the one-step delay's tolerance of the master's (as for
    one pantograph, test_libcosim_runs_the_package; in proportion to the step)."""
    short = ["--set", "simulation.t_end=0.3", "--set", "simulation.fields_interval=0",
             "--set", "simulation.analysis_window=[0.1, 0.3]"]  # fmt: skip
    ssp = tmp_path / "double.ssp"
    _run(["-m", "master", "export-ssp", "en50318-double-250", *short, "--out", str(ssp)], REPO)
    with zipfile.ZipFile(ssp) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    comps = {c.get("name") for c in root.iterfind(".//ssd:Component", NS)}
    assert comps == {"catenary", "pantograph", "pantograph_2"}
    conns = {
        (c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
        for c in root.iterfind(".//ssd:Connection", NS)
    }
    assert ("pantograph_2", "head_displacement", "catenary", "head_displacement[2]") in conns
    assert ("catenary", "contact_force[2]", "pantograph_2", "contact_force") in conns
    _run(["-m", "master", "run", "en50318-double-250", *short, "--out", str(tmp_path / "case")],
         REPO)  # fmt: skip
    _run(["-m", "master", "run", str(ssp), "--out", str(tmp_path / "from_ssp")], REPO)
    a, b = _series(tmp_path / "case"), _series(tmp_path / "from_ssp")
    assert a.dtype.names == b.dtype.names and "contact_force_2" in a.dtype.names
    for name in a.dtype.names:
        assert np.array_equal(a[name], b[name]), name
    h = float(root.find(".//osp:FixedStepAlgorithm", NS).get("baseStepSize"))
    lc = tmp_path / "libcosim.json"
    _run([str(REPO / "tests" / "ssp_hosts.py"), "libcosim-train", str(ssp), str(lc), "0.3",
          repr(h)], tmp_path)  # fmt: skip
    r = np.array(json.loads(lc.read_text()))
    assert r.shape == (len(a), 5)
    # the delay's effect grows with the step: 5 N and 1 mm at a step of 0.175 ms (the default
    # dt at 250 km/h before it doubled), scaled to this package's step
    scale = h / 1.75e-4
    for col, (force, head) in ((1, ("contact_force", "head_displacement")),
                               (3, ("contact_force_2", "head_displacement_2"))):  # fmt: skip
        assert np.max(np.abs(r[1:, col] - a[force][1:])) < 5.0 * scale, force
        assert np.max(np.abs(r[1:, col + 1] - a[head][1:])) < 1e-3 * scale, head
        assert a[force].max() > 100.0
