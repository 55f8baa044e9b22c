"""Worst-case step latency for hardware in the loop: the distribution of the catenary's step,
and of the whole coupled step, not only its mean.

    python benchmarks/latency.py [--steps 1000000] [--coupled-steps 200000]

1. The catenary core's step (``advance``, the compiled kernels, called from Python) over
   ``--steps`` steps each (pinned to one CPU, as the paced loop is) for the SS default (4
   spans, the converged grid at 250 km/h), the thesis's SS set-up (1 span, dx 0.4 m, dt
   0.7 ms, first-order boundaries) and the LS of 16 spans on the thesis's grid (made anew
   every 15,000 steps, outside the timing, before its pantograph leaves the line); the
   garbage collector off, the times in a preallocated array, and the net number of Python
   memory blocks allocated over the steps (0: the step allocates nothing that stays).
2. The coupled step through both FMUs, the code path of ``run --realtime`` (the Python loop,
   each step's time taken by its pacer, here without waiting: back to back), over
   ``--coupled-steps`` steps of thesis-tc1 (SS thesis set-up), the SS default (en50318 as SS)
   and thesis-tc1-ls (LS 16 spans, at 20 km/h to stay on the line).

Percentiles p50, p99, p99.9, p99.99 and the maximum in microseconds, with the machine. The
machine is shared: the tail is the machine's as much as the code's.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from fmus.catenary import CatenaryParams, make_catenary
from fmus.catenary.params import THESIS_GRID
from master.realtime.pace import PERCENTILES, Pacer, no_gc, pinned

CORES = {
    "SS default (8 spans, dx 0.1 m)": lambda: CatenaryParams(formulation="SS"),
    "SS thesis set-up (1 span)": lambda: CatenaryParams(
        formulation="SS",
        spans=1,
        boundary="thesis-abc",
        slack_droppers=False,
        pantograph_position=30.0,
        **THESIS_GRID,
    ),
    "LS 16 spans (thesis grid)": lambda: CatenaryParams(
        formulation="LS", spans=16, pantograph_position=5.0, **THESIS_GRID
    ),
}
COUPLED = {
    "thesis-tc1 (SS 1 span)": ("thesis-tc1", []),
    "en50318 as SS default (8 spans)": (
        "en50318",
        ['catenary.formulation="SS"', "catenary.spans=4"],
    ),
    # 20 km/h: 200,000 steps stay on the 960 m line (the LS step costs the same at any speed)
    "thesis-tc1-ls 20 km/h (LS 16)": ("thesis-tc1-ls", ["catenary.speed_kmh=20.0"]),
}
#: the LS core is made anew (outside the timing) after this many steps, before its pantograph
#: leaves the 16 spans (13.7 s at 250 km/h)
LS_CHUNK = 15_000


def row(name: str, dt_us: float, us: np.ndarray, extra: str = "") -> str:
    q = np.percentile(us, PERCENTILES)
    cells = " ".join(f"{v:>9.1f}" for v in q)
    return f"{name:<32} {dt_us:>7.1f} {cells} {us.max():>9.1f} {extra}"


def header(first: str) -> str:
    ps = " ".join(f"{'p' + format(p, 'g'):>9}" for p in PERCENTILES)
    return f"{first:<32} {'dt [us]':>7} {ps} {'max':>9}"


def core_steps(steps: int) -> None:
    print(f"\n1. catenary core step [us], {steps:,} steps each, garbage collector off")
    print(header("model") + " net blocks")
    for name, make in CORES.items():
        p = make()
        chunk = LS_CHUNK if p.formulation == "LS" else steps
        times = np.empty(steps, np.int64)
        clock = time.perf_counter_ns
        blocks = 0
        for start in range(0, steps, chunk):
            cat = make_catenary(p)
            for _ in range(200):  # the kernels compiled or loaded, the caches warm
                cat.advance(120.0)
            with no_gc(), pinned():
                before = sys.getallocatedblocks()
                for k in range(start, min(start + chunk, steps)):
                    t0 = clock()
                    cat.advance(120.0)
                    times[k] = clock() - t0
                blocks += sys.getallocatedblocks() - before
        print(row(name, p.dt * 1e6, times / 1e3, f"{blocks:>+10d}"), flush=True)


def coupled_steps(steps: int) -> None:
    from master.case import load_case
    from master.cosim.engine import run_fmus
    from master.run import prepare

    print(f"\n2. coupled step through both FMUs [us], {steps:,} steps each, back to back")
    print(header("case"))
    for name, (case, sets) in COUPLED.items():
        with tempfile.TemporaryDirectory() as tmp:
            eff = load_case(case, [*sets, "simulation.fields_interval=0"])
            plan = prepare(eff, Path(tmp) / "out", allow_large=True)
            setup = plan.setup
            setup.t_end = steps * setup.step
            setup.pacer = pacer = Pacer(setup.step, steps, wait=False)
            run_fmus(setup, lambda values: None)
            n = pacer.steps
            print(row(name, setup.step * 1e6, pacer.took[1:n] / 1e3), flush=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=1_000_000)
    ap.add_argument("--coupled-steps", type=int, default=200_000)
    args = ap.parse_args()
    print(
        f"machine: {platform.node()} {platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}, load average "
        f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}"
    )
    core_steps(args.steps)
    coupled_steps(args.coupled_steps)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
