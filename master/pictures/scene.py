"""The catenary of a run as an engineer looks at it: supports, steady arms, droppers and their
tensions, the pantograph heads, and each wire's displacement from rest, in line coordinates.

:class:`Scene` reads the run's catenary from its folder: the geometry record the run wrote
(``catenary_geometry.npz``, :mod:`fmus.catenary.geometry`: nodes, both wires at rest, supports,
droppers, stitch wires), no model built, and the case from ``case.toml``, whose line files must
be those the run read (its ``inputs.json``, :mod:`master.pictures.inputs`). It turns a row of the
run's ``fields.csv`` (both wires' total vertical positions on the nodes, SS: in the moving
frame) into a :class:`View`: the nodes' line positions, the wires' heights and their
displacements from the static equilibrium (the contact wire's uplift), every dropper in view
with its tension (the record's ``droppers_at``: the catenary's own dropper law, from the
wires), the pantographs' positions. :class:`CatenaryFigure` draws views: the catenary as it
hangs (droppers coloured by their tension), the carrier wire's and the contact wire's
displacement in millimetres on their own axes, supports and pantographs marked; ``wires.png``
overlays several times (:func:`plot_wires_png`), ``python -m master animate``
(:mod:`master.pictures.animate`) moves one view through the run.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fmus.catenary import geometry as records
from master.case import Case, load_case
from master.errors import CaseError
from master.files import fields_header, fields_times, iter_fields, read_toml
from master.pictures import inputs
from master.registry import catenary_params, drop_ss_keys

#: the run folder's geometry record of the catenary (written by the run, read by the pictures)
GEOMETRY_FILE = "catenary_geometry.npz"

#: what a process that draws scenes imports (the post-processing's writer, when it starts)
WRITER_MODULES = ("master.pictures.scene", "fmus.catenary.geometry")

#: the least span of a displacement axis [mm]
MIN_MM = 2.0

#: the colour map of the droppers' tension, and that of a slack dropper
TENSION_CMAP = "viridis"
SLACK_COLOR = "tab:red"


@dataclass
class View:
    """One ``fields.csv`` row seen on the line: ``x`` the nodes' line positions [m];
    ``carrier``/``contact`` the wires' heights [m]; ``carrier_dyn``/``uplift`` their
    displacements from the static equilibrium [m]; ``dropper_x`` [m] and ``tension`` [N] of
    every dropper in view (tension <= 0: slack), ``dropper_top`` the height of each one's
    upper end (the carrier wire, or the stitch wire it hangs from) [m]; ``stitch_x``,
    ``stitch`` the stitch wires as one polyline from clamp to clamp (NaN between wires; empty
    without them) [m]; ``pantographs`` each pantograph's line position [m] (the first's
    first)."""

    t: float
    x: np.ndarray
    carrier: np.ndarray
    contact: np.ndarray
    carrier_dyn: np.ndarray
    uplift: np.ndarray
    dropper_x: np.ndarray
    tension: np.ndarray
    dropper_top: np.ndarray
    stitch_x: np.ndarray
    stitch: np.ndarray
    pantographs: np.ndarray

    @property
    def slack(self) -> np.ndarray:
        return self.tension <= 0.0

    def uplift_at(self, x) -> np.ndarray:
        """The contact wire's uplift [m] at line positions ``x`` (linear between nodes)."""
        return np.interp(x, self.x, self.uplift)


