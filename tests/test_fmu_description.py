"""What the FMUs' model descriptions declare against what the FMUs do, read through fmpy: every
output after initialisation is its declared start where it is ``initial="exact"`` and is listed
in ``<InitialUnknowns>`` where it is computed; a host that steps with the model description's
``<DefaultExperiment>`` gets a run; a step the FMU cannot take is refused with the steps it
can."""

import pytest

from tests.test_fmu_status import Instance

pytestmark = pytest.mark.fmu

DISCARD = 2
#: parameter values under which the outputs are read, by FMU: the defaults, and values that
#: move what a start value in the XML could not know
VARIANTS = {
    "catenary.fmu": [
        {},
        {"formulation": "LS", "spans": 4, "speed_kmh": 200.0},
        {"pantographs": 2, "pantograph[2].offset": -200.0},
    ],
    "pantograph_2mass.fmu": [{}, {"initial_head_displacement": 0.004}],
    "pantograph_3mass.fmu": [{}, {"initial_head_displacement": -0.002}],
}
CASES = [(name, values) for name, variants in VARIANTS.items() for values in variants]


@pytest.mark.parametrize(("name", "values"), CASES, ids=[f"{n}-{i}" for n, i in (
    (n, k) for n, variants in VARIANTS.items() for k in range(len(variants))
)])  # fmt: skip
def test_outputs_after_initialisation_are_what_the_description_declares(all_fmus, name, values):
    """Each output read after exitInitializationMode: equal to its start where it is declared
    exact; else listed in <InitialUnknowns>, which holds exactly the outputs not exact (and
    the calculated parameters)."""
    from fmpy import read_model_description

    path = all_fmus / name
    md = read_model_description(path)
    unknowns = {u.variable.name for u in md.initialUnknowns}
    inst = Instance(path)
    try:
        for key, value in values.items():
            assert inst.set(key, value)[0] == 0, key
        assert inst.exit()[0] == 0
        outputs = [v for v in md.modelVariables if v.causality == "output"]
        assert outputs
        moved = 0
        for v in outputs:
            got = inst.get(v.name)
            if v.initial == "exact":
                assert v.name not in unknowns
                assert got == float(v.start), (v.name, got, v.start)
            else:
                assert v.name in unknowns, v.name
                moved += got != 0.0
        computed = {
            v.name
            for v in md.modelVariables
            if (v.causality == "output" and v.initial != "exact")
            or v.causality == "calculatedParameter"
        }
        assert unknowns == computed
        # what made "exact" untrue before: outputs that are not 0 after initialisation
        assert moved >= (3 if name == "catenary.fmu" else 0)
        if "initial_head_displacement" in values:
            assert inst.get("head_displacement") == values["initial_head_displacement"]
    finally:
        inst.close()


@pytest.mark.parametrize("name", list(VARIANTS))
def test_a_host_with_the_defaults_gets_a_run(all_fmus, name):
    """fmpy's simulate_fmu with nothing but the FMU steps on the <DefaultExperiment>'s step
    (doubled to at most 1000 steps, still a multiple of dt) to its stop time; without one it
    took a 2 ms step, was discarded at t = 0 and returned two rows."""
    from fmpy import read_model_description, simulate_fmu

    path = all_fmus / name
    experiment = read_model_description(path).defaultExperiment
    assert experiment is not None and float(experiment.stopTime) > 0.0
    result = simulate_fmu(path)
    step = result["time"][1] - result["time"][0]
    assert len(result) > 500
    assert result["time"][-1] >= float(experiment.stopTime) - step * (1 + 1e-9)


def test_a_step_not_a_multiple_of_dt_names_the_nearest_it_takes(all_fmus):
    """2 ms against the default dt of 0.35 ms: discarded, the message naming 5 dt and 6 dt; one
    of those is then taken."""
    inst = Instance(all_fmus / "catenary.fmu")
    try:
        assert inst.exit()[0] == 0
        status, lines = inst.call(inst.fmu.doStep, 0.0, 0.002)
        assert status == DISCARD
        assert "the nearest it accepts: 0.00175 s (5 dt) or 0.0021 s (6 dt)" in lines[-1]
    finally:
        inst.close()
    inst = Instance(all_fmus / "catenary.fmu")
    try:
        assert inst.exit()[0] == 0
        assert inst.call(inst.fmu.doStep, 0.0, 0.0021)[0] == 0
    finally:
        inst.close()


NO_SCIPY_HOST = """
import sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.fmi2 import defaultCallbacks as dc

path = sys.argv[1]
md = read_model_description(path)
lines = []
def logger(env, instance, status, category, message):
    lines.append((status, message.decode()))
cb = fmi2CallbackFunctions()
cb.logger = fmi2CallbackLoggerTYPE(logger)
cb.allocateMemory, cb.freeMemory = dc.allocateMemory, dc.freeMemory
fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), instanceName="x",
                modelIdentifier=md.coSimulation.modelIdentifier)
try:
    fmu.instantiate(callbacks=cb, loggingOn=False)  # a host that asks for no debug logging
    print("instantiated")
except Exception as err:
    print("refused:", err)
for status, text in lines:
    print(status, text.replace(chr(10), " "))
"""


@pytest.mark.parametrize("name", ["catenary.fmu", "pantograph_2mass.fmu"])
def test_a_host_without_scipy_is_told_why_at_error_level(all_fmus, tmp_path, name):
    """A Python host whose scipy cannot be imported (a package ``scipy`` that fails, first on
    its path) and that asked for no debug logging: fmi2Instantiate fails, and the host's
    logger gets, at error level or above, the line naming what is missing and the fix (before,
    pythonfmu said why only to a host with debug logging on, "Failed to instantiate model"
    alone otherwise)."""
    import os
    import subprocess
    import sys

    decoy = tmp_path / "decoy" / "scipy"
    decoy.mkdir(parents=True)
    (decoy / "__init__.py").write_text("raise ImportError('No module named scipy')\n")
    (tmp_path / "host.py").write_text(NO_SCIPY_HOST)
    env = dict(os.environ, PYTHONPATH=str(decoy.parent))
    run = subprocess.run(
        [sys.executable, str(tmp_path / "host.py"), str(all_fmus / name)],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr
    out = run.stdout.splitlines()
    assert out[0].startswith("refused:")
    told = [line for line in out[1:] if int(line.split()[0]) >= 3]
    assert any("lacks scipy" in line and "pip install numpy scipy" in line for line in told), out
