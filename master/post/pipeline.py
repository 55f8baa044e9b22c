"""The output pipeline of a run: post-processing in two worker processes that overlap the
co-simulation.

A run's co-simulation loop is one thread; this machine (and most) has more cores. The master
process only appends each recorded row to a raw binary file (:class:`~master.files.RawRecorder`,
float64, one ``write`` per block of rows); two workers do the rest, each the one process of a
``concurrent.futures.ProcessPoolExecutor`` started (``forkserver``) when the run starts:

- the *writer* imports matplotlib while the run sets up, then follows the raw file
  (:func:`stream_csv`) and writes ``timeseries.csv`` as the rows arrive, so the CSV is never
  more than a block or two behind the run; when the run ends it draws the PNGs and adds the
  filtered column to the CSV;
- the *stats* worker imports ``scipy.signal`` meanwhile (the longest import), and when the run
  ends reads the columns it needs from the raw file, filters the contact force, computes the
  statistics and the PSD (:func:`summarize`).

A run that fails or is killed keeps a CSV of whole rows: the master sets an event when it has
closed the raw file; a worker whose master is gone (its parent sentinel closes, e.g. after a
SIGKILL) lets a running :func:`stream_csv` convert the rest of the raw file, then exits. A
worker that dies (the out-of-memory killer, say) is reported by its pool
(``BrokenProcessPool``): the master logs a warning, keeps it in :attr:`PostWorkers.notes` (the
summary's ``warnings``) and does that worker's jobs itself from then on, the one that was
running included (the raw file holds every row, so the CSV is rewritten from it whole).
Workers log through the master's logging (a ``QueueHandler`` in the worker, a
``QueueListener`` in the master), at the master's level.

``post_workers=False`` (:func:`start`; a sweep's runs, which already fill the cores) runs the
same functions in the calling process (:class:`InProcess`): the files are the same either way
(``tests/test_pipeline.py`` compares them).

Memory: the master holds one block of rows; the stats worker the four columns the summary
needs (8 bytes a value) and the filtered force; the writer a piece of the CSV at a time, the
filtered force while it adds the column, and ~2000-20,000 values a curve to draw. Nothing holds
the whole record.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import threading
import time
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from multiprocessing.connection import wait
from pathlib import Path
from typing import Any

import numpy as np

from master.files import (
    BLOCK_ROWS,
    FLOAT_FMT,
    add_filtered_column,
    check_names,
    read_raw,
)

log = logging.getLogger(__name__)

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


#: bins of the contact-force histogram
HISTOGRAM_BINS = 60

#: stream_csv logs (debug) each time this many more rows are in the CSV
LOG_ROWS = 5000


# ------------------------------------------------------------------ the jobs
def stream_csv(
    csv_path: str, names: list[str], raw_path: str, should_stop=None, log_every: int = LOG_ROWS
) -> dict:
    """Write the raw file's rows to ``csv_path`` as they arrive, until ``should_stop()`` (None:
    in a writer worker, the master closed the raw file or is gone); then read what is left and
    close the CSV. Returns ``{"rows": rows written, "t_last": the last row's time or None}``.
    Logs (debug) the rows written each time ``log_every`` more are in the CSV."""
    should_stop = should_stop or _run_over
    ncols = len(names)
    row_bytes = 8 * ncols
    fmt = ",".join([FLOAT_FMT] * ncols) + "\n"
    rows, t_last, logged = 0, None, 0
    pending = b""
    with (
        open(raw_path, "rb") as raw,
        open(csv_path, "w", encoding="utf-8", newline="\n") as csv,
        _STREAMING,
    ):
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
                if rows - logged >= log_every:
                    log.debug("timeseries.csv: %d rows (t = %.4g s)", rows, t_last)
                    logged = rows
            pending = data[n * row_bytes :]
            if n == BLOCK_ROWS * 20:
                continue  # more is waiting
            if stopping:
                break
            if should_stop():
                stopping = True  # one more read: what the master wrote before it said so
            elif not n:
                time.sleep(0.01)
    log.debug("timeseries.csv: %d rows, closed", rows)
    return {"rows": rows, "t_last": t_last}


@dataclass
class Stats:
    """:func:`summarize`'s result: the summary's numbers, the plot data, the worker's peak
    RSS [MiB]."""

    numbers: dict
    plot: dict
    peak_rss_mib: float


def uplift_per_support(x_p: np.ndarray, uplift: np.ndarray, supports) -> list[list[float]]:
    """[[support position [m], largest uplift there [mm]], ...] for the supports the
    pantograph passed (between its first and last position): each sample's uplift (at the
    support nearest to the pantograph) counts for the nearest of ``supports`` (positions
    along the line, increasing)."""
    xs = np.asarray(supports, dtype=float)
    if xs.size == 0 or x_p.size == 0:
        return []
    mid = 0.5 * (xs[1:] + xs[:-1])
    nearest = np.searchsorted(mid, x_p)
    lo, hi = float(np.min(x_p)), float(np.max(x_p))
    out = []
    for k in np.unique(nearest):
        if lo <= xs[k] <= hi:
            out.append([float(xs[k]), float(np.max(uplift[nearest == k]) * 1e3)])
    return out


def summarize(
    raw_path: str,
    ncols: int,
    window,
    dt_rec: float,
    cutoff_hz: float,
    filtered_path: str,
    supports=(),
    offsets=(),
    train_columns=(),
) -> Stats:
    """Statistics of a finished run from its raw file (columns 0 time, 1 contact force, 2 head
    displacement, 5 uplift, 6 pantograph_x): the summary's numbers and the plot data (the
    curves, or for a long record their range per bin; the PSD of the filtered force in the
    window; the largest uplift at each support passed, :func:`uplift_per_support`, of the
    line's ``supports``). The whole filtered force goes to ``filtered_path`` (raw float64) for
    the CSV's column. ``offsets``: those of the pantographs after the first (their columns
    the last ones, ``train_columns`` each: engine.TRAIN_COLUMNS): the summary's
    ``pantographs`` lists every pantograph's statistics (the first's as the top-level keys),
    the plot data their filtered forces."""
    from master import post

    cols = read_raw(Path(raw_path), ncols, [0, 1, 2, 5, 6])
    t, force, head, uplift, x_p = (np.ascontiguousarray(cols[:, i]) for i in range(5))
    del cols
    filtered = post.lowpass(force, dt_rec, cutoff_hz)
    filtered.tofile(filtered_path)
    stats = post.contact_statistics(
        force, t, dt_rec, window, cutoff_hz=cutoff_hz, filtered=filtered
    )
    sel = post.window_mask(t, dt_rec, window)
    numbers = _pantograph_numbers(stats, head, uplift, x_p, sel, supports)
    f, pxx = post.psd(filtered[sel], dt_rec)
    k = max(1, len(t) // PLOT_SAMPLES)
    train_plot = []
    if offsets:
        width = len(train_columns)
        names = ("contact_force", "head_displacement", "uplift_at_support", "pantograph_x")
        where = [train_columns.index(n) for n in names]
        first = ncols - width * len(offsets)
        numbers["pantographs"] = [{"number": 1, "offset_m": 0.0, **numbers}]
        for i, off in enumerate(offsets):
            cols = read_raw(Path(raw_path), ncols, [first + width * i + q for q in where])
            f_k, h_k, up_k, x_k = (np.ascontiguousarray(cols[:, q]) for q in range(4))
            filt_k = post.lowpass(f_k, dt_rec, cutoff_hz)
            st = post.contact_statistics(
                f_k, t, dt_rec, window, cutoff_hz=cutoff_hz, filtered=filt_k
            )
            own = _pantograph_numbers(st, h_k, up_k, x_k, sel, supports)
            numbers["pantographs"].append({"number": i + 2, "offset_m": float(off), **own})
            train_plot.append((f"pantograph {i + 2} ({off:+g} m)", filt_k[::k].copy()))
    inside = filtered[sel]
    counts, edges = np.histogram(inside, bins=HISTOGRAM_BINS)
    plot = {
        "histogram": (counts, edges),
        "statistics": numbers["contact_force"],
        "every": k,
        "t": t[::k].copy(),
        "force": force[::k].copy(),
        "filtered": filtered[::k].copy(),
        "psd_f": f,
        "psd": pxx,
        "band": None,
        "uplift": numbers["uplift_per_support_mm"],
        "train": train_plot,
    }
    if k > 1:  # long records as their range per bin: every peak and loss shows, and the
        # drawing costs the same memory for any length (a dense zigzag does not)
        bins = PLOT_SAMPLES // 10
        size = len(t) // bins
        m = bins * size
        mid = t[:m:size] + 0.5 * size * dt_rec
        for key, y in (("band", force), ("band_filtered", filtered)):
            blocks = y[:m].reshape(bins, size)
            plot[key] = (mid, blocks.min(axis=1), blocks.max(axis=1), size * dt_rec)
    return Stats(numbers=numbers, plot=plot, peak_rss_mib=peak_rss_mib())


def _pantograph_numbers(stats: dict, head, uplift, x_p, sel, supports) -> dict:
    """One pantograph's numbers of the summary: its contact-force statistics (``stats``:
    post.contact_statistics), its head displacement's and its uplift's over the window
    ``sel``, the largest uplift at each support it passed."""
    w = head[sel]
    return {
        "contact_force": stats["contact_force"],
        "contact_force_raw": stats["contact_force_raw"],
        "head_displacement": {
            "mean": float(np.mean(w)),
            "std": float(np.std(w)),
            "max": float(np.max(w)),
            "min": float(np.min(w)),
        },
        "uplift_at_support_max_mm": float(np.max(uplift[sel]) * 1e3),
        "uplift_per_support_mm": uplift_per_support(x_p, uplift, supports),
    }


def check_record(n_steps: int, every: int, step: float, window, cutoff_hz: float) -> None:
    """ValueError (one line) where :func:`summarize` could not post-process the record of a run
    of ``n_steps`` steps of ``step`` s recorded every ``every``-th point: decided by the same
    functions on a stand-in record of the same times (the filter's Nyquist and padding limits,
    :func:`master.post.window_mask`'s samples, the PSD's two samples), before anything runs."""
    from master import post

    dt_rec = every * step
    n_rows = n_steps // every + 1
    nyquist = 0.5 / dt_rec
    if cutoff_hz >= nyquist:
        raise ValueError(
            f"simulation.cutoff_hz = {cutoff_hz:g} Hz is at or above the Nyquist frequency "
            f"{nyquist:.6g} Hz of the recorded samples (one each {dt_rec:.6g} s, "
            f"simulation.output_interval or the step); lower cutoff_hz below "
            f"{nyquist:.6g} Hz or record more often"
        )
    padlen = post.lowpass_padding()  # the filter's rule, without importing scipy.signal here
    if n_rows <= padlen:
        raise ValueError(
            f"the run records {n_rows} samples ({n_steps} steps of {step:.6g} s, a sample "
            f"each {dt_rec:.6g} s), too few to filter the contact force: lengthen "
            f"simulation.t_end (the zero-phase filter needs more than {padlen} samples, its "
            "edge padding)"
        )
    # the recorded times as the loop computes them (k * step, k = j * every), only those near
    # the record's ends and the window's edges: the window's samples are contiguous, so two of
    # them, where there are two, are among these
    t0, t1 = float(window[0]), float(window[1])
    j = {0, n_rows - 1}
    for edge in (t0, t1):
        mid = int(edge // dt_rec)
        j.update(range(max(0, mid - 3), min(n_rows, mid + 4)))
    t = np.array(sorted(j), dtype=float) * every * step
    try:
        held = int(post.window_mask(t, dt_rec, (t0, t1)).sum())
    except ValueError as err:
        raise ValueError(f"simulation.analysis_window: {err}") from None
    if held < 2:
        raise ValueError(
            f"the analysis window [{t0:g}, {t1:g}) s holds {held} recorded sample (one each "
            f"{dt_rec:.6g} s, t0 <= t < t1); the statistics and the PSD need at least 2: "
            "widen simulation.analysis_window or record more often"
        )


def add_filtered_column_from(csv_path: str, filtered_path: str) -> None:
    """:func:`add_filtered_column` with the filtered force from a raw float64 file (removed
    after)."""
    add_filtered_column(Path(csv_path), np.fromfile(filtered_path))
    Path(filtered_path).unlink(missing_ok=True)


# ------------------------------------------------------------------ the writer's plots
def plot_head(out: str, t, head, window, title: str, band=None) -> None:
    """head_displacement.png: the curve, or for a long record ``band = (t_mid, lo, hi,
    width)``: its range per bin; the analysis window shaded. ``title``: the run's (case,
    formulation, speed)."""
    from master.post import plots

    series, bands = [], []
    if band is None:
        series = [("head displacement", t, 1e3 * np.asarray(head))]
    else:
        mid, lo, hi, width = band
        bands = [(f"head displacement, range per {width:.3g} s", mid, 1e3 * lo, 1e3 * hi)]
    plots.plot_overlay(
        Path(out) / "head_displacement.png",
        series,
        "head displacement w [mm]",
        f"{title}: pantograph-head displacement",
        bands=bands,
        window=window,
    )


def plot_force_and_psd(out: str, plot: dict, window, title: str, marks=(), who: str = "") -> float:
    """contact_force.png, contact_force_histogram.png (the filtered force in the window with
    its statistics), psd.png (``marks``: (label, frequency [Hz]) drawn on it, the case's
    passing frequencies) from :func:`summarize`'s plot data, and uplift.png /
    contact_force_pantographs.png where there are data for them; returns this process's peak
    RSS [MiB]. ``title``: the run's (case, formulation, speed); ``who``: which pantograph
    the figures of one pantograph show (with several: ", pantograph 1")."""
    from master import post
    from master.post import plots

    one = title + who

    post.plot_contact_force(
        Path(out) / "contact_force.png",
        plot["t"],
        plot["force"],
        plot["filtered"],
        window=window,
        title=f"{one}: contact force",
        raw_band=plot["band"],
        filtered_band=plot.get("band_filtered"),
    )
    if plot.get("histogram") is not None:
        counts, edges = plot["histogram"]
        plots.plot_force_histogram(
            Path(out) / "contact_force_histogram.png",
            counts,
            edges,
            plot["statistics"],
            window,
            f"{one}: filtered contact force in the analysis window",
        )
    post.plot_psd(
        Path(out) / "psd.png",
        [("filtered contact force", plot["psd_f"], plot["psd"])],
        marks=list(marks),
        note=_marks_note(marks),
        title=f"{one}: PSD of the filtered contact force ({window[0]:g}-{window[1]:g} s)",
    )
    if plot.get("uplift"):
        plots.plot_uplift_per_support(Path(out) / "uplift.png", plot["uplift"], one)
    if plot.get("train"):  # several pantographs: their filtered forces overlaid
        series = [("pantograph 1", plot["t"], plot["filtered"])]
        series += [(label, plot["t"], y) for label, y in plot["train"]]
        post.plot_overlay(
            Path(out) / "contact_force_pantographs.png",
            series,
            "filtered contact force F [N]",
            f"{title}: contact force of each pantograph (filtered)",
            window=window,
        )
    return peak_rss_mib()


def _marks_note(marks) -> str:
    """What psd.png's marks f_s and f_d are (their frequencies)."""
    names = {"$f_s$": "span passing", "$f_d$": "dropper passing"}
    return "\n".join(f"{label} {names[label]} {f:.2f} Hz" for label, f in marks if label in names)