class Scene:
    """The static catenary of a run (``model``: its geometry record, ``p``: the case's
    ``CatenaryParams``) and the conversion of ``fields.csv`` rows to :class:`View` s."""

    def __init__(self, case: Case, geometry: records.Geometry):
        """ValueError where ``geometry`` is of another formulation than ``case`` (its
        case.toml changed after the run)."""
        case = case.copy()
        drop_ss_keys(case)
        _, p = catenary_params(case)
        if geometry.formulation != p.formulation:
            raise ValueError(
                f"case.toml gives formulation = {p.formulation!r}, the run's {GEOMETRY_FILE} "
                f"{geometry.formulation!r}: case.toml was changed after the run (its fields.csv "
                "is of the other)"
            )
        self.case = case
        self.p = p
        self.formulation = p.formulation
        self.speed = p.speed
        self.model: Any = geometry
        self.offsets = np.array((0.0, *p.pantograph_offsets))
        self.steady_arms = geometry.steady_arms
        #: each stitch wire's (first node, last node, left clamp, right clamp) [m]
        self.stitches = geometry.stitches

    @classmethod
    def from_run(cls, run_dir: Path) -> Scene:
        """The scene of the run in ``run_dir``: its ``case.toml`` and geometry record, the
        line files case.toml names checked against the run's record of its inputs
        (:func:`master.pictures.inputs.check_line_files`) before they are read. CaseError
        (one line naming the file) where one of them is missing, empty or not what it should
        be, a line file changed since the run, or ``summary.json`` says the run was another
        (formulation, speed: case.toml edited after the run)."""
        run_dir = Path(run_dir)
        fix = "run the case again"
        toml = run_dir / "case.toml"
        data = read_toml(toml, "the run's case")
        if not data:  # load_case would give the defaults
            raise CaseError(f"{toml} is empty (a run writes its effective case there); {fix}")
        path = run_dir / GEOMETRY_FILE
        if not path.is_file():
            raise CaseError(
                f"{path} is missing (the run's catenary at rest, written when it starts); {fix}"
            )
        catenary = data.get("catenary")
        # the line files, before load_case reads them
        inputs.check_line_files(run_dir, catenary if isinstance(catenary, dict) else {})
        case = load_case(toml)
        geometry = records.load(path)
        said = None
        summary = run_dir / "summary.json"
        if summary.is_file():
            try:
                said = json.loads(summary.read_text(encoding="utf-8"))
            except (OSError, ValueError) as err:
                why = err.strerror if isinstance(err, OSError) else f"not JSON ({err})"
                raise CaseError(f"{summary}: {why}; {fix}") from None
            if not isinstance(said, dict):
                raise CaseError(f"{summary} holds no JSON object, not a run's summary; {fix}")
        scene = cls(case, geometry)
        for key, ours in (("formulation", scene.formulation),
                          ("speed_kmh", scene.p.speed_kmh)):  # fmt: skip
            if said is not None and key in said and said[key] != ours:
                raise ValueError(
                    f"case.toml gives {key} = {ours!r}, the run's summary.json "
                    f"{said[key]!r}: case.toml was changed after the run (its fields.csv "
                    "is of the other)"
                )
        return scene

    @property
    def title(self) -> str:
        """``case (SS, 250 km/h)``: what every figure's title starts with."""
        return f"{self.case.name} ({self.formulation}, {self.p.speed_kmh:g} km/h)"

    @property
    def span(self) -> float:
        """The mean span length [m]."""
        s = self.model.supports
        return float(np.mean(np.diff(s))) if s.size > 1 else float(self.model.span)

    def supports(self, lo: float, hi: float) -> np.ndarray:
        """Line positions [m] of the supports in [lo, hi] (the periodic line's are endless)."""
        s = self.model.supports
        if not s.size:
            if not (math.isfinite(lo) and math.isfinite(hi)):
                raise ValueError("the periodic line's supports need a finite range")
            span = self.model.span
            s = np.arange(math.floor(lo / span), math.ceil(hi / span) + 1) * span
        return s[(s >= lo) & (s <= hi)]

    def view(self, t: float, pantograph_x: float, carrier, contact, stitch=None) -> View:
        """The :class:`View` of a ``fields.csv`` row (time [s], pantograph 1's line position
        [m], both wires' heights on the nodes [m], the stitch-wire nodes' heights [m]; None or
        empty: at rest). ValueError where the row does not belong to this case (its node
        count, or SS: its pantograph position)."""
        m = self.model
        carrier = np.asarray(carrier, dtype=float)
        contact = np.asarray(contact, dtype=float)
        if carrier.size != m.N or contact.size != m.N:
            raise ValueError(
                f"the fields row at t = {t:g} s has {carrier.size} nodes a wire, the case's "
                f"catenary {m.N}: fields.csv and case.toml are of different runs"
            )
        j = int(round(t / m.dt))
        s = m.offset(j)
        if self.formulation == "SS":
            if abs(m.xp + s - pantograph_x) > 0.5 * m.dx:
                raise ValueError(
                    f"the fields row at t = {t:g} s has the pantograph at x = {pantograph_x:.3f}"
                    f" m, the case's catenary at {m.xp + s:.3f} m: fields.csv and case.toml are"
                    " of different runs"
                )
        elif not -0.5 * m.dx <= pantograph_x <= float(m.x[-1]) + 0.5 * m.dx:
            raise ValueError(
                f"the fields row at t = {t:g} s has the pantograph at x = {pantograph_x:.3f}"
                f" m, off the case's line (0-{float(m.x[-1]):g} m): fields.csv and "
                "case.toml are of different runs"
            )
        w0c, w0w = m.static(j)
        if self.stitches and (stitch is None or np.size(stitch) == 0):
            stitch = None
        xd, tension = m.droppers_at(j, carrier, contact, stitch)
        x = m.x + s
        xd = np.asarray(xd) + s
        top = np.interp(xd, x, carrier)
        sx, sz = m.stitch_polyline(x, carrier, stitch)
        if sx.size:  # droppers between a stitch wire's clamps hang from it
            on = np.zeros(xd.size, dtype=bool)
            for _, _, xl, xr in self.stitches:
                on |= (xd > xl) & (xd < xr)
            ok = ~np.isnan(sz)
            top[on] = np.interp(xd[on], sx[ok], sz[ok])
        return View(
            t=float(t),
            x=x,
            carrier=carrier,
            contact=contact,
            carrier_dyn=carrier - w0c,
            uplift=contact - w0w,
            dropper_x=xd,
            tension=np.asarray(tension, dtype=float),
            dropper_top=top,
            stitch_x=sx,
            stitch=sz,
            pantographs=pantograph_x + self.offsets,
        )

    def views(self, fields: Path, every: int = 1, t0: float = -math.inf, t1: float = math.inf):
        """:meth:`view` of every ``every``-th row of ``fields`` in [t0, t1], one at a time."""
        x, sx = fields_header(fields)
        m = self.model
        if x.size != m.N or np.max(np.abs(x - m.x)) > 1e-6 * max(float(m.x[-1]), 1.0):
            raise ValueError(
                f"{fields} has {x.size} nodes a wire from {x[0]:g} to {x[-1]:g} m, the case's "
                f"catenary {m.N} from 0 to {float(m.x[-1]):g} m: fields.csv and case.toml are "
                "of different runs"
            )
        for t, xp, wc, ww, wz in iter_fields(fields, every, t0, t1):
            yield self.view(t, xp, wc, ww, wz if sx.size else None)

    def static_tension_max(self) -> float:
        """The largest static dropper tension [N] (the colour scale's reference)."""
        return self.model.static_tension_max()


