"""The run's output pipeline (master/post/pipeline.py): the worker processes give the same files
as the same functions run in one process, a killed run keeps its CSV, a worker's error comes
back as the error it was, a dead worker's jobs are done by the master."""

import json
import logging
import os
import queue
import re
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from master import files, post
from master.post import analysis, pipeline

REPO = Path(__file__).resolve().parent.parent


def _raw_rows(path: Path, rows: np.ndarray):
    rec = files.RawRecorder(path, rows.shape[1], block=7)
    for r in rows.tolist():
        rec.record(r)
    rec.close()


def test_raw_file_round_trip(tmp_path):
    """Rows recorded in blocks read back exactly, whole or every k-th row in small chunks."""
    rows = np.random.default_rng(1).normal(size=(1001, 5))
    _raw_rows(tmp_path / "x.raw", rows)
    assert np.array_equal(files.read_raw(tmp_path / "x.raw", 5, [0, 1, 2, 3, 4]), rows)
    got = files.read_raw(tmp_path / "x.raw", 5, [3, 0], every=7, chunk_rows=10)
    assert np.array_equal(got, rows[::7][:, [3, 0]])


def test_raw_band_is_the_range_per_bin(tmp_path):
    """read_raw_band: min and max of one column per bin of rows, read in chunks that are not
    multiples of the bin; a last partial bin is left out."""
    rows = np.random.default_rng(5).normal(size=(10_007, 4))
    _raw_rows(tmp_path / "b.raw", rows)
    first, lo, hi = files.read_raw_band(tmp_path / "b.raw", 4, 2, 30, chunk_rows=1000)
    blocks = rows[: 10_007 // 30 * 30, 2].reshape(-1, 30)
    assert np.array_equal(first, np.arange(len(blocks)) * 30)
    assert np.array_equal(lo, blocks.min(axis=1)) and np.array_equal(hi, blocks.max(axis=1))


class _Records(logging.Handler):
    """The log records of a logger, to wait on (queue.get) instead of sleeping."""

    def __init__(self):
        super().__init__(logging.DEBUG)
        self.queue = queue.Queue()

    def emit(self, record):
        self.queue.put(record)

    def wait_for(self, pattern: str, timeout: float = 60.0) -> tuple[logging.LogRecord, re.Match]:
        """The next record whose message matches, and the match."""
        while True:
            record = self.queue.get(timeout=timeout)  # queue.Empty: the line never came
            match = re.search(pattern, record.getMessage())
            if match:
                return record, match


@pytest.fixture
def pipeline_log():
    """The pipeline's log records at debug level (the workers log through the master)."""
    logger = logging.getLogger("master.post.pipeline")
    handler, level = _Records(), logger.level
    logger.addHandler(handler)
    logger.setLevel(logging.DEBUG)
    yield handler
    logger.removeHandler(handler)
    logger.setLevel(level)


@pytest.mark.parametrize("workers", [True, False])
def test_stream_csv_follows_a_growing_file(tmp_path, workers, pipeline_log):
    """The writer's stream job writes the CSV while rows arrive and stops when the run is over;
    the CSV equals the rows bit for bit (17 digits) in both modes."""
    from master.files import read_timeseries_csv

    if workers and not pipeline.can_start_workers():
        pytest.skip("forkserver not available")
    post = pipeline.start(workers)
    assert isinstance(post, pipeline.PostWorkers if workers else pipeline.InProcess)
    try:
        raw = tmp_path / "ts.raw"
        csv = tmp_path / "ts.csv"
        rows = np.random.default_rng(2).normal(size=(900, 4))
        rec = files.RawRecorder(raw, 4, block=50)
        names = ["time", "a", "b", "c"]
        post.start_stream(str(csv), names, str(raw), log_every=100)
        for i, r in enumerate(rows.tolist()):
            rec.record(r)
            if workers and i == 450:  # the worker catches up while the "run" goes on
                record, rows_in_csv = pipeline_log.wait_for(r"timeseries.csv: (\d+) rows \(")
                while int(rows_in_csv[1]) < 400:
                    record, rows_in_csv = pipeline_log.wait_for(r"timeseries.csv: (\d+) rows \(")
                assert record.processName == "writer"
                seen = csv.read_text().count("\n") - 1
                assert 400 <= seen <= 451, seen  # streamed, at most a block behind
        rec.close()
        done = post.result(post.end_stream())
        assert done == {"rows": 900, "t_last": rows[-1, 0]}
        ts = read_timeseries_csv(csv)
        assert list(ts) == names
        assert np.array_equal(np.column_stack(list(ts.values())), rows)
    finally:
        post.close()


@pytest.mark.parametrize("workers", [True, False])
def test_worker_error_comes_back_as_itself(workers):
    """An exception in a job is raised in the master as the same exception, with the worker's
    traceback chained; the worker goes on with the next job."""
    if workers and not pipeline.can_start_workers():
        pytest.skip("forkserver not available")
    post = pipeline.start(workers)
    try:
        with pytest.raises(ValueError, match="invalid literal") as info:
            post.result(post.submit("stats", int, "not a number"))
        if workers:
            assert "Traceback" in str(info.value.__cause__)  # the worker's, as text
        assert post.result(post.submit("stats", sum, [1, 2, 3])) == 6
    finally:
        post.close()


def _dies_in_a_worker(x):
    """Twice ``x``; in a worker process, the process is killed first (SIGKILL, as the
    kernel's out-of-memory killer would)."""
    import multiprocessing

    if multiprocessing.parent_process() is not None:
        os.kill(os.getpid(), signal.SIGKILL)
    return 2 * x


def test_a_dead_workers_jobs_are_done_by_the_master(pipeline_log):
    """A worker that dies during a job: the job is done again in the master, and so is every
    later job of that worker; one warning names the worker and its pid, and it is in
    ``notes`` (the summary's warnings); the other worker goes on."""
    if not pipeline.can_start_workers():
        pytest.skip("forkserver not available")
    post = pipeline.start(True)
    try:
        pid = post.pid("stats")
        assert pid not in (None, os.getpid())
        assert post.result(post.submit("stats", _dies_in_a_worker, 21)) == 42
        later = post.submit("stats", os.getpid)
        assert later.done() and post.result(later) == os.getpid()  # here, not in a worker
        assert post.result(post.submit("writer", os.getpid)) == post.pid("writer") != os.getpid()
        assert post.notes == [
            f"the stats worker process (pid {pid}) ended before its jobs did (killed, or out "
            "of memory?): the master did them itself"
        ]
        logged = [pipeline_log.queue.get_nowait() for _ in range(pipeline_log.queue.qsize())]
        warned = [r.getMessage() for r in logged if r.levelno == logging.WARNING]
        assert warned == post.notes
    finally:
        post.close()


@pytest.mark.slow
def test_a_writer_killed_mid_stream_still_gives_the_whole_csv(tmp_path):
    """The writer killed while it follows the raw file (it cannot have finished: the "run"
    has not closed it): the master rewrites timeseries.csv from the raw file, byte for byte
    the CSV a writer that lived gives."""
    if not pipeline.can_start_workers():
        pytest.skip("forkserver not available")
    rows = np.random.default_rng(3).normal(size=(700, 3))
    names = ["time", "a", "b"]
    csvs = {}
    for kill in (True, False):
        raw, csv = tmp_path / f"{kill}.raw", tmp_path / f"{kill}.csv"
        post = pipeline.start(True)
        try:
            rec = files.RawRecorder(raw, 3, block=50)
            post.start_stream(str(csv), names, str(raw))
            for i, r in enumerate(rows.tolist()):
                rec.record(r)
                if kill and i == 300:
                    os.kill(post.pid("writer"), signal.SIGKILL)
            rec.close()
            assert post.result(post.end_stream()) == {"rows": 700, "t_last": rows[-1, 0]}
            assert bool(post.notes) == kill
            if kill:
                assert "the writer worker process" in post.notes[0]
        finally:
            post.close()
        csvs[kill] = csv.read_bytes()
    assert csvs[True] == csvs[False]


@pytest.mark.fmu
def test_workers_and_in_process_give_the_same_files(all_fmus, tmp_path, monkeypatch):
    """A short TC1 run with the worker processes and in one process: identical timeseries.csv
    and the same summary numbers (timings and memory apart); the raw stream is removed."""
    from master.case import load_case
    from master.run import run_case

    monkeypatch.setenv("PANTOCAT_FMU_DIR", str(all_fmus))
    sums = {}
    for workers in (True, False):
        out = tmp_path / str(workers)
        sums[workers] = run_case(
            load_case("thesis-tc1", ["simulation.t_end=1.5"]), out, quiet=True, post_workers=workers
        )
        assert not (out / "timeseries.raw").exists()
        for name in ("contact_force.png", "head_displacement.png", "psd.png", "wires.png"):
            assert (out / name).stat().st_size > 10000, name
    a, b = ((tmp_path / str(p) / "timeseries.csv").read_bytes() for p in (True, False))
    assert a == b
    from master.run import SUMMARY_TIMINGS

    for s in sums.values():
        for key in SUMMARY_TIMINGS:
            s.pop(key)
    assert sums[True] == sums[False]
    assert json.loads((tmp_path / "True" / "summary.json").read_text())["status"] == "ok"


def _streaming_run(out: Path, t_end: float, env: dict, cwd: Path, csv_rows: int = 0):
    """``python -m master -vv run`` of TC1 into ``out``, returned once its loop has recorded
    rows (the master's own progress line: the writer, at the lowest priority, may be far
    behind on a busy machine) and, where ``csv_rows``, the writer has said it put that many
    rows into timeseries.csv: (the process, the stderr lines read so far). Fails where the
    run ends first (EOF)."""
    cmd = [sys.executable, "-m", "master", "-vv", "run", "--t-end", str(t_end), "--set",
           "simulation.fields_interval=0", "--out", str(out)]  # fmt: skip
    proc = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)  # fmt: skip
    seen, recorded, streamed = [], False, not csv_rows
    for line in proc.stderr:
        seen.append(line)
        recorded = recorded or re.search(r"master\.run: step \d+ of \d+ recorded", line)
        m = re.search(r"writer master\.post\.pipeline: timeseries\.csv: (\d+) rows", line)
        streamed = streamed or bool(m and int(m[1]) >= csv_rows)
        if recorded and streamed:
            return proc, seen
    proc.wait()
    pytest.fail("the run ended before it was signalled: " + "".join(seen)[-2000:])


