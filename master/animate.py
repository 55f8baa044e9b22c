"""``python -m master animate RUN_DIR``: the run's wires as a film, from its ``fields.csv``.

One frame per fields row (``simulation.fields_interval``; ``--every K``: every K-th): the
catenary as it hangs with the droppers coloured by their tension (slack ones dotted red), the
supports and steady arms, the pantograph heads; the carrier wire's displacement and the contact
wire's uplift [mm] on their own axes; the contact force over the whole run below, a cursor at
the frame's time (:class:`master.scene.CatenaryFigure`). The view follows the pantograph (SS:
the moving domain; LS: ``--width`` metres around it, default three spans) or, ``--window line``,
stays on everything the run covers (LS: the whole line; SS: the stretch its domain travelled).

MP4 through matplotlib's ffmpeg writer where ffmpeg is installed, else GIF (pillow); written
to a temporary file beside the target and renamed over it when complete, so an interrupted or
failed film leaves any earlier one as it was. The y limits, the tension colour scale and the x
range are read in a first pass over the fields, so every frame has the same axes.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from master.errors import CaseError
from master.files import fields_header, read_timeseries_csv
from master.scene import CatenaryFigure, Scene

FORMATS = ("mp4", "gif")
WINDOWS = ("follow", "line")
#: the frame rate's bounds [1/s]: the default plays in real time within them
FPS_RANGE = (1, 30)
#: the most samples of the force trace drawn
TRACE_SAMPLES = 20000


def ffmpeg_available() -> bool:
    """Whether matplotlib finds ffmpeg (``animation.ffmpeg_path``, default: on PATH)."""
    from matplotlib.animation import writers

    return writers.is_available("ffmpeg")


@dataclass
class Film:
    """What :func:`animate` wrote: ``path``, ``frames``, their times ``t0``..``t1`` [s],
    ``fps``, ``seconds`` (wall time), ``bytes``."""

    path: Path
    frames: int
    t0: float
    t1: float
    fps: int
    seconds: float
    bytes: int


def _check(run_dir: Path, fmt: str | None, out: Path | None, every: int, width, fps, dpi):
    """CaseError (one line) for a request that cannot make a film; the format and the path."""
    if not run_dir.is_dir():
        raise CaseError(f"{run_dir} is not a folder: give a run's output folder (runs/<case>)")
    if not (run_dir / "case.toml").is_file():
        raise CaseError(
            f"{run_dir} has no case.toml: give the output folder of a run "
            "(python -m master run CASE --out RUN_DIR)"
        )
    fields = run_dir / "fields.csv"
    if not fields.is_file():
        raise CaseError(
            f"{run_dir} has no fields.csv (the run's wire snapshots): run the case with "
            "simulation.fields_interval > 0, e.g. --set simulation.fields_interval=0.05"
        )
    if every < 1:
        raise CaseError(f"--every {every} must be a whole number >= 1 (every K-th fields row)")
    for name, value in (("--width", width), ("--fps", fps), ("--dpi", dpi)):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise CaseError(f"{name} {value:g} must be a finite number > 0")
    if fps is not None and not FPS_RANGE[0] <= fps <= FPS_RANGE[1]:
        raise CaseError(f"--fps {fps:g} must be {FPS_RANGE[0]}-{FPS_RANGE[1]} frames a second")
    if fmt is None and out is not None and out.suffix.lstrip(".") in FORMATS:
        fmt = out.suffix.lstrip(".")
    if fmt is None:
        fmt = "mp4" if ffmpeg_available() else "gif"
    if fmt not in FORMATS:
        raise CaseError(f"--format {fmt!r} must be one of {', '.join(FORMATS)}")
    if fmt == "mp4" and not ffmpeg_available():
        raise CaseError(
            "--format mp4 needs ffmpeg, which is not installed here: install it "
            "(e.g. apt-get install ffmpeg) or use --format gif"
        )
    path = out if out is not None else run_dir / f"animation.{fmt}"
    if path.suffix != f".{fmt}":
        raise CaseError(f"--out {path} must end in .{fmt} for --format {fmt}")
    if not path.parent.is_dir():
        raise CaseError(f"--out {path}: its folder {path.parent} does not exist")
    return fmt, path, fields


def _trace(run_dir: Path, scene: Scene):
    """The contact force over time for the film's bottom axes: (t, [(label, force), ...],
    analysis window); None where the run has no time series."""
    ts = run_dir / "timeseries.csv"
    if not ts.is_file():
        return None
    cols = read_timeseries_csv(ts)
    t = cols["time"]
    if t.size < 2:
        return None
    k = max(1, t.size // TRACE_SAMPLES)
    curves = [("raw", cols["contact_force"][::k])]
    if "contact_force_filtered" in cols:
        curves.append(("filtered", cols["contact_force_filtered"][::k]))
    for i in range(2, 5):
        if f"contact_force_{i}" in cols:
            curves.append((f"pantograph {i} (raw)", cols[f"contact_force_{i}"][::k]))
    return t[::k], curves, scene.case.window


def animate(
    run_dir: Path,
    fmt: str | None = None,
    out: Path | None = None,
    window: str = "follow",
    width: float | None = None,
    every: int = 1,
    t0: float = -math.inf,
    t1: float = math.inf,
    fps: int | None = None,
    dpi: float = 100.0,
    progress: bool = True,
) -> Film:
    """Write the film of the run in ``run_dir`` (see the module's docstring); CaseError (one
    line) for a request that cannot be made, before anything is written."""
    from matplotlib.animation import FFMpegWriter, PillowWriter
    from tqdm import tqdm

    run_dir = Path(run_dir)
    if window not in WINDOWS:
        raise CaseError(f"--window {window!r} must be one of {', '.join(WINDOWS)}")
    fmt, path, fields = _check(run_dir, fmt, None if out is None else Path(out), every, width,
                               fps, dpi)  # fmt: skip
    try:
        scene = Scene.from_run(run_dir)
        fields_header(fields)
        extent = _first_pass(scene, fields, every, t0, t1)
    except ValueError as err:
        raise CaseError(f"{run_dir}: {err}") from None
    if extent["frames"] == 0:
        raise CaseError(
            f"{fields} has no row with {t0:g} <= t <= {t1:g} s: give --from/--to within the "
            "run's time"
        )
    interval = scene.case.simulation.fields_interval * every
    if fps is None:
        fps = min(max(round(1.0 / interval), FPS_RANGE[0]), FPS_RANGE[1])
    span = scene.span
    if width is None and scene.formulation == "LS":
        width = 3.0 * span
    fig = CatenaryFigure(
        scene, extent["tension"], trace=_trace(run_dir, scene), figsize=(10.0, 8.5)
    )
    cat, car, con = fig.axes[:3]
    lo, hi = extent["x"]
    fig.draw_supports(lo, hi)
    for ax, key in ((cat, "height"), (car, "carrier"), (con, "uplift")):
        a, b = extent[key]
        pad = 0.08 * (b - a) if b > a else 1.0
        ax.set_ylim(a - pad, b + pad)
    if window == "line":
        cat.set_xlim(lo, hi)
    fig.legend()
    writer = (
        FFMpegWriter(fps=fps, codec="h264", extra_args=["-pix_fmt", "yuv420p"])
        if fmt == "mp4"
        else PillowWriter(fps=fps)
    )
    tmp = path.with_name(f".{path.stem}.partial{path.suffix}")
    start = time.perf_counter()
    bar = tqdm(total=extent["frames"], unit="frame", desc=path.name,
               disable=not progress or None, mininterval=0.5)  # fmt: skip
    frames, first, last = 0, math.nan, math.nan
    writer.setup(fig.fig, str(tmp), dpi)
    try:
        for view in scene.views(fields, every, t0, t1):
            fig.set_view(view)
            if window == "follow":
                if width is None:  # SS: its moving domain
                    cat.set_xlim(float(view.x[0]), float(view.x[-1]))
                else:
                    xp = float(view.pantographs[0])
                    cat.set_xlim(max(xp - 0.5 * width, lo), min(xp + 0.5 * width, hi))
            where = f"pantograph at x = {view.pantographs[0]:.1f} m"
            cat.set_title(f"{scene.title}: t = {view.t:.2f} s, {where}")
            writer.grab_frame()
            frames += 1
            first = view.t if frames == 1 else first
            last = view.t
            bar.update(1)
    except BaseException:
        # the writer's own clean-up (ffmpeg's process, pillow's frames); what it makes of a
        # broken film is thrown away with the temporary file, the first error is the one told
        with contextlib.suppress(Exception):
            writer.finish()
        raise
    else:
        writer.finish()
        os.replace(tmp, path)
    finally:
        bar.close()
        tmp.unlink(missing_ok=True)
    if path.parent.resolve() == run_dir.resolve() and (run_dir / "report.html").exists():
        from master.post import report

        report.write_run_report(run_dir)  # the run's page links its new film
    return Film(
        path=path,
        frames=frames,
        t0=first,
        t1=last,
        fps=fps,
        seconds=time.perf_counter() - start,
        bytes=path.stat().st_size,
    )


def _first_pass(scene: Scene, fields: Path, every: int, t0: float, t1: float) -> dict:
    """Over the frames: their count, the x range they cover, the wires' height, carrier
    displacement and uplift ranges [m, mm, mm] and the largest dropper tension [N]."""
    n, lo, hi = 0, math.inf, -math.inf
    ranges = {k: [math.inf, -math.inf] for k in ("height", "carrier", "uplift")}
    tension = scene.static_tension_max()
    for v in scene.views(fields, every, t0, t1):
        n += 1
        lo, hi = min(lo, float(v.x[0])), max(hi, float(v.x[-1]))
        for key, values in (
            ("height", np.concatenate([v.carrier, v.contact])),
            ("carrier", 1e3 * v.carrier_dyn),
            ("uplift", 1e3 * v.uplift),
        ):
            r = ranges[key]
            r[0], r[1] = min(r[0], float(values.min())), max(r[1], float(values.max()))
        tension = max(tension, float(v.tension.max(initial=0.0)))
    return {
        "frames": n,
        "x": (lo, hi),
        "tension": tension,
        **{k: tuple(v) for k, v in ranges.items()},
    }
