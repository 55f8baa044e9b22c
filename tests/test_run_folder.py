"""A run owns its output folder (issue 13): no file of an earlier run stays beside the new
results, a folder of another case is refused unless ``--force``, a folder another run holds
is refused, and two runs started together into one folder never mix."""

from __future__ import annotations

import fcntl
import json
import os
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

import pytest

import master
from master.files import read_timeseries_csv

pytestmark = pytest.mark.fmu
SHORT = ["--set", "simulation.t_end=0.3", "--no-post-workers"]


def _cmd(args):
    return [sys.executable, "-m", "master", *args]


def _env(fmu_dir):
    return dict(os.environ, PANTOCAT_FMU_DIR=str(fmu_dir))


def _cli(args, cwd, fmu_dir):
    return subprocess.run(
        _cmd(args), cwd=cwd, env=_env(fmu_dir), capture_output=True, text=True, timeout=600
    )


def _tree(folder: Path) -> dict:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def _consistent(out: Path) -> dict:
    """The folder's files all come from one run: the case, the summary, the rows and
    fields.csv agree; returns the case."""
    case = tomllib.loads((out / "case.toml").read_text())
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "ok"
    assert s["case"] == case["name"]
    assert s["t_end"] == case["simulation"]["t_end"]
    assert s["speed_kmh"] == case["catenary"]["speed_kmh"]
    ts = read_timeseries_csv(out / "timeseries.csv")
    assert len(ts["time"]) == s["steps"] + 1
    with_fields = case["simulation"]["fields_interval"] > 0
    assert (out / "fields.csv").exists() == with_fields
    assert (out / "wires.png").exists() == with_fields
    assert not list(out.glob("*.raw")) and not list(out.glob("*.tmp"))
    return case


def test_no_file_of_an_earlier_run_stays(all_fmus, tmp_path):
    """A run with fields.csv and wires.png, then one of the same case without them: they go."""
    out = tmp_path / "r"
    assert _cli(["run", "--out", str(out), *SHORT], tmp_path, all_fmus).returncode == 0
    assert (out / "fields.csv").exists() and (out / "wires.png").exists()
    (out / "notes.txt").write_text("mine")  # not a run's file: stays
    r = _cli(
        ["run", "--out", str(out), *SHORT, "--set", "simulation.fields_interval=0"],
        tmp_path,
        all_fmus,
    )
    assert r.returncode == 0, r.stderr
    _consistent(out)
    assert (out / "notes.txt").read_text() == "mine"


def test_folder_of_another_case_needs_force(all_fmus, tmp_path):
    out = tmp_path / "r"
    assert _cli(["run", "--out", str(out), *SHORT], tmp_path, all_fmus).returncode == 0
    before = _tree(out)
    r = _cli(["run", "thesis-tc2", "--out", str(out), *SHORT], tmp_path, all_fmus)
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip().splitlines() == [
        f"error: output folder {str(out)!r} holds the results of case 'thesis-tc1', not of "
        "'thesis-tc2'; give --force to replace them, or another --out"
    ]
    assert _tree(out) == before
    r = _cli(["run", "thesis-tc2", "--out", str(out), *SHORT, "--force"], tmp_path, all_fmus)
    assert r.returncode == 0, r.stderr
    assert _consistent(out)["name"] == "thesis-tc2"


def test_folder_held_by_another_run_is_refused(all_fmus, tmp_path):
    """While another process holds the folder's lock (as a run does), a run is refused with
    one line and writes nothing."""
    out = tmp_path / "r"
    out.mkdir()
    fd = os.open(out, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        r = _cli(["run", "--out", str(out), *SHORT], tmp_path, all_fmus)
    finally:
        os.close(fd)
    assert r.returncode == 2, r.stderr
    assert "is in use by another run" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert list(out.iterdir()) == []


def test_two_runs_into_one_folder_do_not_mix(all_fmus, tmp_path):
    """Two runs of one case with different values, started together into one folder (each
    waited on): each exits 0 (one after the other had finished) or one is refused (exit 2,
    the folder in use); the folder then holds one run's files only."""
    out = tmp_path / "r"
    a = ["run", "--out", str(out), *SHORT, "--set", "simulation.fields_interval=0"]
    b = ["run", "--out", str(out), "--set", "simulation.t_end=0.4", "--no-post-workers"]
    b += ["--set", "catenary.speed_kmh=200"]
    procs = [
        subprocess.Popen(
            _cmd(args),
            cwd=tmp_path,
            env=_env(all_fmus),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for args in (a, b)
    ]
    results = [(p.wait(timeout=600), p.communicate()[1]) for p in procs]
    codes = sorted(code for code, _ in results)
    assert codes in ([0, 0], [0, 2]), results
    for code, err in results:
        if code == 2:
            assert "is in use by another run" in err, err
    case = _consistent(out)
    if codes == [0, 2]:  # the folder is the winner's
        winner = [args for args, (code, _) in zip((a, b), results, strict=True) if code == 0][0]
        assert (case["catenary"]["speed_kmh"] == 200.0) == (winner is b)


@pytest.mark.parametrize(
    "workers, home",
    [(False, True), (True, True), (True, False)],
    ids=["in-process", "post-workers", "post-workers-no-home"],
)
def test_a_run_leaves_nothing_in_the_temporary_folder(all_fmus, tmp_path, workers, home):
    """The FMUs a run extracts (each instance its own folder: fmpy's default left both in the
    temporary folder after every run) and anything its workers make are gone when it ends,
    also without a writable home (matplotlib's temporary config folder, which a worker left
    behind: its atexit never runs in a pool worker). The temporary folder is a short path of
    its own (a pytest-xdist worker's tmp_path is too long for the workers' socket, which the
    next test covers)."""
    env = dict(_env(all_fmus))
    if not home:
        (tmp_path / "home").write_text("a file: no config folder can be made below it")
        env["HOME"] = str(tmp_path / "home")
        for key in ("MPLCONFIGDIR", "XDG_CONFIG_HOME", "XDG_CACHE_HOME"):
            env.pop(key, None)
    with tempfile.TemporaryDirectory(prefix="pc-") as tmp:
        args = ["run", "--out", str(tmp_path / "r"), "--set", "simulation.t_end=0.3"]
        r = subprocess.run(
            _cmd(args + ([] if workers else ["--no-post-workers"])),
            cwd=tmp_path,
            env=dict(env, TMPDIR=tmp),
            capture_output=True,
            text=True,
            timeout=600,
        )
        assert r.returncode == 0, r.stderr
        # without a home the compiled loop's cache is there, on purpose (master.paths)
        kept = [] if home else [f"pantocat-{master.__version__}"]
        assert sorted(p.name for p in Path(tmp).iterdir()) == kept


def test_workers_that_cannot_start_leave_the_work_to_the_master(all_fmus, tmp_path):
    """A temporary folder whose path is too long for a Unix socket (108 bytes on Linux): the
    post-processing workers' forkserver cannot start; the run still ends well, its master
    does their work, and summary.json says so."""
    tmp = tmp_path / ("t" * 110)
    tmp.mkdir()
    out = tmp_path / "r"
    r = subprocess.run(
        _cmd(["run", "--out", str(out), "--set", "simulation.t_end=0.3"]),
        cwd=tmp_path,
        env=dict(_env(all_fmus), TMPDIR=str(tmp)),
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr, r.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "ok"
    assert any("could not start" in w for w in summary.get("warnings", [])), summary
    assert (out / "timeseries.csv").is_file() and (out / "contact_force.png").is_file()
