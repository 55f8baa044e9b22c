"""Communication steps paced to the wall clock, for runs against hardware (``run --realtime``).

Step 0 runs at once and starts the clock (it holds the FMUs' one-off start-up work, the first
call of each compiled kernel, far longer than a step; it is reported apart as
``first_step_us``); step k >= 1 is due at ``t1 + (k - 1) h``, t1 the end of step 0, on the
monotonic clock (``time.perf_counter_ns``): absolute deadlines, so that a late step does not
push the next ones back (no drift). Before each step the loop sleeps until :data:`SPIN_NS`
before it is due (the kernel's sleep overshoots its time), then spins to the due time. Per step
the pacer keeps how late the step started (``lateness``: start - due) and how long it took
(``took``); a step that ends after the next one is due (lateness + took > h) is a *deadline
miss*, reported, never absorbed. The arrays are allocated before the loop, and the garbage
collector is off while it runs (:func:`no_gc`), so that a collection's pause does not land in a
step.
"""

from __future__ import annotations

import contextlib
import gc
import os
import time

import numpy as np

#: the loop sleeps until this long before a step is due, then spins [ns]: longer than a
#: communication step, so that it spins all the way (waking from a sleep can take longer than
#: a step on a virtual machine; the measured tails are in docs/performance.md)
SPIN_NS = 2_000_000
#: spin this long on the CPU the loop is pinned to before its clock starts [ns]
SETTLE_NS = 200_000_000
#: the percentiles reported [%]
PERCENTILES = (50.0, 99.0, 99.9, 99.99)


@contextlib.contextmanager
def pinned(first: bool = False):
    """This process on one CPU, the last it may use (the first takes most interrupts; the
    first with ``first``, for a second paced process on the machine: an emulated rig), for the
    duration; yields that CPU's number (None where affinity cannot be set). Pinned, the
    scheduler cannot move the loop to another CPU in the middle of a step, which costs a
    step its deadline."""
    try:
        allowed = os.sched_getaffinity(0)
    except (AttributeError, OSError):  # not Linux
        yield None
        return
    cpu = min(allowed) if first else max(allowed)
    try:
        os.sched_setaffinity(0, {cpu})
    except OSError:
        yield None
        return
    settle = time.perf_counter_ns() + SETTLE_NS  # moved to the CPU, and staying there
    while time.perf_counter_ns() < settle:
        pass
    try:
        yield cpu
    finally:
        with contextlib.suppress(OSError):
            os.sched_setaffinity(0, allowed)


@contextlib.contextmanager
def no_gc():
    """The garbage collector off (after one full collection, the survivors frozen) for the
    duration: no collection pauses a paced loop; reference counting still frees what a step
    allocates."""
    was = gc.isenabled()
    gc.collect()
    gc.freeze()
    gc.disable()
    try:
        yield
    finally:
        gc.unfreeze()
        if was:
            gc.enable()


def percentiles(values: np.ndarray) -> dict:
    """``{"p50": ..., "p99": ..., "p99.9": ..., "p99.99": ..., "max": ...}`` of ``values``
    (empty where there are none)."""
    if not values.size:
        return {}
    q = np.percentile(values, PERCENTILES)
    out = {f"p{p:g}": float(v) for p, v in zip(PERCENTILES, q, strict=True)}
    out["max"] = float(values.max())
    return out


class Pacer:
    """Paces ``n_steps`` steps of ``h`` seconds: :meth:`wait` before step k, :meth:`done`
    after it."""

    def __init__(
        self,
        h: float,
        n_steps: int,
        spin_ns: int = SPIN_NS,
        clock=None,
        sleep=None,
        wait: bool = True,
    ):
        #: the clock [ns] and the sleep [s] (the tests give a simulated pair)
        self.clock = clock or time.perf_counter_ns
        self.sleep = sleep or time.sleep
        self.first = 0
        #: False: no waiting, each step's time recorded only (the latency benchmark)
        self.pace = wait
        self.h_ns = int(round(h * 1e9))
        self.n = int(n_steps)
        self.spin_ns = int(spin_ns)
        self.lateness = np.zeros(self.n, np.int64)
        self.took = np.zeros(self.n, np.int64)
        self.t0 = 0
        self._began = 0
        self.steps = 0
        self.cpu: int | None = None  # the CPU the loop was pinned to

    def start(self) -> None:
        self.t0 = self.clock()
        self.first = 0

    def wait(self, k: int) -> None:
        """Until step k is due (at once where it is overdue; step 0 at once)."""
        clock = self.clock
        if k == 0 or not self.pace:
            self._began = clock()
            return
        due = self.t0 + (k - 1) * self.h_ns
        ahead = due - clock() - self.spin_ns
        if ahead > 0:
            self.sleep(ahead * 1e-9)
        now = clock()
        while now < due:
            now = clock()
        self.lateness[k] = now - due
        self._began = now

    def due_now(self, k: int = 1) -> None:
        """Step k (>= 1) is due now, the later ones a step apart: the clock starts again (a
        server whose rig has just begun; a rig catching up with its server)."""
        self.t0 = self.clock() - (k - 1) * self.h_ns

    def done(self, k: int) -> None:
        now = self.clock()
        if k == 0:
            self.first = self.took[0] = now - self._began
            self.t0 = now  # step 1 is due now: the clock starts
        else:
            self.took[k] = now - self._began
        self.steps = k + 1

    def misses(self) -> np.ndarray:
        """The paced steps (1 ...) that ended after the next step was due."""
        n = self.steps
        return 1 + np.flatnonzero(self.lateness[1:n] + self.took[1:n] > self.h_ns)

    def summary(self) -> dict:
        """``summary.json``'s ``realtime``: steps paced (1 ...), the step [us], step 0's time
        [us], deadline misses (count, the first few), and the paced steps' lateness and
        step-time percentiles and maximum [us]."""
        n = self.steps
        misses = self.misses()

        def dist(values: np.ndarray) -> dict:
            return percentiles(values[1:n] / 1e3) if n >= 2 else {}

        return {
            "steps": max(n - 1, 0),
            "step_us": self.h_ns / 1e3,
            "first_step_us": self.first / 1e3,
            "cpu": self.cpu,
            "deadline_misses": int(misses.size),
            "first_misses": [int(k) for k in misses[:10]],
            "lateness_us": dist(self.lateness),
            "step_time_us": dist(self.took),
        }

    def write_csv(self, path) -> None:
        """Per step: its index, how late it started and how long it took [us]."""
        n = self.steps
        table = np.column_stack([np.arange(n), self.lateness[:n] / 1e3, self.took[:n] / 1e3])
        tmp = f"{path}.tmp"
        np.savetxt(
            tmp, table, fmt=("%d", "%.3f", "%.3f"), delimiter=",",
            header="step,lateness_us,step_time_us", comments="",
        )  # fmt: skip
        os.replace(tmp, path)
