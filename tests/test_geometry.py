"""The catenary's geometry record (fmus/catenary/geometry.py), what the pictures draw from:

- saved and read back it is the same record, and reading it needs numpy alone (no scipy, no
  numba, no model);
- it places the droppers as the model does: the tensions it computes from the model's own
  wires after some steps (the SS's domain placed on the line by its offset) equal the model's
  ``dropper_forces`` for the span under the pantograph, and at rest they are the static
  tensions: SS and LS, periodic and with stitch wires (the law itself is the one both step
  with; tests/test_scene.py checks it against the compiled kernel of the FMU);
- a run folder without a record (written before it existed) is drawn from a model built from
  its case.toml, the same record.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from fmus.catenary import geometry
from master.case import load_case, write_case
from master.registry import catenary_values, drop_ss_keys


def _model(name: str):
    from fmus.catenary.moving import make_catenary

    case = load_case(name)
    drop_ss_keys(case)
    return make_catenary(catenary_values(case)[1], compiled=False)


def _same(a, b) -> None:
    assert type(a) is type(b)
    for f in a.__dataclass_fields__:
        x, y = getattr(a, f), getattr(b, f)
        if isinstance(x, geometry.LineGeometry):
            _same(x, y)
        elif isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and np.array_equal(x, y), f
        else:
            assert x == y and type(x) is type(y), f


def _span_under(g, x: float) -> tuple[float, float]:
    s = g.supports if g.supports.size else np.arange(0.0, x + 2 * g.span, g.span)
    return float(s[s <= x].max()), float(s[s > x].min())


@pytest.mark.parametrize(
    "name", ["thesis-tc1", "stitched", pytest.param("stitched-ls", marks=pytest.mark.slow)]
)
def test_record_round_trip_and_dropper_law(name, tmp_path):
    model = _model(name)
    record = model.geometry()
    back = geometry.load(record.save(tmp_path / "g.npz"))
    _same(record, back)
    w0c, w0w = back.static(0)
    _, rest = back.droppers_at(0, w0c, w0w)
    assert rest.max() == pytest.approx(back.static_tension_max(), rel=1e-6)
    for _ in range(40):
        model.step(model.contact_wire_at_pantograph() + 0.002)
    _, wc, ww = model.fields()
    sx, sz = model.stitch_fields()
    xd, tension = back.droppers_at(model.j, wc, ww, sz if sx.size else None)
    xl = xd + back.offset(model.j)
    lo, hi = _span_under(back, model.pantograph_x)
    mine = np.flatnonzero((xl >= lo - 1e-9) & (xl < hi - 1e-9))
    mine = mine[np.argsort(xl[mine])]
    fmu = model.dropper_forces()
    assert mine.size >= 5 and np.all(fmu[mine.size :] == 0.0)
    np.testing.assert_allclose(tension[mine], fmu[: mine.size], rtol=1e-10, atol=1e-9)
    if "stitched" in name:
        xs, zs = back.stitch_polyline(back.x + back.offset(model.j), wc, sz)
        assert xs.size and np.isnan(xs).sum() == np.isnan(zs).sum() > 0


def test_load_refuses_other_files(tmp_path):
    path = tmp_path / "other.npz"
    np.savez(path, x=np.zeros(3))
    with pytest.raises(ValueError, match="is not a catenary geometry record"):
        geometry.load(path)


def test_reading_a_record_needs_numpy_alone():
    code = (
        "import sys; import fmus.catenary.geometry; "
        "print(sorted(m.split('.')[0] for m in sys.modules if m.split('.')[0] in "
        "('scipy', 'numba', 'matplotlib')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_a_folder_without_a_record_is_refused(tmp_path):
    """A run folder without its geometry record: one CaseError naming the file (was: the
    catenary rebuilt from case.toml, whose line file may have changed since the run)."""
    from master.errors import CaseError
    from master.pictures.scene import GEOMETRY_FILE, Scene

    write_case(load_case("thesis-tc1"), tmp_path / "case.toml")
    with pytest.raises(CaseError, match=f"{GEOMETRY_FILE} is missing"):
        Scene.from_run(tmp_path)
