"""Sweeps as on a real cluster: a run that crashes its worker process (a segfault in an FMU)
is recorded as crashed while the sweep goes on on a replaced worker; a scheduler and two
workers started as separate commands (``dask scheduler``, ``dask worker``) run a sweep equal
to the local one, with the FMUs sent to them, and when one worker is killed in the middle its
runs are done again on the other and counted once."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from master.sweep import WALL_COLUMNS, load_sweep, run_sweep

#: a pantograph FMU that segfaults once t reaches crash_at (> 0): a foreign model's crash
CRASHING = """
import ctypes

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class CrashingPantograph(Fmi2Slave):
    author = "pantocat tests"
    description = "holds its head still; segfaults at t >= crash_at when crash_at > 0"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.contact_force = 0.0
        self.head_displacement = 0.0
        self.initial_head_displacement = 0.0
        self.crash_at = 0.0
        self.static_uplift = 0.0  # the base case's, unused
        self.register_variable(Real("contact_force", causality=Fmi2Causality.input))
        self.register_variable(Real("head_displacement", causality=Fmi2Causality.output))
        for name in ("initial_head_displacement", "crash_at", "static_uplift"):
            self.register_variable(
                Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable)
            )

    def exit_initialization_mode(self):
        self.head_displacement = self.initial_head_displacement + 0.01

    def do_step(self, t, dt):
        if 0.0 < self.crash_at <= t:
            ctypes.string_at(0)  # reads address 0: SIGSEGV
        return True
