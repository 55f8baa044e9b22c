"""Several pantographs on one catenary (docs/pantographs.md): the cores' N contact points in
LS and in one moving SS domain, checked against the one-pantograph model, linearity, the
numpy reference and the LS."""

from __future__ import annotations

import re
from dataclasses import replace

import numpy as np
import pytest

from fmus.catenary import CatenaryParams, kernels, make_catenary
from fmus.pantograph.core import TwoMassPantograph
from master import post
from master.case import load_case
from master.cosim import run_train_in_process
from master.registry import catenary_values, pantograph_values

GRID = {"dx": 0.2, "dt": 3.5e-4, "speed_kmh": 250.0}


def _forced(model, forces, steps: int) -> np.ndarray:
    """The monitors of ``steps`` steps under prescribed forces per pantograph (ramped)."""
    out = []
    for j in range(steps):
        f = np.asarray(forces, dtype=float) * min(1.0, j / 200)
        model.advance(float(f[0]), f[1:])
        out.append(model.monitors().copy())
    return np.array(out)


@pytest.mark.parametrize("formulation", ["LS", "SS"])
def test_a_second_pantograph_alone_is_the_single_pantograph_at_its_place(formulation):
    """Pantograph 2 (100 m behind) pushing with pantograph 1 at 0 N is the one-pantograph
    model whose pantograph runs where pantograph 2 runs: its contact wire, uplift and position
    equal to round-off (LS: the same line; SS: the same domain, the single pantograph placed
    at pantograph 2's place in it)."""
    p2 = CatenaryParams(formulation=formulation, pantograph_offsets=(-100.0,), **GRID)
    two = make_catenary(p2)
    x2 = p2.pantograph_position - 100.0
    if formulation == "LS":
        p1 = replace(p2, pantograph_offsets=()).with_changes(pantograph_position=x2)
    else:
        p1 = replace(p2, pantograph_offsets=()).with_changes(
            spans=p2.spans, pantograph_position=x2, start_offset=p2.start_offset
        )
    one = make_catenary(p1)
    a = _forced(two, [0.0, 150.0], 1500)
    b = _forced(one, [150.0], 1500)
    k = 3 + p2.dropper_outputs
    assert np.abs(a[:, k : k + 3] - b[:, :3]).max() <= 1e-12 * np.abs(b[:, :3]).max()


@pytest.mark.parametrize("formulation", ["LS", "SS"])
def test_two_pantographs_superpose_on_the_linear_catenary(formulation):
    """Without slackening droppers the catenary is linear: the dynamic response to two contact
    forces is the sum of the responses to each alone (pantograph 1's contact wire and
    pantograph 2's)."""
    p = CatenaryParams(
        formulation=formulation, pantograph_offsets=(-60.0,), slack_droppers=False, **GRID
    )
    rest = _forced(make_catenary(p), [0.0, 0.0], 1200)
    both = _forced(make_catenary(p), [150.0, 120.0], 1200) - rest
    first = _forced(make_catenary(p), [150.0, 0.0], 1200) - rest
    second = _forced(make_catenary(p), [0.0, 120.0], 1200) - rest
    k = 3 + p.dropper_outputs
    for col in (0, k):  # the contact wire at either pantograph
        err = np.abs(both[:, col] - first[:, col] - second[:, col]).max()
        assert err <= 1e-9 * np.abs(both[:, col]).max(), col


@pytest.mark.parametrize("formulation", ["LS", "SS"])
def test_several_pantographs_numpy_and_compiled_agree(formulation):
    p = CatenaryParams(formulation=formulation, pantograph_offsets=(-40.0, -90.0), **GRID)
    a, b = make_catenary(p, compiled=False), make_catenary(p, compiled=True)
    ra, rb = (_forced(m, [150.0, 130.0, 110.0], 1500) for m in (a, b))
    assert ra.shape[1] == 3 + p.dropper_outputs + 6
    agree = 1e-12 if formulation == "LS" else kernels.RUN_ROUND_OFF  # the SS's solve rounds
    assert np.abs(ra - rb).max() <= agree * np.abs(ra).max()  # differently (kernels.py)


