"""Memory of a long SS domain: peak memory of building and stepping the default SS catenary
with 2, 40, 200 and 1000 spans, compiled kernel (numba) and numpy reference, each case in its
own subprocess.

    python benchmarks/ss_memory.py [--spans 2 40 200 1000] [--steps N]

Per case: the peak of the memory Python allocates (tracemalloc, numpy's arrays included) and
the peak RSS above the process's RSS before building (VmHWM - VmRSS, Linux), while building
the model and taking N steps ``advance(120)``, also per node of a wire (the figure behind
moving.SS_BUILD_BYTES_PER_NODE, the projection by which a domain too large is refused); and the
mean step cost of those steps [ms]. A domain the model refuses up front prints its message.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

CHILD = """
import json, sys, time, tracemalloc
from fmus.catenary import CatenaryParams, kernels, make_catenary
spans, compiled, steps = int(sys.argv[1]), sys.argv[2] == "1", int(sys.argv[3])
if compiled:
    from fmus.catenary.warmup import warm_up
    warm_up()
make_catenary(CatenaryParams(), compiled=compiled).advance(120.0)  # first-call costs

def status(key):
    for line in open("/proc/self/status"):
        if line.startswith(key):
            return int(line.split()[1]) / 1024
    return float("nan")

rss0 = status("VmRSS:")
tracemalloc.start()
out = {"spans": spans, "nodes": CatenaryParams(spans=spans).nodes}
try:
    cat = make_catenary(CatenaryParams(spans=spans), compiled=compiled)
except (ValueError, MemoryError) as err:
    out["refused"] = f"{type(err).__name__}: {err}"
else:
    t0 = time.perf_counter()
    for _ in range(steps):
        cat.advance(120.0)
    out["ms_per_step"] = (time.perf_counter() - t0) / steps * 1e3
out["traced_mib"] = tracemalloc.get_traced_memory()[1] / 2**20
out["rss_mib"] = status("VmHWM:") - rss0
print(json.dumps(out))
"""


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spans", type=int, nargs="+", default=[2, 40, 200, 1000])
    ap.add_argument("--steps", type=int, default=50)
    ap.add_argument("--numpy-only", action="store_true")
    args = ap.parse_args(argv)
    from fmus.catenary import kernels

    paths = ["numpy"] if args.numpy_only or not kernels.AVAILABLE else ["compiled", "numpy"]
    print(
        f"machine: {os.cpu_count()} cores, Python {platform.python_version()}; "
        f"{args.steps} steps per case"
    )
    print(
        f"{'spans':>6}{'nodes':>8}  {'path':<9}{'traced MiB':>11}{'B/node':>8}{'RSS MiB':>9}"
        f"{'ms/step':>9}"
    )
    for spans in args.spans:
        for path in paths:
            child = [sys.executable, "-c", CHILD, str(spans), str(int(path == "compiled"))]
            proc = subprocess.run(
                [*child, str(args.steps)], cwd=ROOT, capture_output=True, text=True
            )
            if proc.returncode != 0:
                print(f"{spans:>6}{'':>8}  {path:<9} failed: {proc.stderr.strip()[-300:]}")
                continue
            r = json.loads(proc.stdout.strip().splitlines()[-1])
            head = f"{spans:>6}{r.get('nodes', ''):>8}  {path:<9}"
            per_node = r["traced_mib"] * 2**20 / r["nodes"]
            mem = f"{r['traced_mib']:>11.1f}{per_node:>8.0f}{r['rss_mib']:>9.1f}"
            if "refused" in r:
                print(f"{head}{mem}  refused: {r['refused']}")
            else:
                print(f"{head}{mem}{r['ms_per_step']:>9.3f}")


if __name__ == "__main__":
    main()