def passing_frequencies(p) -> dict[str, float]:
    """The frequencies a pantograph at ``p``'s speed v excites on its line [Hz]: ``span`` v /
    (mean span length) and ``dropper`` v x (droppers per metre of line), i.e. droppers per
    span x the span-passing frequency (a line of unequal spans: over the whole line)."""
    line = p.line
    if line is not None and line.spans:
        length = float(sum(s.length for s in line.spans))
        spans = len(line.spans)
        droppers = sum(len(s.droppers) for s in line.spans)
    else:
        length, spans, droppers = float(p.span), 1, len(p.dropper_positions)
    out = {"span": p.speed * spans / length}
    if droppers:
        out["dropper"] = p.speed * droppers / length
    return out


def pick_times(t_snapshot: float, interval: float, span_time: float, count: int = 4) -> list[float]:
    """The times wires.png overlays: ``t_snapshot`` and up to ``count - 1`` earlier ones a
    quarter of ``span_time`` (the time to pass a span) apart, on the fields' ``interval``, not
    before 0."""
    step = max(interval, round(0.25 * span_time / interval) * interval) if interval > 0 else 0.0
    times = [t_snapshot - k * step for k in range(count)] if step > 0 else [t_snapshot]
    return sorted(t for t in times if t >= 0.0)


