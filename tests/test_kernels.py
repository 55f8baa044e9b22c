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
from scipy.linalg import lapack

from fmus.catenary import CatenaryParams, kernels, make_catenary, moving
from fmus.catenary.beam import beam_operators
from fmus.catenary.params import THESIS_GRID

REPO = Path(__file__).resolve().parent.parent
needs_numba = pytest.mark.skipif(not kernels.AVAILABLE, reason="numba is not importable")


@pytest.fixture(scope="session")
def catenary_fmu(all_fmus):
    """The session's catenary.fmu (built with the project's build command, tests/conftest.py)."""
    return all_fmus / "catenary.fmu"


CASES = {
    "SS": CatenaryParams(),
    "SS-thesis-grid": CatenaryParams(**THESIS_GRID),  # four-node masts, every column cached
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
@pytest.mark.slow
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


# ------------------------------------------------- SS mast columns (issue 13, item 7)
PATHS = [False, pytest.param(True, marks=needs_numba)]
MAST_CASES = ["SS-thesis", "SS-nearest-node-masts", "SS-3-spans"]


# the whole-inverse mode's runs leave the fast tier (they run in the README's command and CI)
@pytest.fixture(params=["on-demand", pytest.param("whole", marks=pytest.mark.slow)])
def column_mode(request, monkeypatch):
    """The cache of columns of A_carrier^-1 as a long domain has it (two per mast and two
    spare, solved on demand) or as a small one (every column, solved up front)."""
    if request.param == "on-demand":
        monkeypatch.setattr(moving, "FULL_INVERSE_BYTES", 0)
    return request.param


def _carrier_inverse(cat):
    """A_carrier^-1 of an SS model with 'thesis-abc' boundaries, N x N: the dense inverse of
    the carrier's tridiagonal matrix, assembled here from beam_operators (numpy.linalg.inv,
    not the model's LU factors)."""
    p = cat.p
    assert p.boundary in ("thesis-abc", "thesis-abc-springs")
    op = beam_operators(p.carrier_wire, cat.v, p.dx, p.dt, cat.N, "abc")
    A = np.diag(op.a_diag) + np.diag(op.a_lower, -1) + np.diag(op.a_upper, 1)
    return np.linalg.inv(A)


def _full_inverse_reference(params):
    """The numpy path as it was with the N x N matrix: every column of A_carrier^-1 solved
    up front (LAPACK dgttrs(A_c, I)), slot n holding column n, no cache."""
    ref = make_catenary(params, compiled=False)
    G = lapack.dgttrs(*ref._lu_c, np.eye(ref.N))[0]
    ref._cols = np.ascontiguousarray(G.T)  # row n = column n of G
    ref._whole_inverse = True  # G[:, nm] as the model did (also where the test solves on demand)
    return ref, G


@pytest.mark.parametrize("compiled", PATHS)
@pytest.mark.parametrize("name", MAST_CASES)
def test_mast_columns_are_columns_of_the_carrier_inverse(name, compiled, column_mode):
    """The SS mast constraints use cached columns of A_carrier^-1: on demand, two per mast
    and two spare (N values each), a column solved when a mast first needs it; along a run in
    which the masts cross a span's nodes and leave and enter the domain (many more distinct
    columns than slots), every cached column is the column of the dense inverse (1e-12 of its
    largest entry) and of the N x N matrix dgttrs(A_c, I) the model held before (numpy: bit
    for bit; compiled, dgtts2's operations in the kernel: to 1e-15); the run agrees with the
    whole-inverse reference."""
    params = CASES[name]
    cat = make_catenary(params, compiled=compiled)
    ref, G = _full_inverse_reference(params)
    inv = _carrier_inverse(cat)
    scale = np.abs(inv).max()
    np.testing.assert_allclose(G, inv, rtol=0, atol=1e-12 * scale)
    N = cat.N
    slots = 2 * (params.spans + 2) + 2 if column_mode == "on-demand" else N
    assert cat._cols.shape == (slots, N)
    if column_mode == "whole":
        assert np.array_equal(cat._col_node, np.arange(N))
    seen: set[int] = set()
    for k in range(1400):  # 68 m: more than a span
        cat.step(_head(ref, k))
        ref.step(_head(ref, k))
        if column_mode == "whole" and k < 1399:  # solved up front, never changes: at the end
            continue
        held = cat._col_node >= 0
        nodes = cat._col_node[held]
        seen.update(nodes.tolist())
        assert np.unique(nodes).size == nodes.size
        assert np.array_equal(cat._slot_of[nodes], np.flatnonzero(held))
        assert np.count_nonzero(cat._slot_of >= 0) == nodes.size
        np.testing.assert_allclose(cat._cols[held], inv.T[nodes], rtol=0, atol=1e-12 * scale)
        if compiled:
            np.testing.assert_allclose(cat._cols[held], G.T[nodes], rtol=0, atol=1e-15 * scale)
        else:
            assert np.array_equal(cat._cols[held], G.T[nodes])
    if column_mode == "on-demand":
        assert len(seen) > 3 * slots  # columns were evicted and solved again as masts moved
    u = ref.get_state()["U"]
    assert np.abs(cat.get_state()["U"] - u).max() <= 1e-12 * np.abs(u).max()


@pytest.mark.parametrize("name", MAST_CASES + ["SS-TC3-springs"])
@pytest.mark.slow
def test_cached_mast_columns_run_as_the_full_inverse(name, column_mode):
    """The numpy path with its column cache runs bit for bit as with the whole N x N
    A_carrier^-1 (the reference above), and the compiled path to 1e-12, over 2000 steps."""
    params = CASES[name]
    ref, _ = _full_inverse_reference(params)
    cat = make_catenary(params, compiled=False)
    fast = make_catenary(params, compiled=True) if kernels.AVAILABLE else None
    for k in range(2000):
        w = _head(ref, k)
        f = ref.step(w)
        assert cat.step(w) == f
        if fast is not None:
            assert fast.step(w) == pytest.approx(f, rel=1e-12, abs=1e-9)
    u = ref.get_state()["U"]
    assert np.array_equal(cat.get_state()["U"], u)
    assert np.array_equal(cat.monitors(), ref.monitors())
    if fast is not None:
        assert np.abs(fast.get_state()["U"] - u).max() <= 1e-12 * np.abs(u).max()


@pytest.mark.parametrize("compiled", PATHS)
def test_state_restore_is_independent_of_the_column_cache(compiled, monkeypatch):
    """get_state/set_state (the FMU's get/setFMUstate and serialization) carry U and j, not
    the column cache (solved on demand here): restored into the same model (its cache holding
    the columns of later steps) and into a fresh one (an empty cache), the steps after repeat
    bit for bit."""
    monkeypatch.setattr(moving, "FULL_INVERSE_BYTES", 0)
    params = CASES["SS-3-spans"]
    cat = make_catenary(params, compiled=compiled)
    for k in range(300):
        cat.step(_head(cat, k))
    saved = cat.get_state()
    before = cat._col_node.copy()

    def go_on(model):
        return [model.step(_head(model, 300 + k)) for k in range(900)] + [
            *model.monitors(),
            *model.get_state()["U"],
        ]

    first = go_on(cat)
    assert not np.array_equal(np.sort(cat._col_node), np.sort(before))  # the cache moved on
    cat.set_state(saved)
    fresh = make_catenary(params, compiled=compiled)
    fresh.set_state(saved)
    assert np.all(fresh._col_node == -1)
    assert go_on(cat) == first
    assert go_on(fresh) == first


@pytest.mark.parametrize("compiled", PATHS)
def test_long_ss_domain_memory_is_linear_in_nodes(compiled):
    """40 spans (6001 nodes) held A_carrier^-1 twice (N x N, 550 MiB); the column cache of its
    up to 41 masts is 86 x 6001 values (4 MiB): building the model and stepping it (every
    column solved in the first step) stays under 32 MiB of Python allocations (tracemalloc)."""
    import tracemalloc

    params = CatenaryParams(spans=40, **THESIS_GRID)
    make_catenary(CatenaryParams(**THESIS_GRID), compiled=compiled).advance(0.0)  # first calls
    tracemalloc.start()
    try:
        cat = make_catenary(params, compiled=compiled)
        for _ in range(20):
            cat.advance(120.0)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert cat._cols.shape == (86, 6001)  # not every column: 6001^2 doubles are 275 MiB
    assert peak < 32 * 2**20, peak / 2**20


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
