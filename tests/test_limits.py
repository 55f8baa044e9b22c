"""The limits checked before a run (master/limits.py): the explicit coupling's stability bound
against the coupled cores themselves, the size limits of a run and a sweep through the
command line (one line, exit 2, nothing written)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from master import limits
from master.errors import CaseError
from tests.cli_helpers import cli_in_process, refused

REPO = Path(__file__).resolve().parent.parent


def test_held_force_map_grows_as_stated():
    """The head on the contact spring, integrated exactly under the force of the step's start:
    the one-step map's eigenvalues have modulus sqrt(1 + (w h)^2 / 2), for every w h (the
    energy the explicit exchange feeds in, which the limit bounds)."""
    for wh in (0.05, 0.25, 1.0, 3.0):
        h, w = 1e-3, wh / 1e-3
        step = np.array([[1 - wh**2 / 2, h], [-(w**2) * h, 1.0]])
        assert np.abs(np.linalg.eigvals(step)) == pytest.approx(math.sqrt(1 + wh**2 / 2))


def _contact_loss(head_mass: float, dt: float) -> float:
    """Per cent of 0.4-2 s with no contact: TC1's catenary (the thesis's SS) and pantograph with
    a lighter head, coupled in-process (the FMUs' loop on their cores)."""
    from fmus.catenary import CatenaryParams, make_catenary
    from fmus.pantograph.core import TwoMassPantograph, parameter_set
    from master.cosim import run_in_process

    cat = make_catenary(CatenaryParams.thesis_ss(dt=dt))
    params = parameter_set(
        "en50318",
        static_uplift=260.0,
        head_mass=head_mass,
        initial_head_displacement=cat.contact_wire_at_pantograph(),
    )
    rows = run_in_process(cat, TwoMassPantograph(params, dt), 2.0, dt)
    keep = rows[:, 0] >= 0.4
    return 100.0 * float(np.mean(rows[keep, 1] <= 0.0))


@pytest.mark.slow
def test_the_limit_separates_converged_from_spurious_contact_loss():
    """Below the limit (w h = 0.18: a 0.75 kg head at 0.7 ms) the contact loss is that of a 4x
    smaller step to within half a percentage point; above it (w h = 0.27, 0.35 kg) the run at
    0.7 ms loses contact a tenth of the time or more where the smaller step (w h = 0.07) stays
    under one per cent: the loss is the coupling's, not the physics'."""
    k = 50e3
    for mass, below in ((0.75, True), (0.35, False)):
        wh = math.sqrt(k / mass) * 7e-4
        assert (wh <= limits.COUPLING_LIMIT) == below
        coarse, fine = _contact_loss(mass, 7e-4), _contact_loss(mass, 1.75e-4)
        assert fine < 1.0, (mass, fine)
        if below:
            assert abs(coarse - fine) < 0.5, (mass, coarse, fine)
        else:
            assert coarse > 10.0, (mass, coarse, fine)


def test_check_coupling_refuses_notes_and_names_the_fix():
    k, h = 50e3, 7e-4
    assert limits.check_coupling(k, 7.2, h) is None  # the default head: w h = 0.058
    note = limits.check_coupling(k, 1.0, h)  # w h = 0.16
    assert note is not None and "near the explicit coupling's limit" in note
    with pytest.raises(CaseError) as err:
        limits.check_coupling(k, 0.05, h)  # w h = 0.70
    msg = str(err.value)
    assert "\n" not in msg and "= 0.7 exceeds 0.2" in msg
    # each fix it names is at the limit (passes, with a note at most)
    step = float(msg.split("catenary.dt) <= ")[1].split(" s")[0])
    mass = float(msg.split("a head mass >= ")[1].split(" kg")[0])
    stiff = float(msg.split("a contact stiffness <= ")[1].split(" N/m")[0])
    for args in ((k, 0.05, step * 0.999), (k, mass * 1.001, h), (stiff * 0.999, 0.05, h)):
        limits.check_coupling(*args)
    assert "declares no head.mass" in (limits.check_coupling(k, None, h) or "")


@pytest.mark.parametrize(
    "sets, words",
    [
        (["pantograph.head.mass=0.05"], ["explicit coupling is unstable", "head.mass"]),
        (["simulation.t_end=1e20"], ["steps (limit 1e+08)", "--allow-large"]),
        (
            ["simulation.t_end=20000", "simulation.fields_interval=0"],
            ["would write about", "GB (limit 5.37 GB)", "--allow-large"],
        ),
    ],
    ids=["coupling", "steps", "bytes"],
)
def test_run_too_large_or_unstable_is_refused_before_anything(tmp_path, sets, words):
    """Before any FMU is built or any file written (an empty FMU folder stays empty)."""
    fmu_dir = tmp_path / "fmus"
    fmu_dir.mkdir()
    out = tmp_path / "out"
    args = ["--fmu-dir", str(fmu_dir), "run", "--out", str(out)]
    r = cli_in_process([*args, *[x for s in sets for x in ("--set", s)]], tmp_path)
    refused(r, *words)
    assert not out.exists() and list(fmu_dir.iterdir()) == []


def test_output_bytes_counts_rows_columns_and_fields():
    # 1000 steps recorded every 2nd: 501 rows of 16 columns (+1 filtered) and 16 raw, and
    # 11 fields rows of 302 values
    got = limits.output_bytes(1000, 2, 16, (11, 302))
    assert got == 501 * 17 * 22 + 501 * 16 * 8 + 11 * 302 * 22


def test_sweep_of_a_million_runs_is_refused_at_once(tmp_path):
    """A sweep grid of 10^6 points: refused with the count before any case is made (no output
    folder); the count comes from the parameter lists, without expanding them."""
    (tmp_path / "big.toml").write_text(
        'base = "thesis-tc1"\n'
        "[parameters]\n"
        "catenary.speed_kmh = {start = 100.0, stop = 300.0, num = 1000}\n"
        "pantograph.static_uplift = {start = 200.0, stop = 300.0, num = 1000}\n"
    )
    r = cli_in_process(
        ["sweep", str(tmp_path / "big.toml"), "--out", str(tmp_path / "o")], tmp_path
    )
    refused(r, "1,000,000 runs (limit 10,000)", "--allow-large")
    assert not (tmp_path / "o").exists()


def _long_line(folder: Path, spans: int) -> Path:
    """A line file of ``spans`` equal spans of 60 m (9 designed droppers each)."""
    (folder / "supports.csv").write_text(
        "position\n" + "".join(f"{60 * i}\n" for i in range(spans + 1))
    )
    path = folder / "long.toml"
    path.write_text('supports_csv = "supports.csv"\n[defaults]\ndropper_count = 9\n')
    return path


def _case(folder: Path, line: Path, formulation: str) -> Path:
    """A case on ``line`` at dx = 0.1 m, 250 km/h."""
    path = folder / "case.toml"
    path.write_text(
        f'[simulation]\nt_end = 0.1\n[catenary]\nformulation = "{formulation}"\n'
        f'line_file = "{line.name}"\ndx = 0.1\ndt = 0.00035\n'
        '[pantograph]\nmodel = "2mass"\nparameter_set = "en50318"\n'
    )
    return path


def _capped(limit_bytes: int):
    """A preexec_fn: the child's address space capped (ulimit -v), as on a small machine."""
    import resource

    return lambda: resource.setrlimit(resource.RLIMIT_AS, (limit_bytes, limit_bytes))


@pytest.mark.slow
@pytest.mark.parametrize("formulation", ["LS", "SS"])
def test_a_huge_line_is_refused_before_it_is_built(tmp_path, formulation):
    """A line of 20,000 spans (a static solution of 12 million nodes per wire at dx = 0.1 m,
    about 49 GB) in a process capped at 3 GiB: one line naming the size and the limit, exit 2,
    no FMU built, nothing written; before, the LS took the machine's memory until the kernel
    killed it and the SS segfaulted in SuperLU."""
    import subprocess
    import sys

    line = _long_line(tmp_path, 20_000)
    fmu_dir, out = tmp_path / "fmus", tmp_path / "out"
    case = _case(tmp_path, line, formulation)
    r = subprocess.run(
        [sys.executable, "-m", "master", "--fmu-dir", str(fmu_dir), "run", str(case),
         "--out", str(out)],
        capture_output=True, text=True, cwd=tmp_path, preexec_fn=_capped(3 * 2**30),
    )  # fmt: skip
    refused(r, "static solution", "12,000,001 nodes per wire", "limit 4.29 GB", "--allow-large")
    assert not out.exists() and not fmu_dir.exists()


@pytest.mark.slow
def test_allow_large_does_not_build_what_cannot_fit(tmp_path):
    """--allow-large lifts the project's limit, not the memory there is: a line of 2,000
    spans at dx = 0.1 m (about 4.9 GB to build) in a process capped at 3 GiB is refused in one
    line naming what the process can still allocate, by the master and by the model itself
    (the catenary FMU's check, a ValueError, before anything is allocated)."""
    import subprocess
    import sys

    line = _long_line(tmp_path, 2_000)
    case = _case(tmp_path, line, "LS")
    r = subprocess.run(
        [sys.executable, "-m", "master", "--fmu-dir", str(tmp_path / "fmus"), "run", str(case),
         "--allow-large", "--out", str(tmp_path / "out")],
        capture_output=True, text=True, cwd=tmp_path, preexec_fn=_capped(3 * 2**30),
    )  # fmt: skip
    refused(r, "1,200,001 nodes per wire", "can still allocate")
    assert not (tmp_path / "out").exists()
    code = (
        "from fmus.catenary.params import CatenaryParams\n"
        "from fmus.catenary.fixed import LargeScaleCatenary\n"
        f"p = CatenaryParams(formulation='LS', line_file={str(line)!r}, dx=0.1, dt=3.5e-4)\n"
        "try:\n    LargeScaleCatenary(p)\nexcept ValueError as err:\n    print(err)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       cwd=REPO, preexec_fn=_capped(3 * 2**30))  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "can still allocate" in r.stdout and "1,200,001 nodes per wire" in r.stdout


@pytest.mark.slow
def test_the_static_memory_projection_bounds_what_building_takes(tmp_path):
    """fmus.catenary.fixed.STATIC_BYTES_PER_NODE is an upper bound of the peak RSS that
    building a line's static solution adds (LS and the SS on the line: its static solution
    of the whole line), and not a loose one: within a factor 4 of it, on 200 spans. The peak
    is the build's own: reset after the warm-up (a cold kernel cache's compile peaks higher)."""
    import subprocess
    import sys

    line = _long_line(tmp_path, 200)
    code = (
        "import sys\n"
        "from fmus.catenary.params import CatenaryParams\n"
        "from fmus.catenary.moving import make_catenary\n"
        "from fmus.catenary.fixed import static_line_bytes\n"
        "def status(key):\n"
        "    return next(int(r.split()[1]) * 1024 for r in open('/proc/self/status')\n"
        "                if r.startswith(key))\n"
        "form = sys.argv[1]\n"
        "make_catenary(CatenaryParams(formulation=form, line_file='mixed-spans'))  # warm\n"
        "open('/proc/self/clear_refs', 'w').write('5')  # the peak (VmHWM) from here on\n"
        "rss0 = status('VmRSS:')\n"
        f"p = CatenaryParams(formulation=form, line_file={str(line)!r})\n"
        "make_catenary(p)\n"
        "print(status('VmHWM:') - rss0, static_line_bytes(p))\n"
    )
    for form in ("LS", "SS"):
        r = subprocess.run([sys.executable, "-c", code, form], capture_output=True, text=True,
                           cwd=REPO)  # fmt: skip
        assert r.returncode == 0, r.stderr
        grown, projected = map(int, r.stdout.split())
        assert projected / 4 < grown <= projected, (form, grown, projected)
