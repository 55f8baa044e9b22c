"""The output pipeline of a run, spread over processes so that post-processing overlaps the
co-simulation.

A run's co-simulation loop is one thread; this machine (and most) has more cores. The parent
process only appends each recorded row to a raw binary file (:class:`RawRecorder`, float64,
one ``write`` per block of rows); two helper processes, forked before the FMUs are loaded, do
the rest:

- the *writer* worker imports matplotlib while the run starts, follows the raw file
  (:func:`stream_csv`) and writes ``timeseries.csv`` as the rows arrive, so the CSV is never
  more than a block or two behind the run (and a run that fails or is killed keeps its CSV);
  when the run ends it draws the PNGs and adds the filtered column to the CSV;
- the *stats* worker imports ``scipy.signal`` meanwhile (its import is the longest, so it has
  nothing else to do), and when the run ends reads the columns it needs from the raw file,
  filters the contact force, computes the statistics and the PSD (:func:`summarize`).

Each worker is a :class:`Prewarmed` process: it imports its modules (in a thread, so that a
job can start meanwhile), then runs the calls it is sent (module-level functions, pickled by
name), one after the other, and sends back each result or the error. Where ``fork`` is not
available, or with ``parallel=False``, :class:`Inline` runs the same functions in the calling
process: the files are the same either way (``tests/test_pipeline.py`` compares them).

Memory: the parent holds one block of rows; the stats worker the four columns the summary needs
(8 bytes a value) and the filtered force; the writer a piece of the CSV at a time, the filtered
force while it adds the column, and ~2000-20,000 values a curve to draw. Nothing holds the whole
record.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
import traceback
from pathlib import Path

import numpy as np

from master.files import (
    BLOCK_ROWS,
    FLOAT_FMT,
    add_filtered_column,
    check_names,
    read_raw,
    read_snapshot,
)

#: the most samples of a curve drawn in a plot (a figure is ~1000 pixels wide)
PLOT_SAMPLES = 20000


def peak_rss_mib() -> float:
    """This process's peak resident set size (VmHWM) in MiB; 0 where /proc is absent."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return 0.0


# ------------------------------------------------------------------ stats worker's jobs
def stream_csv(csv_path: str, names: list[str], raw_path: str, should_stop) -> dict:
    """Follow the raw file and write its rows to ``csv_path`` as they arrive, until
    ``should_stop()`` (a message waiting, or the parent gone); then read what is left and
    close the CSV. Returns the rows written and the last row's time (column 0)."""
    import time

    ncols = len(names)
    row_bytes = 8 * ncols
    fmt = ",".join([FLOAT_FMT] * ncols) + "\n"
    rows, t_last = 0, None
    pending = b""
    with open(raw_path, "rb") as raw, open(csv_path, "w", encoding="utf-8",
                                           newline="\n") as csv:
        csv.write(",".join(check_names(names)) + "\n")
        csv.flush()
        stopping = False
        while True:
            # at most BLOCK_ROWS * 20 rows at a time: a backlog (the worker was importing)
            # is formatted in pieces, so memory does not grow with it
            data = pending + raw.read(row_bytes * BLOCK_ROWS * 20)
            n = len(data) // row_bytes
            if n:
                block = np.frombuffer(data, dtype=np.float64, count=n * ncols).reshape(n, ncols)
                csv.write("".join([fmt % tuple(r) for r in block.tolist()]))
                csv.flush()
                rows += n
                t_last = float(block[-1, 0])
            pending = data[n * row_bytes:]
            if n == BLOCK_ROWS * 20:
                continue  # more is waiting
            if stopping:
                break
            if should_stop():
                stopping = True  # one more read: the parent closed the file before saying so
            elif not n:
                time.sleep(0.01)
    return {"rows": rows, "t_last": t_last}