# ------------------------------------------------------------------ in a worker process
#: the modules each worker imports when it starts (the import overlaps the run's set-up)
STATS_MODULES = ("scipy.signal", "master.post.stats")
WRITER_MODULES = ("master.post.plots", "matplotlib.figure", "matplotlib.backends.backend_agg")

#: a worker's view of the run: the master's "raw file closed" event (writer only), and set
#: when the master is gone
_RUN_OVER_EVENT = None
_MASTER_GONE = threading.Event()
#: held while stream_csv runs: a worker whose master is gone exits once the CSV is complete
_STREAMING = threading.Lock()


def _run_over() -> bool:
    """stream_csv's stop condition: the master closed the raw file, or is gone."""
    return _MASTER_GONE.is_set() or (_RUN_OVER_EVENT is not None and _RUN_OVER_EVENT.is_set())


def _watch_master() -> None:
    """In a worker: wait until the master process is gone (its end of the pipe it started us
    through closes), let a running stream_csv finish the CSV, and exit: no one will send
    another job, and the pool's own loop would wait for one forever."""
    parent = multiprocessing.parent_process()
    if parent is None:
        return
    wait([parent.sentinel])
    _MASTER_GONE.set()
    with _STREAMING:
        os._exit(0)


def _init_worker(name: str, modules: tuple[str, ...], log_level: int, log_queue, run_over) -> None:
    """A pool worker's initializer: Ctrl-C left to the master (it ends the run and the CSV
    stays whole), the lowest priority, its name (in log records), logging to the master at
    the master's level, the watch on the master, then the imports."""
    global _RUN_OVER_EVENT
    import importlib
    import logging.handlers
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # lowest priority: on a machine with few cores the co-simulation loop (the master) keeps
    # its core while the workers import and stream
    os.nice(19)
    multiprocessing.current_process().name = name
    root = logging.getLogger()
    root.handlers[:] = [logging.handlers.QueueHandler(log_queue)]
    root.setLevel(log_level)
    _RUN_OVER_EVENT = run_over
    threading.Thread(target=_watch_master, name="watch-master", daemon=True).start()
    t0 = time.perf_counter()
    for m in modules:
        importlib.import_module(m)
    log.info(
        "%s worker (pid %d) ready: imported %s in %.2f s (peak RSS %.0f MiB)",
        name,
        os.getpid(),
        ", ".join(modules),
        time.perf_counter() - t0,
        peak_rss_mib(),
    )


