"""Wall time of a speed sweep on 1 and on 2 local Dask workers: the speed-up and the overhead.

    python benchmarks/sweep_bench.py [--runs 16] [--t-end 1.0] [--workers 1 2] [--out DIR]

The sweep: thesis test case 2 (SS, one span) at ``--runs`` speeds from 200 to 300 km/h, each
run ``--t-end`` simulated seconds without wire snapshots, each run a full co-simulation through
the FMUs in its own ``python -m master run`` process started by a Dask worker. For each number
of workers it reports:

- ``wall``: the whole ``run_sweep`` call (cluster start and stop, the runs, table and plots);
- ``sum run``: the runs' own wall times (summary.json ``wall_time_s``: FMU instantiation to
  termination) and ``sum process``: the runs' whole processes (interpreter start, imports, case
  set-up, post-processing and plots of each run);
- ``speed-up``: wall on 1 worker / wall on N;
- ``Dask/run``: (N * wall - sum process) / runs, the worker time per run not spent in a run's
  process (cluster start, scheduling, the client's table and plots), and ``process/run``:
  (sum process - sum run) / runs, the cost per run of running it in its own process;
- ``cluster``: starting and closing an empty LocalCluster of N workers, measured apart.

One short run before the timing builds the FMUs if needed and fills the caches.
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import sys
import tempfile
import time
from importlib.metadata import version
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from master.sweep import default_workers, local_cluster, parse_sweep, run_sweep  # noqa: E402


def cluster_start_stop(n: int) -> float:
    from dask.distributed import Client

    t0 = time.perf_counter()
    with local_cluster(n) as cluster, Client(cluster) as client:
        client.wait_for_workers(n)
    return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=16)
    ap.add_argument("--t-end", type=float, default=1.0, help="simulated time per run [s]")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--out", help="keep the sweeps' folders here (default: a temporary folder)")
    args = ap.parse_args()

    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores ({default_workers()} usable), "
        f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}"
    )
    print(
        "versions: python "
        + platform.python_version()
        + ", "
        + ", ".join(
            f"{p} {version(p)}"
            for p in ("dask", "distributed", "numpy", "scipy", "fmpy", "pythonfmu")
        )
    )
    sweep = parse_sweep(
        {
            "name": "bench-speed",
            "base": "thesis-tc2",
            "parameters": {"catenary.speed_kmh": {"start": 200.0, "stop": 300.0, "num": args.runs}},
            "overrides": {"simulation.t_end": args.t_end, "simulation.fields_interval": 0},
        }
    )
    print(
        f"sweep: thesis-tc2 (SS) at {args.runs} speeds 200-300 km/h, {args.t_end:g} s "
        f"simulated each ({round(args.t_end / 7e-4)} steps), fields off"
    )
    root = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="sweep_bench_"))
    results = {}
    try:
        # outside the timing: the FMUs built, and one run to fill the caches (numba kernels)
        run_sweep(
            parse_sweep(
                {
                    "name": "warm-up",
                    "base": "thesis-tc2",
                    "parameters": {"catenary.speed_kmh": [250.0]},
                    "overrides": {"simulation.t_end": 0.1, "simulation.fields_interval": 0},
                }
            ),
            root / "warm-up",
            workers=1,
            progress=False,
        )
        for n in args.workers:
            out = root / f"workers-{n}"
            if out.exists():
                shutil.rmtree(out)  # every run done again
            res = run_sweep(sweep, out, workers=n, progress=False)
            rows = res["rows"]
            if res["ok"] != args.runs:
                bad = [r["error"] for r in rows if r["status"] != "ok"]
                print(f"{n} workers: {res['failed']} runs failed: {bad[:1]}")
                return 1
            sum_run = sum(r["wall_time_s"] for r in rows)
            sum_proc = sum(r["process_wall_time_s"] for r in rows)
            results[n] = {
                "wall": res["wall_time_s"],
                "sum_run": sum_run,
                "sum_proc": sum_proc,
                "workers": res["workers"],
                "cluster": cluster_start_stop(n),
            }
    finally:
        if not args.out:
            shutil.rmtree(root, ignore_errors=True)
    t1 = results.get(1, {}).get("wall")
    print(
        f"{'workers':>7} {'wall [s]':>9} {'sum run [s]':>11} {'sum process [s]':>15} "
        f"{'speed-up':>8} {'Dask/run [s]':>12} {'process/run [s]':>15} {'cluster [s]':>11}"
    )
    for r in results.values():
        speedup = f"{t1 / r['wall']:.2f}" if t1 else "-"
        dask_per_run = (r["workers"] * r["wall"] - r["sum_proc"]) / args.runs
        proc_per_run = (r["sum_proc"] - r["sum_run"]) / args.runs
        print(
            f"{r['workers']:>7} {r['wall']:>9.2f} {r['sum_run']:>11.2f} {r['sum_proc']:>15.2f} "
            f"{speedup:>8} {dask_per_run:>12.3f} {proc_per_run:>15.3f} {r['cluster']:>11.2f}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
