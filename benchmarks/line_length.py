"""The SS on a line described support by support: step cost against the line's length and
the bodies on it.

    python benchmarks/line_length.py [--km 1 5 20] [--steps N] [--speed 250] [--rounds 3]

Per length, a line of spans drawn uniformly from 50 to 70 m (whole metres, seeded), nine
droppers per span (the first and last 5 m from the supports, the others evenly between)
designed for a presag of 1/1000 of the span, written as a CSV
table of supports; in its own subprocess: the SS default (8 spans, the speed's default grid)
built with the domain's travel in the middle of the line, the build's wall time (the static solution
of the whole line) and peak RSS above the process's RSS before it (beside the projection the
run's check refuses a line by, ``fmus.catenary.fixed.static_line_bytes``), then the step cost
``advance(120)`` (best of --blocks blocks of N steps, compiled kernel). The periodic line's SS is
printed first for reference; last, the first line again with steady arms (1 kg, 200 N/m) at
every inner support ("+ arms", about 5 in the domain), then also clamps and dropper masses at
every dropper ("+ clamps", about 90 in the domain); then the first and the last line with a
stitch wire at every inner support (18 m, 2.8 kN, 0.31 kg/m: about 5 wires, 175 nodes in the
domain; "+ stitches", "+ stitches <km>"). Compare the ratios within one run: the machine is
shared.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

CHILD = """
import json, sys, time
from fmus.catenary import CatenaryParams, make_catenary
from fmus.catenary.warmup import warm_up
line, speed, steps, blocks = sys.argv[1], float(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
warm_up()
make_catenary(CatenaryParams(speed_kmh=speed)).advance(120.0)  # first-call costs

def status(key):
    for row in open("/proc/self/status"):
        if row.startswith(key):
            return int(row.split()[1]) / 1024
    return float("nan")

rss0 = status("VmRSS:")
t0 = time.perf_counter()
if line == "periodic":
    p = CatenaryParams(speed_kmh=speed)
    length = float("inf")
else:
    p0 = CatenaryParams(speed_kmh=speed, line_file=line)
    length = p0.line.length
    # the domain's whole travel in the middle of the line (it must not run off its end)
    start = max(0.0, (length - p0.length - p0.speed * p0.dt * steps * blocks) / 2)
    p = p0.with_changes(start_offset=round(start / p0.span) * p0.span)
cat = make_catenary(p)
build = time.perf_counter() - t0
best = float("inf")
for _ in range(blocks):
    t0 = time.perf_counter()
    for _ in range(steps):
        cat.advance(120.0)
    best = min(best, (time.perf_counter() - t0) / steps)
from fmus.catenary.fixed import static_line_bytes
print(json.dumps({"length_m": length, "nodes": p.nodes, "dx": p.dx, "build_s": build,
                  "rss_mib": status("VmHWM:") - rss0, "us_per_step": best * 1e6,
                  "projected_mib": static_line_bytes(p) / 2**20}))
"""


#: the 2 km line with bodies (docs/lines.md): steady arms at every inner support, then also
#: clamps and dropper masses at every dropper
BODIES = {
    "+ arms": "steady_arm_mass = 1.0\nsteady_arm_stiffness = 200.0\n",
    "+ clamps": "steady_arm_mass = 1.0\nsteady_arm_stiffness = 200.0\n",
}
STITCHES = "stitch_length = 18.0\nstitch_tension = 2800.0\nstitch_mass_per_length = 0.31\n"
CLAMPS = "[masses]\ncarrier_clamp = 0.165\ncontact_clamp = 0.195\ndropper_mass_per_length = 0.1\n"


def write_line(folder: Path, km: float, seed: int = 1, extra: str = "", masses: str = "") -> Path:
    """A line of about ``km`` km as a TOML file with a CSV table of supports; ``extra``: more
    [defaults] keys, ``masses``: a [masses] table."""
    rng = np.random.default_rng(seed)
    spans = []
    while sum(spans) < km * 1000.0:
        spans.append(float(rng.integers(50, 71)))
    x = np.concatenate([[0.0], np.cumsum(spans)])
    csv = folder / f"line-{km:g}km.csv"
    csv.write_text("position\n" + "".join(f"{v:.1f}\n" for v in x))
    toml = folder / f"line-{km:g}km-{len(extra) + len(masses)}.toml"
    toml.write_text(
        f'supports_csv = "{csv.name}"\n{masses}[defaults]\ndropper_count = 9\n'
        f"dropper_end_distance = 5.0\npresag_ratio = 0.001\n{extra}"
    )
    return toml


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--km", type=float, nargs="+", default=[2.0, 5.0, 20.0])
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--speed", type=float, default=250.0)
    ap.add_argument("--blocks", type=int, default=7, help="blocks of N steps (the best counts)")
    ap.add_argument(
        "--rounds", type=int, default=3, help="every line this many times (the best counts)"
    )
    args = ap.parse_args(argv)
    print(
        f"machine: {platform.platform()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}; SS default at {args.speed:g} km/h, best of {args.rounds} "
        f"rounds x {args.blocks} x {args.steps} steps (build: best of the rounds)"
    )
    print(
        f"{'line':>10}{'line nodes':>12}{'build s':>9}{'RSS MiB':>9}{'proj MiB':>9}"
        f"{'us/step':>9}{'ratio':>7}"
    )
    with tempfile.TemporaryDirectory() as tmp:
        lines = ["periodic"] + [str(write_line(Path(tmp), km)) for km in args.km]
        km0 = args.km[0]
        lines.append(str(write_line(Path(tmp), km0, extra=BODIES["+ arms"])))
        lines.append(str(write_line(Path(tmp), km0, extra=BODIES["+ clamps"], masses=CLAMPS)))
        lines.append(str(write_line(Path(tmp), km0, extra=STITCHES)))
        lines.append(str(write_line(Path(tmp), args.km[-1], extra=STITCHES)))
        labels = ["periodic", *[f"{km:.2f} km" for km in args.km], "+ arms", "+ clamps"]
        labels += ["+ stitches", f"+ stitches {args.km[-1]:g} km"]
        results: dict[str, dict] = {}
        for _ in range(args.rounds):  # every line once per round: the noise spread over all
            for line, label in zip(lines, labels, strict=True):
                proc = subprocess.run(
                    [sys.executable, "-c", CHILD, line, str(args.speed), str(args.steps),
                     str(args.blocks)],
                    cwd=ROOT,
                    capture_output=True,
                    text=True,
                )  # fmt: skip
                if proc.returncode != 0:
                    print(f"{Path(line).stem:>10} failed: {proc.stderr.strip()[-300:]}")
                    continue
                r = json.loads(proc.stdout.strip().splitlines()[-1])
                best = results.setdefault(label, r)
                for key in ("us_per_step", "build_s"):
                    best[key] = min(best[key], r[key])
        first = None
        for line, label in zip(lines, labels, strict=True):
            if label not in results:
                continue
            r = results[label]
            name = (
                label
                if label.startswith("+") or line == "periodic"
                else (f"{r['length_m'] / 1000:.2f} km")
            )
            if label.startswith("+ stitches "):
                name = f"+ stitches {r['length_m'] / 1000:.2f} km"
            nodes = "-" if line == "periodic" else f"{round(r['length_m'] / r['dx']) + 1}"
            if line != "periodic" and first is None:
                first = r["us_per_step"]
            ratio = "" if first is None else f"{r['us_per_step'] / first:.2f}"
            proj = "-" if line == "periodic" else f"{r['projected_mib']:.1f}"
            print(
                f"{name:>10} {nodes:>11}{r['build_s']:>9.2f}{r['rss_mib']:>9.1f}{proj:>9}"
                f"{r['us_per_step']:>9.1f}{ratio:>7}"
            )


if __name__ == "__main__":
    main()
