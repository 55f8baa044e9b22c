"""``python -m master animate RUN_DIR``: the run's wires as a film, from its ``fields.csv``.

One frame per fields row (``simulation.fields_interval``; ``--every K``: every K-th): the
catenary as it hangs with the droppers coloured by their tension (slack ones dotted red), the
supports and steady arms, the pantograph heads; the carrier wire's displacement and the contact
wire's uplift [mm] on their own axes; the contact force over the whole run below, a cursor at
the frame's time (:class:`master.pictures.scene.CatenaryFigure`). The view follows the
pantograph (SS: the moving domain; LS: ``--width`` metres around it, default three spans) or,
``--window line``, stays on everything the run covers (LS: the whole line; SS: the stretch its
domain travelled).

MP4 through matplotlib's ffmpeg writer where ffmpeg is installed, else GIF (pillow); written
to a temporary file beside the target and renamed over it when complete, so an interrupted or
failed film leaves any earlier one as it was. The y limits, the tension colour scale and the x
range are read in a first pass over the fields, so every frame has the same axes.
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from master.errors import CaseError
from master.files import check_output_file, fields_times, read_timeseries_csv
from master.pictures.scene import MIN_MM, CatenaryFigure, Scene

FORMATS = ("mp4", "gif")
WINDOWS = ("follow", "line")
#: the frame rate's bounds [1/s]: the default plays in real time within them
FPS_RANGE = (1, 30)
#: the most samples of the force trace drawn
TRACE_SAMPLES = 20000
#: the resolution's bounds [pixels per inch]: a frame of 200-4000 pixels across
DPI_RANGE = (20, 400)
#: the shortest view along the line [m]
MIN_WIDTH = 1.0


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
    if width is not None and width < MIN_WIDTH:
        raise CaseError(f"--width {width:g} m must be at least {MIN_WIDTH:g} m (the view's length)")
    if not DPI_RANGE[0] <= dpi <= DPI_RANGE[1]:
        raise CaseError(
            f"--dpi {dpi:g} must be {DPI_RANGE[0]}-{DPI_RANGE[1]} (100: 1000 x 850 pixels)"
        )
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
    # a folder, below a file, a place that cannot be written (/proc): before any frame
    check_output_file(path, "--out", f".{fmt}")
    return fmt, path, fields


def _trace(run_dir: Path, scene: Scene):
    """The contact force over time for the film's bottom axes: (t, [(label, force), ...],
    analysis window): pantograph 1's raw and filtered force, with several pantographs each
    one's filtered force (the case's low-pass); None where the run has no time series."""
    ts = run_dir / "timeseries.csv"
    if not ts.is_file():
        return None
    fix = "run the case again, or move timeseries.csv away for a film without the force trace"
    try:
        cols = read_timeseries_csv(ts)
    except ValueError as err:
        raise CaseError(f"{err}: {fix}") from None
    lacking = [c for c in ("time", "contact_force") if c not in cols]
    if lacking:
        raise CaseError(f"{ts} has no column {', '.join(lacking)}: it is not a run's; {fix}")
    t = cols["time"]
    if t.size < 2:
        return None
    k = max(1, t.size // TRACE_SAMPLES)
    others = [i for i in range(2, 5) if f"contact_force_{i}" in cols]
    first = "pantograph 1 " if others else ""
    curves = [(f"{first}raw", cols["contact_force"][::k])]
    if "contact_force_filtered" in cols:
        curves.append((f"{first}filtered", cols["contact_force_filtered"][::k]))
    if others:
        from master.post import lowpass

        dt = float(t[1] - t[0])
        for i in others:
            try:
                f = lowpass(cols[f"contact_force_{i}"], dt, scene.case.simulation.cutoff_hz)
            except ValueError:  # too short a record to filter: the raw force
                f, label = cols[f"contact_force_{i}"], f"pantograph {i} raw"
            else:
                label = f"pantograph {i} filtered"
            curves.append((label, f[::k]))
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
    for name, value in (("--from", t0), ("--to", t1)):
        if math.isnan(value):
            raise CaseError(f"{name} {value} must be a time [s]")
    fmt, path, fields = _check(run_dir, fmt, None if out is None else Path(out), every, width,
                               fps, dpi)  # fmt: skip
    scene, extent = _read(run_dir, fields, every, t0, t1)
    if fps is None:  # real time: the rows' own spacing
        interval = extent["interval"]
        fps = FPS_RANGE[1] if interval <= 0 else round(1.0 / interval)
        fps = min(max(fps, FPS_RANGE[0]), FPS_RANGE[1])
    if width is None and scene.formulation == "LS":
        width = 3.0 * scene.span + float(np.ptp(scene.offsets))
    fig = _figure(run_dir, scene, extent, window)
    writer = (
        FFMpegWriter(fps=fps, codec="h264", extra_args=["-pix_fmt", "yuv420p"])
        if fmt == "mp4"
        else PillowWriter(fps=fps)
    )
    tmp = path.with_name(f".{path.stem}.partial{path.suffix}")
    start = time.perf_counter()
    bar = tqdm(total=extent["frames"], unit="frame", desc=path.name,
               disable=not progress or None, mininterval=0.5)  # fmt: skip
    writer.setup(fig.fig, str(tmp), dpi)
    # a TERM (a batch system, timeout) ends the film as Ctrl-C does: cleaned up, not killed
    term = signal.getsignal(signal.SIGTERM)
    signal.signal(signal.SIGTERM, _terminated)
    try:
        times = _frames(writer, fig, scene, fields, every, extent, window, width, bar.update)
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
        signal.signal(signal.SIGTERM, term)
        bar.close()
        tmp.unlink(missing_ok=True)
    if path.parent.resolve() == run_dir.resolve() and (run_dir / "report.html").is_file():
        from master import report

        report.write_run_report(run_dir)  # the run's page links its new film
    return Film(
        path=path,
        frames=len(times),
        t0=times[0] if times else math.nan,
        t1=times[-1] if times else math.nan,
        fps=fps,
        seconds=time.perf_counter() - start,
        bytes=path.stat().st_size,
    )


def _read(run_dir: Path, fields: Path, every: int, t0: float, t1: float):
    """(the run's :class:`Scene`, :func:`_first_pass` over the frames in [t0, t1]); CaseError
    (one line) where the folder's files disagree or no row is in [t0, t1]."""
    try:
        scene = Scene.from_run(run_dir)
        times = fields_times(fields)
        if times.size == 0:
            raise ValueError(f"{fields} has no rows (a run that stopped before its first step?)")
        # --from/--to take the rows within a quarter row of them (the rows' times are whole
        # steps: 0.1001 s for "0.1 s")
        tol = 0.25 * float(np.median(np.diff(times))) if times.size > 1 else 0.0
        extent = _first_pass(scene, fields, every, t0 - tol, t1 + tol)
    except CaseError:
        raise  # names its file
    except (ValueError, UnicodeDecodeError) as err:
        raise CaseError(f"{run_dir}: {err}") from None
    if extent["frames"] == 0:
        raise CaseError(
            f"{fields} has no row with {t0:g} <= t <= {t1:g} s (its rows: {times[0]:g} to "
            f"{times[-1]:g} s): give --from/--to within them"
        )
    return scene, extent


def _figure(run_dir: Path, scene: Scene, extent: dict, window: str) -> CatenaryFigure:
    """The film's figure with what stays the same in every frame: the force trace, the
    supports, the y limits (and with ``window = "line"`` the x range) of the first pass."""
    fig = CatenaryFigure(
        scene, extent["tension"], trace=_trace(run_dir, scene), figsize=(10.0, 8.5)
    )
    cat, car, con = fig.axes[:3]
    lo, hi = extent["x"]
    fig.draw_supports(lo, hi)
    for ax, key in ((cat, "height"), (car, "carrier"), (con, "uplift")):
        a, b = extent[key]
        ax.set_ylim(*fig.limits(a, b, 0.05 if key == "height" else MIN_MM))
    if window == "line":
        cat.set_xlim(lo, hi)
    fig.legend()
    return fig


def _frames(writer, fig: CatenaryFigure, scene: Scene, fields: Path, every: int, extent: dict,
            window: str, width: float | None, update) -> list[float]:  # fmt: skip
    """Each frame's view put on ``fig`` and grabbed by ``writer`` (``update(1)`` after each);
    the frames' times [s]."""
    cat = fig.axes[0]
    lo, hi = extent["x"]
    times = []
    for view in scene.views(fields, every, extent["t0"], extent["t1"]):
        fig.set_view(view)
        if window == "follow":
            if width is None:  # SS: its moving domain
                cat.set_xlim(float(view.x[0]), float(view.x[-1]))
            else:  # the middle of the train (one pantograph: the pantograph)
                xm = float(np.mean(view.pantographs))
                cat.set_xlim(max(xm - 0.5 * width, lo), min(xm + 0.5 * width, hi))
        where = f"pantograph at x = {view.pantographs[0]:.1f} m"
        cat.set_title(f"{scene.title}: t = {view.t:.2f} s, {where}")
        writer.grab_frame()
        times.append(view.t)
        update(1)
    return times


def _first_pass(scene: Scene, fields: Path, every: int, t0: float, t1: float) -> dict:
    """Over the frames: their count, first and last time [s] and mean spacing [s], the x
    range they cover, the wires' height, carrier displacement and uplift ranges [m, mm, mm]
    and the largest dropper tension [N]."""
    n, lo, hi, t_first, t_last = 0, math.inf, -math.inf, math.nan, math.nan
    ranges = {k: [math.inf, -math.inf] for k in ("height", "carrier", "uplift")}
    tension = scene.static_tension_max()
    for v in scene.views(fields, every, t0, t1):
        n += 1
        t_first = v.t if n == 1 else t_first
        t_last = v.t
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
        "t0": t_first,
        "t1": t_last,
        "interval": (t_last - t_first) / (n - 1) if n > 1 else 0.0,
        "x": (lo, hi),
        "tension": tension,
        **{k: tuple(v) for k, v in ranges.items()},
    }