def _train_rows(formulation: str, offset: float, t_end: float):
    """The EN pantograph twice, ``offset`` apart, on the EN 50318 line at 250 km/h (dx 0.2 m),
    the rear pantograph from 30 m: the cores' coupled loop."""
    case = load_case("en50318")
    cat = catenary_values(case)[1]
    pan = pantograph_values(case, cat.dt)[1]
    if formulation == "LS":
        p = cat.with_changes(
            pantograph_offsets=(offset,), spans=14, pantograph_position=30.0 - offset, **GRID
        )
    else:
        p = CatenaryParams(formulation="SS", pantograph_offsets=(offset,), **GRID)
        p = p.with_changes(start_offset=30.0 - offset - p.pantograph_position)
    model = make_catenary(p)
    pans = [
        TwoMassPantograph(
            replace(pan, initial_head_displacement=model.contact_wire_at_pantograph(k)), p.dt
        )
        for k in range(2)
    ]
    return run_train_in_process(model, pans, t_end, p.dt), p.dt


@pytest.mark.slow  # 4 s of SS and of LS with two pantographs
def test_ss_follows_the_ls_for_each_pantograph():
    """One moving domain holding both pantographs (100 m apart) against the LS: fits of at
    least 0.95 (head) and 0.9 (filtered force) for each, the trailing one included (which
    loses contact here in both), no spurious contact loss (within 0.5 percentage points)."""
    (ls, dt), (ss, _) = _train_rows("LS", -100.0, 4.0), _train_rows("SS", -100.0, 4.0)
    assert np.allclose(ls[:, :, 6], ss[:, :, 6])  # the same places on the line
    for k in range(2):
        fl, fs = (post.lowpass(r[:, k, 1], dt) for r in (ls, ss))
        assert post.fit(ss[:, k, 2], ls[:, k, 2]) >= 0.95, k
        assert post.fit(fs, fl) >= 0.9, k
        loss = [100.0 * np.mean(r[:, k, 1] == 0.0) for r in (ss, ls)]
        assert loss[0] <= loss[1] + 0.5, (k, loss)  # percentage points


@pytest.mark.parametrize(
    ("changes", "words"),
    [
        ({"pantograph_offsets": (-50.0, -100.0, -150.0, -200.0)}, "5 pantographs"),
        ({"pantograph_offsets": (-5.0,)}, "5 m apart: less than 10 m"),
        ({"pantograph_offsets": (-100.0,), "spans": 2}, "pantograph 1 (offset 0 m) is at 110"),
        (
            {"pantograph_offsets": (-100.0,), "spans": 3, "pantograph_position": 120.0},
            "pantograph 2 (offset -100 m) is at 20 m in the SS domain",
        ),
        (
            {"pantograph_offsets": (-200.0,), "formulation": "LS", "pantograph_position": 150.0},
            "off the LS line",
        ),
    ],
)
def test_a_train_that_does_not_fit_is_refused(changes, words):
    with pytest.raises(ValueError, match=re.escape(words)):
        CatenaryParams(**{**GRID, **changes})


@pytest.mark.fmu
@pytest.mark.parametrize("coupling", ["jacobi", "gauss-seidel"])
def test_the_fmus_of_a_train_equal_the_in_process_loop(all_fmus, coupling):
    """Three FMUs (the catenary with pantographs = 2 and two 2-mass pantographs), co-simulated
    through fmpy in both coupling orders, give the in-process loop's rows for each pantograph
    (1e-9): the indexed variables, the initial heads and the stepping order agree."""
    from fmus.pantograph.core import parameter_set
    from master.cosim import CoSimSetup, run_fmus
    from master.cosim.engine import TrainMember

    t_end, off = 1.0, -60.0
    p = CatenaryParams(formulation="SS", pantograph_offsets=(off,), **GRID)
    cat = make_catenary(p)
    pans = [
        TwoMassPantograph(
            parameter_set(
                "en50318",
                static_uplift=337.782,
                initial_head_displacement=cat.contact_wire_at_pantograph(k),
            ),
            p.dt,
        )
        for k in range(2)
    ]
    ref = run_train_in_process(cat, pans, t_end, p.dt, coupling)
    values = parameter_set("en50318", static_uplift=337.782).structured()
    values["dt"] = p.dt
    pan_fmu = all_fmus / "pantograph_2mass.fmu"
    setup = CoSimSetup(
        all_fmus / "catenary.fmu",
        pan_fmu,
        {"formulation": "SS", "pantographs": 2, "pantograph[2].offset": off, **GRID},
        values,
        t_end,
        p.dt,
        coupling=coupling,
        train=[TrainMember(pan_fmu, values)],
    )
    rows: list = []
    run_fmus(setup, rows.append)
    fmu = np.array(rows)
    nd = p.dropper_outputs
    first = fmu[:, :7]
    second = np.column_stack([fmu[:, 0], fmu[:, 7 + nd : 13 + nd]])
    for k, got in enumerate((first, second)):
        want = ref[:, k, :]
        assert got.shape == want.shape
        for col in range(1, 7):
            scale = max(np.abs(want[:, col]).max(), 1e-12)
            assert np.abs(got[:, col] - want[:, col]).max() <= 1e-9 * scale, (k, col)
    assert ref[:, 1, 1].max() > 100.0  # the second pantograph pressed


