"""The compiled catenary step (numba, fmus/catenary/kernels.py) against the numpy reference
step of the same models, and the kernel cache that travels inside the catenary FMU."""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from fmus.catenary import CatenaryParams, kernels, make_catenary

REPO = Path(__file__).resolve().parent.parent
needs_numba = pytest.mark.skipif(not kernels.AVAILABLE, reason="numba is not importable")


@pytest.fixture(scope="module")
def catenary_fmu(all_fmus):
    """The session's catenary.fmu (built with the project's build command, tests/conftest.py)."""
    return all_fmus / "catenary.fmu"


CASES = {
    "SS": CatenaryParams(),
    "SS-thesis": CatenaryParams.thesis_ss(),
    "SS-nearest-node-masts": CatenaryParams.thesis_ss(
        mast_constraint="nearest-node", start_offset=0.13
    ),
    "SS-TC3-springs": CatenaryParams.thesis_ss(boundary="thesis-abc-springs", start_offset=0.13),
    "SS-3-spans": CatenaryParams.thesis_ss(spans=3, pantograph_position=90.0, speed_kmh=300.0),
    "LS-slack": CatenaryParams(formulation="LS", spans=6),
    "LS-no-slack": CatenaryParams(formulation="LS", spans=6, slack_droppers=False),
}


def _head(ref, k):
    """A head that presses hard enough to lose contact and to slacken LS droppers."""
    return ref.contact_wire_at_pantograph() + 0.004 * (1 + np.sin(2 * np.pi * 3.0 * k * 7e-4))


@needs_numba
@pytest.mark.parametrize("name", list(CASES))
def test_compiled_step_equals_numpy_step(name):
    """The kernel implements the numpy step (droppers with blending, contact force, ABC rows,
    TC3 springs, mast constraints, LS slack droppers, Dirichlet rows): along 2000 steps of a
    pressing and lifting head, each step taken by both from the same state gives the same new
    state, contact force and monitoring outputs to 1e-12 relative."""
    params = CASES[name]
    ref = make_catenary(params, compiled=False)
    fast = make_catenary(params, compiled=True)
    assert fast.compiled and not ref.compiled
    worst_u = worst_m = worst_f = 0.0
    for k in range(2000):
        fast.set_state(ref.get_state())
        w = _head(ref, k)
        f_ref, f_fast = ref.step(w), fast.step(w)
        worst_f = max(worst_f, abs(f_fast - f_ref) / max(abs(f_ref), 1.0))
        u_ref, u_fast = ref.get_state()["U"], fast.get_state()["U"]
        worst_u = max(worst_u, np.abs(u_fast - u_ref).max() / max(np.abs(u_ref).max(), 1e-3))
        m_ref, m_fast = ref.monitors(), fast.monitors()
        worst_m = max(worst_m, np.abs(m_fast - m_ref).max() / max(np.abs(m_ref).max(), 1.0))
    assert worst_u <= 1e-12 and worst_m <= 1e-12 and worst_f <= 1e-12
    assert fast.uplift_at_support() == pytest.approx(ref.uplift_at_support(), abs=1e-14)
    if params.formulation == "LS" and params.slack_droppers:
        assert np.any(ref._dropper_tensions(ref._U[: 2 * ref.N], slack=False) < 0.0)


@needs_numba
@pytest.mark.parametrize(
    "name, two_blocks", [("SS", 1), ("SS", 0), ("SS-TC3-springs", 1), ("LS-slack", None)]
)
def test_compiled_run_equals_numpy_run(name, two_blocks):
    """Whole runs of 2000 steps agree to 1e-12, with the SS kernel's solve of both wires at
    once and with its general one (A w = r has condition number ~3e6 here, so a solver that
    rounds differently would drift apart at ~1e-10 per step: the kernel does dgtts2's
    operations exactly)."""
    ref = make_catenary(CASES[name], compiled=False)
    fast = make_catenary(CASES[name], compiled=True)
    if two_blocks is not None:
        flag = fast._packed.view("ipar")[kernels.SS_IPAR.index("two_blocks")]
        assert flag == 1
        fast._packed.view("ipar")[kernels.SS_IPAR.index("two_blocks")] = two_blocks
    for k in range(2000):
        w = _head(ref, k)
        assert fast.step(w) == pytest.approx(ref.step(w), rel=1e-12, abs=1e-9)
    u_ref = ref.get_state()["U"]
    assert np.abs(fast.get_state()["U"] - u_ref).max() <= 1e-12 * np.abs(u_ref).max()
    np.testing.assert_allclose(fast.monitors(), ref.monitors(), rtol=1e-12, atol=1e-12)