def _terminated(signum, frame):
    raise KeyboardInterrupt


# --------------------------------------------------------------------------------------------
# The command: python -m master animate (master.cli's table names this module)
# --------------------------------------------------------------------------------------------
def animate_arguments(parser) -> None:
    parser.add_argument("run_dir", help="a run's output folder (runs/<case>)")
    parser.add_argument("--format", choices=("mp4", "gif"),
                        help="default: mp4 where ffmpeg is installed, else gif")  # fmt: skip
    parser.add_argument("--out", help="the film's file (default RUN_DIR/animation.<format>)")
    parser.add_argument(
        "--window", choices=("follow", "line"), default="follow",
        help="follow: the view moves with the pantograph (SS: the domain; LS: --width m "
        "around it); line: everything the run covers (default follow)",
    )  # fmt: skip
    parser.add_argument("--width", type=float, metavar="M",
                        help="with --window follow: M metres around the pantograph (LS default: "
                        "3 spans; SS default: the domain)")  # fmt: skip
    parser.add_argument("--every", type=int, default=1, metavar="K",
                        help="a frame every K-th fields row (default 1)")  # fmt: skip
    parser.add_argument("--from", dest="t_from", type=float, metavar="S", help="first time [s]")
    parser.add_argument("--to", dest="t_to", type=float, metavar="S", help="last time [s]")
    parser.add_argument("--fps", type=int,
                        help="frames a second (default: real time, within 1-30)")  # fmt: skip
    parser.add_argument("--dpi", type=float, default=100.0, help="pixels per inch (default 100)")


def animate_main(args) -> int:
    film = animate(
        Path(args.run_dir),
        fmt=args.format,
        out=None if args.out is None else Path(args.out),
        window=args.window,
        width=args.width,
        every=args.every,
        t0=-math.inf if args.t_from is None else args.t_from,
        t1=math.inf if args.t_to is None else args.t_to,
        fps=args.fps,
        dpi=args.dpi,
    )
    print(
        f"{film.path}: {film.frames} frames (t = {film.t0:.3g}-{film.t1:.3g} s) at "
        f"{film.fps:.3g} fps, {film.bytes / 1e6:.2f} MB, in {film.seconds:.1f} s"
    )
    return 0