def test_a_case_with_several_pantographs_reads_and_writes_back(tmp_path):
    """[[pantographs]] (offsets, each its own model and values), --set pantographs.N.key,
    case.toml written back, the catenary's indexed values; one-line errors."""
    from master.case import Case, load_case, write_case
    from master.errors import CaseError

    eff = load_case("en50318-double", ["pantographs.2.static_uplift=300.0"])
    assert [p.offset for p in eff.pantographs] == [0.0, -200.0]
    assert eff.pantographs[1].values["static_uplift"] == 300.0
    assert eff.pantograph.values["static_uplift"] == 337.782
    values, params = catenary_values(eff)
    assert values["pantographs"] == 2 and values["pantograph[2].offset"] == -200.0
    assert params.pantographs == 2 and params.pantograph_offsets == (-200.0,)
    write_case(eff, tmp_path / "case.toml")
    again = load_case(str(tmp_path / "case.toml"))
    assert again.tables() == eff.tables()
    one = load_case("en50318")
    assert "pantographs" not in one.tables() and one.extra_pantographs == []
    for tables, words in (
        ({"pantographs": [{"model": "2mass"}, {"model": "2mass"}]}, "pantograph 2 in"),
        ({"pantograph": {}, "pantographs": [{}]}, "[pantograph] and [[pantographs]] both"),
        ({"pantographs": [{"offset": 5.0}]}, "offset = 5.0 for the first pantograph"),
    ):
        with pytest.raises(CaseError, match=re.escape(words)):
            Case.from_tables({"name": "x", **tables}, "x")
    with pytest.raises(CaseError, match="pantographs.N.key with N from 1 to 2"):
        load_case("en50318-double", ["pantographs.3.static_uplift=1"])


def test_a_sweep_collects_each_pantographs_statistics():
    """A sweep's outputs pantographs.K.* read pantograph K of a run's summary (1: the first,
    the top-level keys); a K beyond the run's pantographs is empty; an unknown name is one
    line naming the form."""
    from master.sweep import SweepError, parse_sweep
    from master.sweep.outputs import summary_value

    summary = {
        "contact_force": {"std": 35.6},
        "pantographs": [
            {"number": 1, "contact_force": {"std": 35.6}},
            {"number": 2, "contact_force": {"std": 53.6}},
        ],
    }
    assert summary_value(summary, "pantographs.2.contact_force.std") == 53.6
    assert summary_value(summary, "pantographs.1.contact_force.std") == 35.6
    assert summary_value(summary, "pantographs.3.contact_force.std") is None
    data = {
        "base": "en50318-double-ls",
        "outputs": ["pantographs.2.contact_force.std"],
        "parameters": {"pantographs": {"2": {"offset": [-100.0, -200.0]}}},
    }
    sweep = parse_sweep(data, "double")
    assert sweep.outputs == ("pantographs.2.contact_force.std",)
    with pytest.raises(SweepError, match="pantographs.K. before any of contact_force"):
        parse_sweep({**data, "outputs": ["pantographs.2.contact_force.median"]}, "double")