class CatenaryFigure:
    """The catenary drawn on three axes sharing the line coordinate: as it hangs (both wires'
    heights [m], droppers as segments coloured by their tension, slack ones dotted red,
    supports dashed, pantograph heads as triangles, steady arms as squares), the carrier
    wire's displacement from rest [mm], the contact wire's uplift [mm]; with ``trace = (t,
    [(label, force), ...], window)`` a fourth axes below: the contact force over time [N]
    with a cursor at the view's time and the analysis window shaded.

    :meth:`set_view` puts a view on it (again and again: an animation), :meth:`overlay` adds
    one view's displacement curves in a colour of its own (several times on one figure)."""

    def __init__(self, scene: Scene, tension_max: float, trace=None, figsize=(10.0, 7.5)):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.collections import LineCollection
        from matplotlib.colors import Normalize
        from matplotlib.figure import Figure

        self.scene = scene
        fig = Figure(figsize=figsize)
        FigureCanvasAgg(fig)
        # a fixed layout in inches (no layout engine: it would measure every frame's text):
        # the three wire axes in one block, the force trace below it, the colour bar beside
        # the block, the legend under everything
        w, h = figsize
        outer = fig.add_gridspec(
            2 if trace is not None else 1, 1, height_ratios=[3.7, 1.1][: 1 + (trace is not None)],
            left=1.0 / w, right=1.0 - 1.05 / w, top=1.0 - 0.4 / h, bottom=0.95 / h, hspace=0.3,
        )  # fmt: skip
        wires = outer[0].subgridspec(3, 1, height_ratios=[1.4, 1.0, 1.3], hspace=0.1)
        cat = fig.add_subplot(wires[0])
        car = fig.add_subplot(wires[1], sharex=cat)
        con = fig.add_subplot(wires[2], sharex=cat)
        axes = [cat, car, con] + ([fig.add_subplot(outer[1])] if trace is not None else [])
        self.fig, self.axes = fig, axes
        self.norm = Normalize(0.0, max(tension_max, 1.0))
        kw: dict[str, Any] = {"cmap": TENSION_CMAP, "norm": self.norm}
        (self._carrier,) = cat.plot([], [], color="tab:blue", lw=1.3, label="carrier wire")
        (self._contact,) = cat.plot([], [], color="tab:red", lw=1.3, label="contact wire")
        (self._stitch,) = cat.plot([], [], color="tab:green", lw=1.2,
                                   label="stitch wires" if scene.stitches else None)  # fmt: skip
        self._droppers = LineCollection([], lw=1.6, **kw)
        self._slack = LineCollection([], lw=1.6, colors=SLACK_COLOR, linestyles="dotted")
        cat.add_collection(self._droppers)
        cat.add_collection(self._slack)
        self._slack.set_label("slack dropper")
        head: dict[str, Any] = {"marker": "^", "ls": "none", "ms": 9, "color": "k", "zorder": 4}
        (self._heads,) = cat.plot([], [], label="pantograph head", **head)
        arm: dict[str, Any] = {
            "marker": "s",
            "ls": "none",
            "ms": 7,
            "mfc": "none",
            "color": "tab:purple",
        }
        (self._arms,) = cat.plot(
            [], [], label="steady arms" if scene.steady_arms.size else None, **arm
        )
        (self._car,) = car.plot([], [], color="tab:blue", lw=1.3)
        (self._con,) = con.plot([], [], color="tab:red", lw=1.3)
        self._con_droppers = con.scatter(
            np.zeros(0), np.zeros(0), c=np.zeros(0), s=16, zorder=3, **kw
        )
        (self._con_slack,) = con.plot([], [], "x", color=SLACK_COLOR, ms=6, mew=1.5)
        (self._con_heads,) = con.plot([], [], **head)
        (self._con_arms,) = con.plot([], [], **arm)
        for ax in (car, con):
            ax.axhline(0.0, color="0.3", lw=0.7)
            ax.ticklabel_format(axis="y", useOffset=False)
        # one colour bar beside all three wire axes, so that they keep one width (one x)
        top, bottom = wires[0].get_position(fig), wires[2].get_position(fig)
        cax = fig.add_axes((1.0 - 0.95 / w, bottom.y0, 0.12 / w, top.y1 - bottom.y0))
        cbar = fig.colorbar(self._droppers, cax=cax)
        cbar.set_label("dropper tension [N]")
        cat.set_ylabel("height [m]")
        car.set_ylabel("carrier wire\ndisplacement [mm]")
        con.set_ylabel("contact-wire\nuplift [mm]")
        con.set_xlabel("position along the line x [m]")
        for ax in (cat, car):
            ax.tick_params(labelbottom=False)
        self._cursor = None
        if trace is not None:
            ft = axes[3]
            t, curves, window = trace
            for i, (label, force) in enumerate(curves):
                style: dict[str, Any] = (
                    {"lw": 0.6, "color": "0.55"} if i == 0 else {"lw": 1.4, "color": f"C{i - 1}"}
                )
                ft.plot(t, force, label=label, **style)
            if window is not None:
                ft.axvspan(
                    window[0], window[1], color="tab:orange", alpha=0.12, label="analysis window"
                )
            ft.axhline(0.0, color="k", lw=0.7)
            self._cursor = ft.axvline(0.0, color="k", lw=1.0)
            ft.set_xlim(float(t[0]), float(t[-1]))
            ft.set_xlabel("time t [s]")
            ft.set_ylabel("contact force F [N]")
            ft.legend(loc="upper right", fontsize="x-small", ncols=3)
        for ax in axes:
            ax.grid(True, alpha=0.35)
        self._support_lines: list = []

    def legend(self) -> None:
        """The catenary axes' legend, below the figure (it would hide wires inside)."""
        self.fig.legend(*self.axes[0].get_legend_handles_labels(), loc="lower center",
                        ncols=7, fontsize="small", frameon=False)  # fmt: skip

    def draw_supports(self, lo: float, hi: float) -> None:
        """Dashed vertical lines at the supports in [lo, hi] on the wire axes."""
        for k, xs in enumerate(self.scene.supports(lo, hi)):
            for ax in self.axes[:3]:
                ax.axvline(xs, color="0.45", lw=0.8, ls="--", zorder=0,
                           label="supports" if k == 0 and ax is self.axes[0] else None)  # fmt: skip

    def set_view(self, view: View, curves: bool = True) -> None:
        """The view on the catenary axes (and its displacement curves where ``curves``), the
        cursor on the force trace at its time."""
        x = view.x
        xd, ten = view.dropper_x, view.tension
        top = view.dropper_top
        bottom = np.interp(xd, x, view.contact)
        segs = np.stack([np.column_stack([xd, top]), np.column_stack([xd, bottom])], axis=1)
        slack = view.slack
        self._carrier.set_data(x, view.carrier)
        self._contact.set_data(x, view.contact)
        self._stitch.set_data(view.stitch_x, view.stitch)
        self._droppers.set_segments(list(segs[~slack]))
        self._droppers.set_array(ten[~slack])
        self._slack.set_segments(list(segs[slack]))
        heads = view.pantographs[(view.pantographs >= x[0]) & (view.pantographs <= x[-1])]
        self._heads.set_data(heads, np.interp(heads, x, view.contact))
        arms = self.scene.steady_arms
        arms = arms[(arms >= x[0]) & (arms <= x[-1])]
        self._arms.set_data(arms, np.interp(arms, x, view.contact))
        up = 1e3 * np.interp(xd, x, view.uplift)
        self._con_droppers.set_offsets(np.column_stack([xd[~slack], up[~slack]]))
        self._con_droppers.set_array(ten[~slack])
        self._con_slack.set_data(xd[slack], up[slack])
        self._con_heads.set_data(heads, 1e3 * view.uplift_at(heads))
        self._con_arms.set_data(arms, 1e3 * view.uplift_at(arms))
        if curves:
            self._car.set_data(x, 1e3 * view.carrier_dyn)
            self._con.set_data(x, 1e3 * view.uplift)
        if self._cursor is not None:
            self._cursor.set_xdata([view.t, view.t])

    def autoscale(self) -> None:
        """The wire axes' y limits to what they show now (set_data does not update them),
        spanning at least MIN_MM on the displacement axes (wires at rest are not read as
        millimetres of uplift)."""
        for ax, least in zip(self.axes[:3], (0.05, MIN_MM, MIN_MM), strict=True):
            ax.relim()
            ax.autoscale_view(scalex=False)
            ax.set_ylim(*self.limits(*ax.get_ylim(), least))

    @staticmethod
    def limits(lo: float, hi: float, least: float) -> tuple[float, float]:
        """y limits around [lo, hi] with 8 % room, spanning at least ``least``."""
        pad = 0.08 * (hi - lo)
        lo, hi = lo - pad, hi + pad
        if hi - lo < least:
            mid = 0.5 * (lo + hi)
            lo, hi = mid - 0.5 * least, mid + 0.5 * least
        return lo, hi

    def overlay(self, view: View, color, label: str) -> None:
        """One view's carrier displacement and uplift [mm] in ``color``, its pantographs
        marked on the uplift."""
        car, con = self.axes[1], self.axes[2]
        car.plot(view.x, 1e3 * view.carrier_dyn, color=color, lw=1.2)
        con.plot(view.x, 1e3 * view.uplift, color=color, lw=1.3, label=label)
        heads = view.pantographs[(view.pantographs >= view.x[0]) & (view.pantographs <= view.x[-1])]
        con.plot(heads, 1e3 * view.uplift_at(heads), "^", color=color, ms=8, mec="k", zorder=4)