"""

SWEEP = """\
name = "cluster"
base = "thesis-tc2"
[parameters]
pantograph.static_uplift = [260.0, 300.0, 340.0, 380.0]
[overrides]
simulation.t_end = {t_end}
simulation.fields_interval = 0
simulation.plots = false
"""


def _table(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    for row in rows:
        for c in WALL_COLUMNS:
            row.pop(c)
    return rows


def _wait(condition, what: str, timeout: float = 120.0, proc=None):
    """Poll ``condition`` until it holds (a file appears, a record is written)."""
    deadline = time.monotonic() + timeout
    while not condition():
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"{what}: the process ended first ({proc.returncode})")
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        # the other processes write files and say nothing: the condition is polled, the
        # sleep only spaces the polls (the wait ends on the condition, or fails at timeout)
        time.sleep(0.05)


def _address(scheduler_file: Path) -> str | None:
    """The scheduler's address once its file is whole (it is created before it is written:
    an empty or partial file is no address yet), else None."""
    try:
        return json.loads(scheduler_file.read_text())["address"]
    except (OSError, ValueError, KeyError):
        return None


@pytest.fixture(scope="module")
def crashing_fmu(tmp_path_factory):
    folder = tmp_path_factory.mktemp("crashing")
    script = folder / "crashing_pantograph_fmu.py"
    script.write_text(CRASHING)
    r = subprocess.run(
        [sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "-d", str(folder)],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr + r.stdout
    return folder / "CrashingPantograph.fmu"


@pytest.mark.fmu
@pytest.mark.slow
def test_crashing_run_is_recorded_and_the_worker_replaced(crashing_fmu, all_fmus, tmp_path):
    """One worker; the second of four runs segfaults in its pantograph FMU. Dask replaces the
    dead worker process and gives the run to it twice more (ALLOWED_FAILURES); then the run is
    recorded as crashed with its log kept, and the last two runs are done by a new worker
    process, ok."""
    from master.sweep.execution import ALLOWED_FAILURES

    sweep_file = tmp_path / "crash.toml"
    sweep_file.write_text(
        'name = "crash"\nbase = "thesis-tc2"\n[parameters]\n'
        "pantograph.crash_at = [0.0, 0.05, 0.0, 0.0]\n[overrides]\n"
        f'pantograph.model = "{crashing_fmu}"\n'
        "simulation.t_end = 0.1\nsimulation.fields_interval = 0\nsimulation.plots = false\n"
    )
    out = tmp_path / "out"
    res = run_sweep(load_sweep(sweep_file), out, workers=1, progress=False)
    assert (res["ok"], res["crashed"], res["failed"], res["pending"]) == (3, 1, 0, 0)
    recs = [json.loads((out / f"run-000{i}" / "run.json").read_text()) for i in range(4)]
    assert [r["status"] for r in recs] == ["ok", "crashed", "ok", "ok"]
    crashed = recs[1]
    assert f"{ALLOWED_FAILURES + 1} times" in crashed["error"]
    assert crashed["lost_attempts"] == ALLOWED_FAILURES
    assert "run starts" in (out / "run-0001" / "run.log").read_text()  # the last try's log
    assert recs[2]["worker_pid"] != recs[0]["worker_pid"]  # a new worker process
    assert recs[2]["worker_pid"] == recs[3]["worker_pid"]
    rows = _table(out / "results.csv")
    assert [r["status"] for r in rows] == ["ok", "crashed", "ok", "ok"]
    assert rows[1]["error"] == crashed["error"]
    assert not (out / ".attempts").exists()
    # a crashed run is a result: the same command again runs nothing
    again = run_sweep(load_sweep(sweep_file), out, workers=1, progress=False)
    assert (again["ran"], again["skipped"]) == (0, 4)


@pytest.mark.fmu
@pytest.mark.slow
def test_scheduler_and_workers_as_separate_commands(all_fmus, tmp_path):
    """`dask scheduler` and two `dask worker` processes; `python -m master sweep
    --scheduler ... --send-fmus` gives the local sweep's table, the FMUs having reached the
    workers with the tasks. One worker is killed (SIGKILL) once it has a run going and a run
    has finished: its runs are done again by the other, the table is complete, each run
    counted once, and the sweep says so."""
    sweep_file = tmp_path / "cluster.toml"
    sweep_file.write_text(SWEEP.format(t_end=1.0))
    local = run_sweep(load_sweep(sweep_file), tmp_path / "local", workers=2, progress=False)
    assert local["ok"] == 4

    env = dict(os.environ)
    env.pop("PANTOCAT_FMU_DIR", None)  # the workers get the FMUs from the client
    sched_file = tmp_path / "scheduler.json"
    procs = []

    def start(*args):
        p = subprocess.Popen(
            [sys.executable, "-m", "dask", *args],
            env=env,
            cwd=tmp_path,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        procs.append(p)
        return p

    try:
        start("scheduler", "--scheduler-file", str(sched_file), "--port", "0",
              "--no-dashboard")  # fmt: skip
        _wait(lambda: _address(sched_file), "the scheduler's address file", proc=procs[0])
        address = _address(sched_file)
        workers = [
            start(
                "worker",
                address,
                "--nthreads",
                "1",
                "--no-nanny",
                "--name",
                f"w{k}",
                "--local-directory",
                str(tmp_path / f"w{k}"),
            )  # fmt: skip
            for k in range(2)
        ]
        out = tmp_path / "remote"
        sweep = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "master",
                "sweep",
                str(sweep_file),
                "--out",
                str(out),
                "--scheduler",
                address,
                "--send-fmus",
            ],  # fmt: skip
            env=os.environ,
            cwd=tmp_path,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        victim = workers[0]

        def victim_busy():
            done = list(out.glob("run-*/run.json"))
            logs = list((out / ".attempts").glob("*/run.log")) if out.exists() else []
            mine = [p for p in logs if f"(pid {victim.pid}," in p.read_text()]
            return bool(done) and bool(mine)

        _wait(victim_busy, "a finished run and a run on the first worker", proc=sweep)
        victim.send_signal(signal.SIGKILL)
        stdout, stderr = sweep.communicate(timeout=300)
    finally:
        for p in procs:
            if p.poll() is None:
                p.terminate()
        for p in procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
    assert sweep.returncode == 0, stderr
    assert "4 runs, 4 ok, 0 failed, 0 crashed, 0 pending" in stdout
    assert "redone on another worker" in stdout, stdout
    assert _table(out / "results.csv") == _table(tmp_path / "local" / "results.csv")
    recs = [json.loads(p.read_text()) for p in sorted(out.glob("run-*/run.json"))]
    assert len(recs) == 4 and len({r["run_id"] for r in recs}) == 4
    redone = [r for r in recs if r["lost_attempts"]]
    assert redone and all(r["worker_pid"] == workers[1].pid for r in redone)
    assert not (out / ".attempts").exists()
    log = (out / redone[0]["run_id"] / "run.log").read_text()
    assert "pantocat-fmus" in log.splitlines()[0]  # sent FMUs, in the worker's own folder


def _short_sweep(tmp_path: Path, runs: int) -> Path:
    path = tmp_path / "short.toml"
    path.write_text(
        'name = "short"\nbase = "thesis-tc2"\n[parameters]\n'
        f"pantograph.static_uplift = {{start = 300.0, stop = 340.0, num = {runs}}}\n"
        "[overrides]\nsimulation.t_end = 0.1\nsimulation.fields_interval = 0\n"
        "simulation.plots = false\n"
    )
    return path


@pytest.mark.fmu
@pytest.mark.slow
def test_estimate_says_time_and_disk_and_stops(all_fmus, tmp_path):
    """`sweep --estimate`: two runs per worker, then the time and disk of the rest at their
    rate on stderr, exit 0, the runs done kept and the others pending; the same command
    without --estimate then runs only the rest."""
    sweep = _short_sweep(tmp_path, 6)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "master", "sweep", str(sweep), "--out", str(out), "--workers", "1"]
    r = subprocess.run([*cmd, "--estimate"], cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "measured on 1 run(s)" in r.stderr and "the other 4 runs: about" in r.stderr
    assert "free there" in r.stderr
    rows = _table(out / "results.csv")
    assert [row["status"] for row in rows] == ["ok", "ok"] + ["pending"] * 4
    r = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "4 run now on 1 workers, 2 finished before" in r.stdout


@pytest.mark.fmu
def test_sweep_stops_when_the_disk_cannot_hold_it(all_fmus, tmp_path, monkeypatch):
    """A disk too small for the rest of the sweep (at the measured bytes per run) stops it
    after the measured runs with one line naming what it needs, what is free and the fix; the
    runs done are in the table."""
    from collections import namedtuple

    from master.sweep import SweepError, execution

    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(execution.shutil, "disk_usage", lambda path: usage(10**9, 10**9, 999))
    out = tmp_path / "out"
    with pytest.raises(SweepError) as err:
        run_sweep(load_sweep(_short_sweep(tmp_path, 5)), out, workers=1, progress=False)
    msg = str(err.value)
    assert "needs about" in msg and "for its 3 runs left" in msg and "999 bytes free" in msg
    assert "simulation.plots = false" in msg and "\n" not in msg
    rows = _table(out / "results.csv")
    assert [row["status"] for row in rows] == ["ok", "ok", "pending", "pending", "pending"]
