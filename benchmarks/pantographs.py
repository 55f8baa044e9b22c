"""Several pantographs on one catenary: the catenary step's cost against their number and
their spacing (docs/pantographs.md).

    python benchmarks/pantographs.py [--speed 300] [--spacing 200] [--steps 2000] [--blocks 5]

Part 1: N = 1 to 4 pantographs, ``--spacing`` m apart, in the SS default (its domain grown by
the train's length in whole spans) and in the LS of 16 spans (the same line for every N),
compiled kernels, ``step_train`` with the contact forces of heads held 3 mm into the wire:
microseconds per step, best of ``--blocks`` blocks of ``--steps`` steps, and the ratio to
N = 1. Part 2: two pantographs at spacings of 20 to 400 m in the SS: its domain's spans,
nodes and step cost (it grows with the spacing, never with time or line length). Compare the
ratios within one run: the machine is shared.
"""

from __future__ import annotations

import argparse
import os
import platform
import time


def step_cost(params, steps: int, blocks: int) -> float:
    """Best microseconds per step_train step of a catenary built from ``params``."""
    from fmus.catenary import make_catenary

    model = make_catenary(params, compiled=True)
    heads = model.contact_wires() + 0.003
    model.step_train(heads)  # first-call costs
    best = float("inf")
    for _ in range(blocks):
        t0 = time.perf_counter()
        for _ in range(steps):
            model.step_train(heads)
        best = min(best, (time.perf_counter() - t0) / steps)
    return best * 1e6


def main(argv=None) -> int:
    from fmus.catenary import CatenaryParams
    from fmus.catenary.warmup import warm_up

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speed", type=float, default=300.0, help="km/h")
    ap.add_argument("--spacing", type=float, default=200.0, help="m, part 1")
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--blocks", type=int, default=5)
    args = ap.parse_args(argv)
    warm_up()
    print(
        f"machine: {platform.platform()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}; {args.speed:g} km/h, compiled, best of {args.blocks} x "
        f"{args.steps} steps"
    )
    print(f"part 1: N pantographs {args.spacing:g} m apart")
    print(f"{'N':>3}{'SS spans':>10}{'SS nodes':>10}{'SS us/step':>12}{'ratio':>7}"
          f"{'LS us/step':>12}{'ratio':>7}")  # fmt: skip
    first = None
    for n in range(1, 5):
        offs = tuple(-args.spacing * k for k in range(1, n))
        ss = CatenaryParams(formulation="SS", speed_kmh=args.speed, pantograph_offsets=offs)
        ls = CatenaryParams(
            formulation="LS",
            speed_kmh=args.speed,
            spans=16,
            pantograph_offsets=offs,
            pantograph_position=150.0 + args.spacing * (n - 1),
        )
        cost = (step_cost(ss, args.steps, args.blocks), step_cost(ls, args.steps, args.blocks))
        first = first or cost
        print(
            f"{n:>3}{ss.spans:>10}{ss.nodes:>10}{cost[0]:>12.1f}{cost[0] / first[0]:>7.2f}"
            f"{cost[1]:>12.1f}{cost[1] / first[1]:>7.2f}"
        )
    print("part 2: two pantographs in the SS against their spacing")
    print(f"{'spacing m':>10}{'SS spans':>10}{'SS nodes':>10}{'SS us/step':>12}{'/ one':>7}")
    one = step_cost(CatenaryParams(formulation="SS", speed_kmh=args.speed), args.steps,
                    args.blocks)  # fmt: skip
    for spacing in (20.0, 50.0, 100.0, 200.0, 400.0):
        ss = CatenaryParams(formulation="SS", speed_kmh=args.speed, pantograph_offsets=(-spacing,))
        cost = step_cost(ss, args.steps, args.blocks)
        print(f"{spacing:>10g}{ss.spans:>10}{ss.nodes:>10}{cost:>12.1f}{cost / one:>7.2f}")

    return 0


if __name__ == "__main__":
    raise SystemExit(main())