def plot_wires_png(out: str, fields: str, snapshot_time: float) -> Path | None:
    """``wires.png`` of the run in ``out`` (its ``case.toml`` and ``fields``): the catenary at
    the fields row nearest ``snapshot_time``, the carrier wire's displacement and the contact
    wire's uplift of that row and up to three earlier ones a quarter of a span's passing time
    apart (:func:`pick_times`), overlaid. None where the fields file has no row."""
    from master.post import plots

    scene = Scene.from_run(Path(out))
    sim = scene.case.simulation
    span_time = scene.span / scene.speed if scene.speed > 0 else 0.0
    times = fields_times(Path(fields))
    if times.size == 0:
        return None
    last_row = float(times[-1])
    # a snapshot_time after the last row: the last row, and the earlier ones before it
    wanted = pick_times(min(snapshot_time, last_row), sim.fields_interval, span_time)
    views = _nearest_views(scene, Path(fields), wanted)
    last = views[-1]
    tension = max(float(np.max(v.tension, initial=0.0)) for v in views)
    fig = CatenaryFigure(scene, max(tension, scene.static_tension_max()), figsize=(10.0, 7.0))
    fig.set_view(last, curves=False)
    colours = plots.time_colours(len(views))
    for v, c in zip(views, colours, strict=True):
        fig.overlay(v, c, f"t = {v.t:.2f} s")
    lo = min(float(v.x[0]) for v in views)
    hi = max(float(v.x[-1]) for v in views)
    if scene.formulation == "LS":  # the stretch around the pantographs, not the whole line
        heads = np.concatenate([v.pantographs for v in views])
        lo = max(lo, float(heads.min()) - 1.5 * scene.span)
        hi = min(hi, float(heads.max()) + 1.5 * scene.span)
    fig.draw_supports(lo, hi)
    fig.autoscale()
    cat = fig.axes[0]
    cat.set_xlim(lo, hi)
    where = f"pantograph at x = {last.pantographs[0]:.1f} m"
    cat.set_title(f"{scene.title}: wires at t = {last.t:.2f} s ({where})")
    fig.legend()
    con = fig.axes[2]
    y0, y1 = con.get_ylim()
    con.set_ylim(y0, y1 + 0.25 * (y1 - y0))  # room for the times' legend above the curves
    con.legend(loc="upper left", fontsize="x-small", ncols=len(views))
    return plots.save(fig.fig, fig.axes, Path(out) / "wires.png", legend=None, layout=False)


def _nearest_views(scene: Scene, fields: Path, times: list[float]) -> list[View]:
    """The views of the fields rows nearest each of ``times`` (increasing), read once."""
    best: list = [None] * len(times)
    for row in iter_fields(fields):
        t = row[0]
        for i, want in enumerate(times):
            if best[i] is None or abs(t - want) < abs(best[i][0] - want):
                best[i] = row
        if t > times[-1] + 1e-9 and all(b is not None for b in best):
            break
    rows = {b[0]: b for b in best if b is not None}  # one view per row
    return [scene.view(*rows[t]) for t in sorted(rows)]