# ------------------------------------------------------------------ in the master
#: the master's logging start time: a worker's record gets its relativeCreated from it
_LOG_START = (lambda r: r.created - r.relativeCreated / 1000.0)(logging.makeLogRecord({}))


class _ToMasterLoggers(logging.Handler):
    """The QueueListener's handler: a worker's record goes through the master's logger of the
    same name (its handlers, e.g. the command line's stderr format)."""

    def emit(self, record: logging.LogRecord) -> None:
        record.relativeCreated = (record.created - _LOG_START) * 1000.0
        logging.getLogger(record.name).handle(record)


def can_start_workers() -> bool:
    return "forkserver" in multiprocessing.get_all_start_methods()


class PostWorkers:
    """The stats and the writer worker: two ``ProcessPoolExecutor`` of one process each (so
    that each job runs where its modules were imported), started now."""

    def __init__(self, writer_modules: tuple[str, ...] = ()):
        import logging.handlers

        ctx = multiprocessing.get_context("forkserver")
        # the forkserver imports numpy and this module once; both workers fork from it
        ctx.set_forkserver_preload([__name__])
        self._run_over: Any = ctx.Event()
        self._log_queue: Any = ctx.Queue()
        self._listener: Any = logging.handlers.QueueListener(self._log_queue, _ToMasterLoggers())
        self._listener.start()
        level = logging.getLogger(__name__).getEffectiveLevel()
        self._pools = {}
        for name, modules, run_over in (
            ("stats", STATS_MODULES, None),
            ("writer", WRITER_MODULES + tuple(writer_modules), self._run_over),
        ):
            self._pools[name] = ProcessPoolExecutor(
                1,
                mp_context=ctx,
                initializer=_init_worker,
                initargs=(name, modules, level, self._log_queue, run_over),
            )
        # the workers start on a first job: start them now, so that the imports overlap
        self._jobs: dict[Future, tuple] = {}
        self._dead: set[str] = set()
        self._pids: dict[str, Future] = {}
        #: what went wrong with the workers (one line each; the summary's ``warnings``)
        self.notes: list[str] = []
        self._pids = {name: self.submit(name, os.getpid) for name in self._pools}
        self._stream: Future | None = None

    def submit(self, worker: str, fn, *args, **kwargs) -> Future:
        """``fn(*args, **kwargs)`` in the ``worker`` ("stats" or "writer") after its earlier
        jobs; in this process, now, where that worker has died."""
        if worker not in self._dead:
            try:
                future = self._pools[worker].submit(fn, *args, **kwargs)
            except BrokenProcessPool:
                self._died(worker)
            else:
                self._jobs[future] = (worker, fn, args, kwargs)
                return future
        return _run_here(fn, args, kwargs)

    def pid(self, worker: str) -> int | None:
        """The worker's process id (None: it died before it said)."""
        future = self._pids[worker]
        try:
            return future.result()
        except BrokenProcessPool:
            return None

    def _died(self, worker: str) -> None:
        if worker in self._dead:
            return
        self._dead.add(worker)
        pid = self.pid(worker) if worker in self._pids else None
        note = (
            f"the {worker} worker process (pid {pid if pid is not None else '?'}) ended "
            "before its jobs did (killed, or out of memory?): the master did them itself"
        )
        self.notes.append(note)
        log.warning("%s", note)

    def start_stream(
        self, csv_path: str, names: list[str], raw_path: str, log_every: int = LOG_ROWS
    ) -> None:
        """The writer follows the raw file into the CSV until :meth:`end_stream`."""
        self._stream = self.submit(
            "writer", stream_csv, csv_path, names, raw_path, log_every=log_every
        )

    def end_stream(self) -> Future:
        """The raw file is closed: the writer converts what is left and closes the CSV (the
        future's result is :func:`stream_csv`'s)."""
        self._run_over.set()
        assert self._stream is not None, "end_stream() before start_stream()"
        return self._stream

    def result(self, future: Future):
        """The job's result; its exception as itself (the worker's traceback chained). A job
        whose worker died is done again here: a stream (:meth:`end_stream` was called, so the
        raw file is closed) rewrites the CSV from the whole raw file."""
        try:
            return future.result()
        except BrokenProcessPool:
            worker, fn, args, kwargs = self._jobs[future]
            self._died(worker)
            if fn is stream_csv:
                assert self._run_over is not None and self._run_over.is_set()
                kwargs = dict(kwargs, should_stop=lambda: True)
            return _run_here(fn, args, kwargs).result()

    def close(self) -> None:
        self._run_over.set()  # a stream job still following (the run raised) ends
        for pool in self._pools.values():
            pool.shutdown(wait=True, cancel_futures=True)
        self._listener.stop()
        self._log_queue.close()
        self._log_queue.join_thread()
        # the pools, the event and the queue hold named semaphores: freed now, their
        # finalizers unlink them (a caller that ends its process without finalisation would
        # otherwise leave them, and the resource tracker would warn of "leaked semaphore
        # objects")
        self._pools.clear()
        self._jobs.clear()
        self._pids.clear()
        self._stream = self._run_over = self._log_queue = self._listener = None