@needs_numba
def test_compiled_state_restore_refreshes_outputs():
    """set_state puts the compiled model's outputs back to the restored state (the FMU's
    rollback): stepping on after a restore repeats the outputs bit for bit."""
    cat = make_catenary(CatenaryParams(), compiled=True)
    for _ in range(50):
        cat.step(cat.contact_wire_at_pantograph() + 0.003)
    saved = cat.get_state()
    first = [cat.step(0.01) for _ in range(20)] + list(cat.monitors())
    cat.set_state(saved)
    assert cat.monitors()[0] == cat.contact_wire_at_pantograph()
    again = [cat.step(0.01) for _ in range(20)] + list(cat.monitors())
    assert first == again


@pytest.mark.parametrize("compiled", [False, pytest.param(True, marks=needs_numba)])
def test_failures_in_both_paths(compiled):
    """Both paths report a non-finite state with the step and the pantograph leaving the LS
    line with its position, and leave the model where it was."""
    cat = make_catenary(CatenaryParams(), compiled=compiled)
    cat._U[5] = np.nan
    with pytest.raises(FloatingPointError, match=r"step 1\)"):
        cat.advance(0.0)
    assert cat.j == 0
    ls = make_catenary(
        CatenaryParams(formulation="LS", spans=2, pantograph_position=119.0), compiled=compiled
    )
    with pytest.raises(ValueError, match="outside the LS line"):
        for _ in range(2000):
            ls.advance(100.0)
    assert 0 < ls.j < 2000 and ls.pantograph_x > 119.0


def test_numpy_path_without_numba():
    """With numba unavailable (PANTOCAT_NUMBA=0, as in a host without numba) the models run on
    the numpy path, and asking for the compiled path says what is missing."""
    code = textwrap.dedent("""
        from fmus.catenary import CatenaryParams, kernels, make_catenary
        assert not kernels.AVAILABLE
        cat = make_catenary(CatenaryParams())
        assert not cat.compiled
        f = [cat.step(cat.contact_wire_at_pantograph() + 0.002) for _ in range(5)]
        try:
            make_catenary(CatenaryParams(), compiled=True)
        except ValueError as err:
            assert "numba" in str(err)
        else:
            raise AssertionError("compiled=True without numba")
        print(f[-1])
    """)
    env = dict(os.environ, PANTOCAT_NUMBA="0")
    run = subprocess.run(
        [sys.executable, "-c", code], cwd=REPO, env=env, capture_output=True, text=True
    )
    assert run.returncode == 0, run.stderr
    # the same five steps on the numpy path in this process (where numba may be loaded)
    ref = make_catenary(CatenaryParams(), compiled=False)
    f = [ref.step(ref.contact_wire_at_pantograph() + 0.002) for _ in range(5)]
    assert float(run.stdout) == pytest.approx(f[-1], rel=1e-12)
    assert f[-1] > 50.0


PROBE = textwrap.dedent("""
    import json, os, sys
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    path = sys.argv[1]
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="c")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.setReal([vr["head_displacement"]], [0.01])
    for k in range(10):
        fmu.doStep(k * 7e-4, 7e-4)
    k = sys.modules["fmus.catenary.kernels"]
    stats = k.ss_step.stats if k.AVAILABLE else None
    print(json.dumps({"file": k.__file__, "available": k.AVAILABLE,
                      "hits": sum(stats.cache_hits.values()) if stats else 0,
                      "misses": sum(stats.cache_misses.values()) if stats else 0,
                      "force": fmu.getReal([vr["contact_force"]])[0]}))
    fmu.terminate()
    fmu.freeInstance()
""")


@pytest.mark.fmu
@needs_numba
def test_fmu_ships_and_uses_its_kernel_cache(catenary_fmu, tmp_path):
    """In a host that has not imported the package, the catenary FMU imports the core from its
    extracted resources and loads the kernels from the cache built into the FMU (no
    compilation); without numba the same FMU runs the numpy path to the same result."""
    import zipfile

    names = zipfile.ZipFile(catenary_fmu).namelist()
    for kernel in kernels.ENTRY_POINTS:
        assert any(f"__pycache__/kernels.{kernel}-" in n and n.endswith(".nbi") for n in names)
    (tmp_path / "probe.py").write_text(PROBE)
    runs = {}
    for flag in ("1", "0"):
        env = dict(os.environ, PANTOCAT_NUMBA=flag)
        env.pop("PYTHONPATH", None)
        run = subprocess.run(
            [sys.executable, "probe.py", str(catenary_fmu)],
            cwd=tmp_path,
            env=env,
            capture_output=True,
            text=True,
        )
        assert run.returncode == 0, run.stderr
        runs[flag] = json.loads(run.stdout.strip().splitlines()[-1])
    fast, plain = runs["1"], runs["0"]
    assert "resources" in fast["file"] and Path(fast["file"]).parent.name == "catenary"
    assert fast["available"] and fast["hits"] >= 1 and fast["misses"] == 0
    assert not plain["available"]
    assert fast["force"] == pytest.approx(plain["force"], rel=1e-12)