@pytest.mark.fmu
@pytest.mark.parametrize("loop", ["c", "python"])
def test_ctrl_c_is_an_interruption(all_fmus, tmp_path, loop):
    """SIGINT (Ctrl-C) while the FMUs step: exit 130, summary.json says "interrupted" with the
    time reached, and timeseries.csv holds every row recorded up to it, whole; the FMUs never
    see the KeyboardInterrupt (once it was raised inside pythonfmu's adapter and the run was
    reported as a failed fmi2DoStep, exit 1)."""
    from master.files import read_timeseries_csv

    out = tmp_path / "interrupted"
    env = dict(os.environ, PANTOCAT_FMU_DIR=str(all_fmus))
    if loop == "python":  # no compiler and no compiled loop in the caches: the Python loop
        env.update(PATH=str(tmp_path / "no-gcc"), XDG_CACHE_HOME=str(tmp_path / "cache"),
                   TMPDIR=str(tmp_path))  # fmt: skip
    # long enough (600 s: ~10 s of wall time here) that the run is still going at the signal
    proc, seen = _streaming_run(out, 600, env, tmp_path)
    proc.send_signal(signal.SIGINT)
    rest = proc.stderr.read()
    assert proc.wait() == 130, "".join(seen)[-1500:] + rest[-1500:]
    assert rest.rstrip().endswith("interrupted"), rest[-1500:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted", summary
    ts = read_timeseries_csv(out / "timeseries.csv")  # raises on a torn row
    n = ts["time"].size
    assert n > 100 and summary["t_reached"] == ts["time"][-1] < 600.0
    assert np.allclose(np.diff(ts["time"]), 7e-4)
    assert not (out / "timeseries.raw").exists()


@pytest.mark.fmu
@pytest.mark.slow
def test_killed_run_keeps_its_csv(all_fmus, tmp_path):
    """SIGKILL to the master process mid-run: the writer worker sees the master gone, converts
    the rest of the raw file and exits; the CSV has whole rows only, every row recorded."""
    from master.files import read_timeseries_csv

    out = tmp_path / "killed"
    env = dict(os.environ, PANTOCAT_FMU_DIR=str(all_fmus))
    proc, _ = _streaming_run(out, 600, env, tmp_path, csv_rows=100)  # still going at the signal
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    # every process of the run (the workers, the forkserver they came from) holds the stderr
    # pipe: its end of file says they are all gone, so the CSV is closed (the writer's own
    # last lines went to the master's log queue, which no one reads now)
    proc.stderr.read()
    ts = read_timeseries_csv(out / "timeseries.csv")  # raises on a torn row
    n = ts["time"].size
    assert n > 1000
    assert np.allclose(np.diff(ts["time"]), 7e-4)
    assert (out / "timeseries.raw").exists()  # the stream itself stays, next to the CSV
    raw_rows = (out / "timeseries.raw").stat().st_size // (8 * 16)
    assert n == raw_rows


def test_psd_in_batches_equals_scipy_welch():
    """A record of many Welch segments is averaged in batches of whole segments: the same
    estimate as scipy.signal.welch over the whole record (to round-off)."""
    from scipy.signal import welch

    from master.post import psd

    x = np.random.default_rng(3).normal(size=60 * 14286 // 10)  # 42 segments of 10 s
    f, p = psd(x, 7e-4)
    f_ref, p_ref = welch(
        x,
        fs=1 / 7e-4,
        window="hann",
        nperseg=14286,
        noverlap=7143,
        detrend="constant",
        scaling="density",
    )
    assert np.array_equal(f, f_ref)
    assert np.abs(p - p_ref).max() <= 1e-12 * p_ref.max()


@pytest.mark.slow
def test_summarize_long_record(tmp_path):
    """summarize on a record longer than PLOT_SAMPLES: the statistics equal those of the
    in-memory functions, the filtered column lands in the CSV, and the plot data carry the
    min-max bands (every raw sample inside its bin's range) instead of 857,000-point curves."""

    dt = 7e-4
    n = 3 * analysis.PLOT_SAMPLES + 17
    t = np.arange(n) * dt
    rng = np.random.default_rng(4)
    force = np.maximum(40 + 30 * np.sin(2 * np.pi * 1.16 * t) + 10 * rng.normal(size=n), 0)
    head = 0.02 + 0.005 * np.sin(t)
    uplift = 0.01 * np.cos(t)
    csv = tmp_path / "ts.csv"
    rows = zip(t.tolist(), force.tolist(), strict=True)
    csv.write_text("time,contact_force\n" + "".join(f"{a!r},{b!r}\n" for a, b in rows))
    # the raw stream's layout: time, force, head, velocity, wire, uplift, pantograph_x
    x_p = 30.0 + 250 / 3.6 * t
    raw_rows = np.column_stack([t, force, head, np.zeros(n), np.zeros(n), uplift, x_p])
    _raw_rows(tmp_path / "ts.raw", raw_rows)
    filtered_path = tmp_path / "filtered.raw"
    masts = np.arange(0.0, x_p[-1] + 60.0, 60.0)
    res = analysis.summarize(
        str(tmp_path / "ts.raw"), 7, (2.0, t[-1]), dt, 20.0, str(filtered_path), masts
    )
    ref = post.contact_statistics(force, t, dt, (2.0, t[-1]), 20.0)
    assert res.numbers["contact_force"] == ref["contact_force"]
    assert res.numbers["uplift_at_support_max_mm"] == pytest.approx(1e3 * uplift[t >= 2.0].max())
    # each support's largest uplift over the samples where it is the nearest (a loop)
    per = res.numbers["uplift_per_support_mm"]
    for x, up in per:
        near = np.abs(x_p - x) <= 30.0
        assert up == pytest.approx(1e3 * uplift[near].max())
    assert [x for x, _ in per] == [m for m in masts if np.any(np.abs(x_p - m) < 30.0)]
    pipeline.add_filtered_column_from(str(csv), str(filtered_path))
    assert not filtered_path.exists()
    ts = files.read_timeseries_csv(csv)
    assert list(ts) == ["time", "contact_force", "contact_force_filtered"]
    assert np.allclose(ts["contact_force_filtered"], post.lowpass(force, dt, 20.0), atol=1e-9)
    mid, lo, hi, width = res.plot["band"]
    assert len(mid) == analysis.PLOT_SAMPLES // 10 and width == pytest.approx(30 * dt)
    size = round(width / dt)
    blocks = force[: len(mid) * size].reshape(len(mid), size)
    assert np.array_equal(lo, blocks.min(axis=1)) and np.array_equal(hi, blocks.max(axis=1))
    out = tmp_path / "png"
    out.mkdir()
    analysis.plot_force_and_psd(str(out), res.plot, (2.0, t[-1]), "long")
    assert (out / "contact_force.png").stat().st_size > 10000
    assert (out / "uplift.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.fmu
@pytest.mark.parametrize("raised", [ValueError, KeyboardInterrupt])
def test_a_failure_after_the_run_keeps_what_is_known(all_fmus, tmp_path, monkeypatch, raised):
    """The post-processing of a finished run fails (an error) or is interrupted (Ctrl-C):
    summary.json says so with the run's wall time and the time reached, timeseries.csv holds
    every row, whole, and no temporary file is left (the raw stream, the filtered force); the
    error is a CoSimError (exit 1), the interruption a KeyboardInterrupt (exit 130)."""
    from master.case import load_case
    from master.errors import CoSimError
    from master.files import read_timeseries_csv
    from master.run import run_case

    def broken(*args, **kwargs):
        raise raised("stand-in for a post-processing failure")

    monkeypatch.setenv("PANTOCAT_FMU_DIR", str(all_fmus))
    monkeypatch.setattr(analysis, "summarize", broken)
    out = tmp_path / "run"
    case = load_case("thesis-tc1", ["simulation.t_end=0.7", "simulation.fields_interval=0"])
    expected = CoSimError if raised is ValueError else KeyboardInterrupt
    with pytest.raises(expected):
        run_case(case, out, quiet=True, post_workers=False)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == ("failed" if raised is ValueError else "interrupted")
    assert "post-processing" in summary["error"] and summary["wall_time_s"] > 0
    ts = read_timeseries_csv(out / "timeseries.csv")
    assert ts["time"].size == 1001 and summary["t_reached"] == ts["time"][-1]
    assert sorted(p.name for p in out.iterdir() if "raw" in p.name) == []


def test_every_statistic_takes_the_same_window(tmp_path):
    """One analysis window for every number of the summary: a window [2, 3) s of a record
    whose head displacement and uplift jump at exactly t1 = 3 s (the first sample outside a
    half-open window) and whose force has N samples there: the head and uplift statistics
    ignore the jump, as the force statistics' sample count says (N = 1 s / dt)."""
    dt = 1e-3
    t = np.arange(10_000) * dt
    edge = 3000  # t[edge] = 3.0 s to round-off: the window's open end
    head = np.where(np.arange(t.size) >= edge, 1.0, 0.02)
    uplift = np.where(np.arange(t.size) >= edge, 0.5, 0.01)
    force = 100.0 + np.sin(t)
    _raw_rows(tmp_path / "ts.raw", np.column_stack([t, force, head, 0 * t, 0 * t, uplift, t]))
    res = analysis.summarize(str(tmp_path / "ts.raw"), 7, (2.0, 3.0), dt, 20.0,
                             str(tmp_path / "f.raw"))  # fmt: skip
    mask = post.window_mask(t, dt, (2.0, 3.0))
    assert mask.sum() == 1000 and not mask[edge] and mask[edge - 1]
    assert res.numbers["head_displacement"]["max"] == 0.02
    assert res.numbers["uplift_at_support_max_mm"] == pytest.approx(10.0)
    assert res.numbers["contact_force_raw"]["max"] == force[mask].max()