def summarize(raw_path: str, ncols: int, window, dt_rec: float, cutoff_hz: float,
              filtered_path: str) -> dict:
    """Statistics of a finished run from its raw file (columns 0 time, 1 contact force, 2 head
    displacement, 5 uplift): the summary's numbers and the plot data (the curves, or for a
    long record their range per bin; the PSD of the filtered force in the window). The whole
    filtered force goes to ``filtered_path`` (raw float64) for the CSV's column."""
    from master import post

    cols = read_raw(Path(raw_path), ncols, [0, 1, 2, 5])
    t, force, head, uplift = (np.ascontiguousarray(cols[:, i]) for i in range(4))
    del cols
    filtered = post.lowpass(force, dt_rec, cutoff_hz)
    filtered.tofile(filtered_path)
    stats = post.contact_statistics(force, t, dt_rec, window, cutoff_hz=cutoff_hz,
                                    filtered=filtered)
    sel = post.window_mask(t, dt_rec, window)
    w = head[sel]
    result = {
        "contact_force": stats["contact_force"],
        "contact_force_raw": stats["contact_force_raw"],
        "head_displacement": {"mean": float(np.mean(w)), "std": float(np.std(w)),
                              "max": float(np.max(w)), "min": float(np.min(w))},
        "uplift_at_support_max_mm": float(np.max(uplift[sel]) * 1e3),
    }
    f, pxx = post.psd(filtered[sel], dt_rec)
    k = max(1, len(t) // PLOT_SAMPLES)
    result["plot"] = {"every": k, "t": t[::k].copy(), "force": force[::k].copy(),
                      "filtered": filtered[::k].copy(), "psd_f": f, "psd": pxx,
                      "band": None}
    if k > 1:  # long records as their range per bin: every peak and loss shows, and the
        # drawing costs the same memory for any length (a dense zigzag does not)
        bins = PLOT_SAMPLES // 10
        size = len(t) // bins
        m = bins * size
        mid = t[:m:size] + 0.5 * size * dt_rec
        for key, y in (("band", force), ("band_filtered", filtered)):
            blocks = y[:m].reshape(bins, size)
            result["plot"][key] = (mid, blocks.min(axis=1), blocks.max(axis=1), size * dt_rec)
    result["peak_rss_mib"] = peak_rss_mib()
    return result


def add_filtered_column_from(csv_path: str, filtered_path: str) -> None:
    """:func:`add_filtered_column` with the filtered force from a raw float64 file (removed
    after)."""
    add_filtered_column(Path(csv_path), np.fromfile(filtered_path))
    Path(filtered_path).unlink(missing_ok=True)


# ------------------------------------------------------------------ writer worker's plots
def plot_head_and_wires(out: str, t, head, fields: str | None, snapshot_time: float,
                        name: str, band=None) -> None:
    """head_displacement.png (the curve, or for a long record ``band = (t_mid, lo, hi,
    width)``: its range per bin), and wires.png from the fields.csv snapshot nearest
    ``snapshot_time`` (when there is a fields file)."""
    from master.post import plots

    if band is None:
        plots.plot_overlay(Path(out) / "head_displacement.png", [(name, t, head)],
                          "head displacement [m]", f"{name}: pantograph-head displacement")
    else:
        mid, lo, hi, width = band
        plots.plot_overlay(Path(out) / "head_displacement.png", [], "head displacement [m]",
                          f"{name}: pantograph-head displacement",
                          bands=[(f"{name}, range per {width:.3g} s", mid, lo, hi)])
    if fields and Path(fields).exists():
        ts, xp, x, wc, ww = read_snapshot(Path(fields), snapshot_time)
        plots.plot_wires(Path(out) / "wires.png", [(f"t = {ts:.2f} s", x, wc, ww)],
                        title=f"{name}: wires at t = {ts:.2f} s (pantograph at x = {xp:.1f} m)")


def plot_force_and_psd(out: str, plot: dict, window, name: str) -> float:
    """contact_force.png and psd.png from :func:`summarize`'s plot data; returns this
    process's peak RSS [MiB]."""
    from master import post

    post.plot_contact_force(Path(out) / "contact_force.png", plot["t"], plot["force"],
                            plot["filtered"], window=window, title=f"{name}: contact force",
                            raw_band=plot["band"], filtered_band=plot.get("band_filtered"))
    post.plot_psd(Path(out) / "psd.png", [(name, plot["psd_f"], plot["psd"])],
                  marks=[("span passing", 1.16), ("droppers", 10.4)])
    return peak_rss_mib()


# ------------------------------------------------------------------ workers
def _tracer(who: str):
    """With PANTOCAT_TRACE=1: print(time since the epoch, who, what) on stderr, to see how the
    processes overlap; else a no-op."""
    if not os.environ.get("PANTOCAT_TRACE"):
        return lambda what: None
    import time

    def trace(what: str):
        print(f"{time.time():.3f} {who}: {what} (peak RSS {peak_rss_mib():.0f} MiB)",
              file=sys.stderr, flush=True)

    return trace


#: the parent's ends of the workers' pipes: a worker closes its copies, so that each worker
#: sees end-of-file when the parent is gone
_PARENT_ENDS: list = []


def _worker_main(conn, modules: list[str]):
    import importlib
    import signal

    for end in _PARENT_ENDS:
        end.close()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides; Ctrl-C keeps the CSV
    try:
        os.nice(19)  # the co-simulation loop keeps its core; the workers share what is left
        cpus = sorted(os.sched_getaffinity(0))
        if len(cpus) > 1:  # off the master's first core while it runs (see release())
            os.sched_setaffinity(0, cpus[1:])
    except (OSError, AttributeError):
        pass
    trace = _tracer(multiprocessing.current_process().name)

    def prewarm():
        for m in modules:
            importlib.import_module(m)
        trace("imports done")

    # the imports run in a thread: a job that waits for data (stream_csv) goes on meanwhile;
    # a job that needs a module blocks on the import lock until it is there
    import threading

    threading.Thread(target=prewarm, daemon=True).start()
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            break
        fn, args, kwargs, wants_stop = job
        try:
            if wants_stop:
                kwargs = dict(kwargs, should_stop=conn.poll)
            trace(f"{fn.__name__} starts")
            result = fn(*args, **kwargs)
            trace(f"{fn.__name__} ends")
            conn.send(("ok", result))
        except BaseException as err:  # noqa: BLE001 - every failure goes back to the parent
            text = traceback.format_exc()
            try:
                conn.send(("error", (err, text)))
            except (OSError, BrokenPipeError):
                break
            except Exception:  # noqa: BLE001 - an exception that does not pickle
                conn.send(("error", (None, text)))


TRACE = _tracer("master")


class WorkerError(RuntimeError):
    """A job failed in a worker process; the message holds the worker's traceback."""


class Prewarmed:
    """A forked process that imports ``modules`` at once and then runs the jobs it is sent,
    in order. ``submit`` returns at once; ``result`` waits for the oldest job's result."""

    def __init__(self, name: str, modules: list[str]):
        ctx = multiprocessing.get_context("fork")
        self._conn, child = ctx.Pipe()
        _PARENT_ENDS.append(self._conn)
        self.name = name
        self._proc = ctx.Process(target=_worker_main, args=(child, modules), name=name,
                                 daemon=True)
        sys.stdout.flush()  # the child must not inherit (and later flush) buffered output
        sys.stderr.flush()
        self._proc.start()
        child.close()

    def submit(self, fn, *args, with_stop: bool = False, **kwargs) -> None:
        """Queue ``fn(*args, **kwargs)``; ``with_stop``: pass ``should_stop`` (true once the
        next message is waiting or the parent is gone) for a job that runs until told."""
        self._conn.send((fn, args, kwargs, with_stop))

    def result(self):
        try:
            status, value = self._conn.recv()
        except EOFError:
            raise WorkerError(f"the {self.name} worker process ended (exit code "
                              f"{self._proc.exitcode})") from None
        if status != "ok":
            err, text = value
            if isinstance(err, Exception):
                err.add_note(f"(raised in the {self.name} worker process)\n{text}")
                raise err
            raise WorkerError(f"{self.name} worker: {text}")
        return value

    def release(self) -> None:
        """Let the worker use every core (the run is over: the master's core is free)."""
        try:
            os.sched_setaffinity(self._proc.pid, os.sched_getaffinity(0))
        except (OSError, AttributeError):
            pass

    def close(self) -> None:
        if self._conn in _PARENT_ENDS:
            _PARENT_ENDS.remove(self._conn)
        self._conn.close()
        self._proc.join(timeout=10)
        if self._proc.is_alive():
            self._proc.kill()
            self._proc.join()


class Inline:
    """:class:`Prewarmed`'s interface in this process: each job runs when its result is asked
    for (a job that runs until told, such as :func:`stream_csv`, then finds the run over)."""

    def __init__(self, name: str, modules: list[str] | None = None):
        self.name = name
        self._jobs = []

    def submit(self, fn, *args, with_stop: bool = False, **kwargs) -> None:
        if with_stop:
            kwargs = dict(kwargs, should_stop=lambda: True)
        self._jobs.append((fn, args, kwargs))

    def result(self):
        fn, args, kwargs = self._jobs.pop(0)
        return fn(*args, **kwargs)

    def release(self) -> None:
        pass

    def close(self) -> None:
        self._jobs.clear()


def can_fork() -> bool:
    return sys.platform.startswith("linux") and "fork" in multiprocessing.get_all_start_methods()


def start_workers(parallel: bool = True) -> tuple:
    """(stats worker, writer worker): forked :class:`Prewarmed` processes when ``parallel``
    and fork is available (and ``PANTOCAT_RUN_WORKERS`` is not 0: a sweep's runs, which
    already fill the cores, set it), else :class:`Inline`."""
    if os.environ.get("PANTOCAT_RUN_WORKERS", "1").strip() == "0":
        parallel = False
    if parallel and can_fork():
        return (Prewarmed("stats", ["scipy.signal", "master.post.stats"]),
                Prewarmed("writer", ["master.post.plots", "matplotlib.figure",
                                     "matplotlib.backends.backend_agg"]))
    return Inline("stats"), Inline("writer")