def _run_here(fn, args, kwargs) -> Future:
    """``fn(*args, **kwargs)`` now, in this process, as a done future."""
    future: Future = Future()
    try:
        future.set_result(fn(*args, **kwargs))
    except Exception as err:  # noqa: BLE001 - raised by result(), as from a pool
        future.set_exception(err)
    return future


class InProcess:
    """:class:`PostWorkers`' interface in this process: a job runs when it is submitted (its
    future is done); the stream converts the raw file when the run is over."""

    def __init__(self) -> None:
        self._stream: tuple | None = None
        self.notes: list[str] = []  # (no workers to lose)

    def submit(self, worker: str, fn, *args, **kwargs) -> Future:
        return _run_here(fn, args, kwargs)

    def start_stream(
        self, csv_path: str, names: list[str], raw_path: str, log_every: int = LOG_ROWS
    ) -> None:
        self._stream = (csv_path, names, raw_path, log_every)

    def end_stream(self) -> Future:
        assert self._stream is not None, "end_stream() before start_stream()"
        csv_path, names, raw_path, log_every = self._stream
        return self.submit(
            "writer",
            stream_csv,
            csv_path,
            names,
            raw_path,
            should_stop=lambda: True,
            log_every=log_every,
        )

    def result(self, future: Future):
        return future.result()

    def close(self) -> None:
        pass


def start(
    post_workers: bool = True, writer_modules: tuple[str, ...] = ()
) -> PostWorkers | InProcess:
    """The run's post-processing: :class:`PostWorkers` when ``post_workers`` (and the
    ``forkserver`` start method exists), else :class:`InProcess`. ``writer_modules``: what the
    writer imports besides its own modules (the caller's jobs for it: the run's wires figure)."""
    if post_workers and can_start_workers():
        return PostWorkers(writer_modules)
    return InProcess()
