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
  statistics and the PSD (:func:`master.post.analysis.summarize`).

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
from multiprocessing.connection import wait
from pathlib import Path
from typing import Any

import numpy as np

from master.files import (
    BLOCK_ROWS,
    FLOAT_FMT,
    add_filtered_column,
    check_names,
)

log = logging.getLogger(__name__)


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


#: stream_csv logs (debug) each time this many more rows are in the CSV
LOG_ROWS = 5000


# ------------------------------------------------------------------ the CSV jobs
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


def add_filtered_column_from(csv_path: str, filtered_path: str) -> None:
    """:func:`add_filtered_column` with the filtered force from a raw float64 file (removed
    after)."""
    add_filtered_column(Path(csv_path), np.fromfile(filtered_path))
    Path(filtered_path).unlink(missing_ok=True)


# ------------------------------------------------------------------ in a worker process
#: the modules each worker imports when it starts (the import overlaps the run's set-up)
STATS_MODULES = ("scipy.signal", "master.post.stats", "master.post.analysis")
WRITER_MODULES = (
    "master.post.plots",
    "master.post.analysis",
    "matplotlib.figure",
    "matplotlib.backends.backend_agg",
)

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
    _remove_matplotlib_temp_folder_at_exit()
    log.info(
        "%s worker (pid %d) ready: imported %s in %.2f s (peak RSS %.0f MiB)",
        name,
        os.getpid(),
        ", ".join(modules),
        time.perf_counter() - t0,
        peak_rss_mib(),
    )


def _remove_matplotlib_temp_folder_at_exit() -> None:
    """Where its config folder cannot be written (no writable home), matplotlib makes a
    temporary one at import and removes it with ``atexit``, which a pool worker never runs:
    the worker removes it when it ends (a multiprocessing finalizer), so a run leaves none."""
    import shutil
    import sys
    import tempfile
    from multiprocessing.util import Finalize

    mpl = sys.modules.get("matplotlib")
    if mpl is None:
        return
    folder = Path(mpl.get_configdir())
    if folder.parent == Path(tempfile.gettempdir()) and folder.name.startswith("matplotlib-"):
        Finalize(
            None, shutil.rmtree, args=(folder,), kwargs={"ignore_errors": True}, exitpriority=0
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
        self._stream: Future | None = None
        try:
            self._pids = {name: self.submit(name, os.getpid) for name in self._pools}
        except OSError:  # the forkserver could not start (e.g. TMPDIR too long for its socket)
            self.close()
            raise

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
        try:
            return PostWorkers(writer_modules)
        except OSError as err:
            post = InProcess()
            note = (
                f"the post-processing worker processes could not start ({err}): the master "
                "did their work itself"
            )
            post.notes.append(note)
            log.warning("%s", note)
            return post
    return InProcess()
