"""``python -m master convergence CASE``: a case's discretisation error, measured.

The case runs on ``levels`` grids refined together, dx / 2^k and dt / 2^k (k = 0 .. levels-1:
the Courant number v dt / dx and the wave Courant numbers c dt / dx stay as they are; where
that dt exceeds 0.9 of the stability bound, which the bending term makes fall as dx^2 on
fine grids, it is halved again until it does not), and
once more with dt / 2 alone on the case's dx (how much of the error is the time step's). For
every statistic the run reports (the filtered contact force's mean, standard deviation,
statistical and actual maximum and minimum, contact loss, the uplift at the support) it gives:

- the value per level;
- the observed order p = log2(|f_{k-2} - f_{k-1}| / |f_{k-1} - f_k|) from the three finest
  levels, where the two differences have one sign and shrink (monotone convergence;
  otherwise the values oscillate or drift, p is not defined and the statistic is marked as
  not in the asymptotic range);
- the Richardson-extrapolated value f_inf = f_k + (f_k - f_{k-1}) / (2^p - 1);
- the estimated error of the case's own grid (level c, 0 unless the levels start ``coarser``),
  |f_c - f_inf|, and of the finest, the grid convergence index 1.25 |f_k - f_{k-1}| / (2^p - 1)
  (Roache's safety factor 1.25 for three grids). Where p is not defined, the error of level c
  is bounded by the spread to the finer levels max_{j>c} |f_c - f_j| (no extrapolation), and
  the finest's by |f_k - f_{k-1}|. Where halving dt alone moves the value by more than that
  estimate (the space and time errors of the levels cancel in part), the error of the case's
  grid is that move instead ("(dt)" in the table, ``dt_dominated`` in the JSON).

``p`` is clipped to [0.5, 4] for the extrapolation (an order outside it says the levels are
not in the asymptotic range, and the extrapolation would amplify noise); the order itself is
reported as observed. The runs are ordinary runs (``runs/convergence-<case>/<level>/``):
every one can be looked at; a level whose run fails (an unstable grid) is reported as failed,
and no estimate is made from it.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from master.case import Case
from master.errors import CaseError, CoSimError
from master.files import check_creatable, make_folder, write_json
from master.run import run_case

#: the statistics studied: (key in the result, label, unit, how to read it from a summary)
STATISTICS: tuple[tuple[str, str, str, Any], ...] = (
    ("mean", "mean contact force", "N", lambda s: s["contact_force"]["mean"]),
    ("std", "standard deviation", "N", lambda s: s["contact_force"]["std"]),
    ("stat_max", "statistical maximum", "N", lambda s: s["contact_force"]["stat_max"]),
    ("stat_min", "statistical minimum", "N", lambda s: s["contact_force"]["stat_min"]),
    ("max", "actual maximum", "N", lambda s: s["contact_force"]["max"]),
    ("min", "actual minimum", "N", lambda s: s["contact_force"]["min"]),
    ("loss_percent", "contact loss", "%", lambda s: s["contact_force"]["loss_percent"]),
    ("uplift_mm", "uplift at the support", "mm", lambda s: s["uplift_at_support_max_mm"]),
)

#: the range of the observed order used to extrapolate
ORDER_RANGE = (0.5, 4.0)
#: Roache's safety factor of the grid convergence index (three grids)
SAFETY = 1.25


def estimate(values: list[float], ratio: float = 2.0, at: int = 0) -> dict:
    """The observed order, the extrapolated value and the error estimates of a sequence of
    values on grids refined by ``ratio`` each (coarsest first, at least three); ``error_default``
    is the error of level ``at`` (the case's own grid)."""
    if len(values) < 3:
        raise ValueError("three or more levels are needed for an order")
    if not 0 <= at < len(values):
        raise ValueError(f"at = {at} is not a level of {len(values)}")
    f0, (a, b, c) = values[at], values[-3:]
    d1, d2 = b - a, c - b
    res: dict[str, Any] = {"values": list(values)}
    if d2 == 0.0 and d1 == 0.0:  # converged to round-off (e.g. a contact loss of 0)
        res.update(order=None, monotone=True, extrapolated=c, error_default=abs(f0 - c),
                   error_finest=0.0)  # fmt: skip
        return res
    monotone = d1 * d2 > 0.0 and abs(d2) < abs(d1)
    if monotone:
        p = math.log(abs(d1 / d2)) / math.log(ratio)
        q = min(max(p, ORDER_RANGE[0]), ORDER_RANGE[1])
        ext = c + d2 / (ratio**q - 1.0)
        res.update(order=p, monotone=True, extrapolated=ext, error_default=abs(f0 - ext),
                   error_finest=SAFETY * abs(d2) / (ratio**q - 1.0))  # fmt: skip
    else:
        finer = values[at + 1 :] or values[at - 1 : at]  # the finest: its coarser neighbour
        res.update(order=None, monotone=False, extrapolated=None,
                   error_default=max(abs(f0 - v) for v in finer),
                   error_finest=abs(d2))  # fmt: skip
    return res


def _level_case(eff: Case, dx: float, dt: float, step_factor: float, name: str) -> Case:
    """``eff`` on the grid (dx, dt), its communication step scaled with dt; without the run's
    figures (the study draws its own, and a level's figures cost more than its run)."""
    case = eff.copy(name=name)
    case.simulation.plots = False
    case.catenary["dx"] = dx
    case.catenary["dt"] = dt
    if case.simulation.step:
        case.simulation.step = case.simulation.step * step_factor
    return case


def within_bound(params, dx: float, dt: float) -> float:
    """dt, halved until it is within GRID_DT_MARGIN of the stability bound at dx: on fine
    grids the bending term's bound (dt ~ dx^2) falls below the Courant-scaled dt."""
    from fmus.catenary.bounds import dt_limits
    from fmus.catenary.params import GRID_DT_MARGIN

    bound = min(dt_limits(params.with_changes(dx=dx, dt=dt)).values())
    while dt > GRID_DT_MARGIN * bound:
        dt /= 2
    return dt


def convergence(
    eff: Case, out: Path, levels: int = 3, quiet: bool = False, coarser: int = 0
) -> dict:
    """Run ``eff`` on ``levels`` refined grids and dt / 2 alone; write ``convergence.json``,
    ``convergence.md`` and a figure per statistic into ``out``; return the result.
    ``coarser``: the levels start that many times 2 coarser than the case's grid, which is
    then level ``coarser`` (its error estimated from the levels on both sides; a fine default
    grid's error for the cost of one level finer, not two)."""
    check_creatable(out, "output folder")  # refused before any work; made at the first write
    from master.registry import catenary_values

    if not 3 <= levels <= 5:
        raise CaseError(f"--levels = {levels} must be 3, 4 or 5 (three grids give an order)")
    if not 0 <= coarser <= levels - 2:
        raise CaseError(
            f"--coarser = {coarser} must be 0 to levels - 2 = {levels - 2} (one level finer "
            "than the case's grid at least)"
        )
    params = catenary_values(eff)[1]
    dx0, dt0 = params.dx, params.dt
    n_span = params.span / dx0
    fine = levels - 1 - coarser
    if abs(n_span * 2**fine - round(n_span * 2**fine)) > 1e-6:
        raise CaseError(f"catenary.dx = {dx0:g} m halved {fine} times must divide the span")
    n_coarse = n_span / 2**coarser
    if abs(n_coarse - round(n_coarse)) > 1e-6 or round(n_coarse) < 4:
        raise CaseError(
            f"catenary.dx = {dx0:g} m doubled {coarser} times does not divide the span "
            f"{params.span:g} m; give a smaller --coarser"
        )
    runs = []
    for k in range(levels):
        f = 2.0 ** (coarser - k)
        dx, dt = dx0 * f, within_bound(params, dx0 * f, dt0 * f)
        runs.append((f"dx{dx:g}-dt{dt:g}", dx, dt, dt / dt0))
    runs.append((f"dx{dx0:g}-dt{dt0 / 2:g}", dx0, dt0 / 2, 0.5))
    summaries: dict[str, dict | None] = {}
    failed = {}
    for label, dx, dt, f in runs:
        case = _level_case(eff, dx, dt, f, f"{eff.name}-{label}")
        try:
            # in this process: short runs one after another, whose post-processing workers
            # would each import scipy and matplotlib again
            summaries[label] = run_case(
                case, out / label, quiet=quiet, force=True, post_workers=False
            )
        except CoSimError as err:  # a level that fails is a result too: no estimate from it
            summaries[label], failed[label] = None, str(err)
    labels = [r[0] for r in runs]
    grid, dt_only = labels[:levels], labels[levels]
    result: dict[str, Any] = {
        "case": eff.name,
        "formulation": params.formulation,
        "speed_kmh": params.speed_kmh,
        "levels": [
            {"label": lb, "dx": r[1], "dt": r[2]} for lb, r in zip(labels, runs, strict=True)
        ],
        "case_level": coarser,
        "failed": failed,
        "statistics": {},
    }

    def value(lb: str, read) -> float | None:
        summary = summaries[lb]
        return None if summary is None else float(read(summary))

    for key, label, unit, read in STATISTICS:
        values = [value(lb, read) for lb in grid]
        if None in values:
            est: dict[str, Any] = {"values": values, "order": None, "monotone": False,
                                   "extrapolated": None, "error_default": None,
                                   "error_finest": None}  # fmt: skip
        else:
            est = estimate([float(v) for v in values if v is not None], at=coarser)
        est["dt_half_alone"] = value(dt_only, read)
        own = values[coarser]
        est["dt_dominated"] = False
        if est["error_default"] is not None and est["dt_half_alone"] is not None:
            # halving dt alone moves the value by more than the levels say: the levels'
            # space and time errors cancel in part, and the case's grid is as good as the
            # time step's own effect, not the levels' spread
            assert own is not None
            dt_move = abs(est["dt_half_alone"] - own)
            if dt_move > est["error_default"]:
                est["error_default"], est["dt_dominated"] = dt_move, True
        est["label"], est["unit"] = label, unit
        result["statistics"][key] = est
    make_folder(out)
    write_json(out / "convergence.json", result)
    (out / "convergence.md").write_text(format_table(result) + "\n")
    _plots(result, out)
    return result


def format_table(result: dict) -> str:
    """The convergence table (markdown): values per level, order, extrapolated value, the
    error of the case's grid, dt / 2 alone."""
    levels = result["levels"]
    grid = levels[:-1]
    own = grid[result.get("case_level", 0)]
    head = [
        "statistic",
        *[f"dx {lv['dx']:g}, dt {lv['dt']:g}" for lv in grid],
        "order",
        "extrapolated",
        f"error at dx {own['dx']:g}",
        f"dt {levels[-1]['dt']:g} alone",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for est in result["statistics"].values():
        unit = est["unit"]
        p = est["order"]
        ext = est["extrapolated"]
        err = est["error_default"]
        how = " (dt)" if est.get("dt_dominated") else "" if est["monotone"] else " (spread)"
        cells = [f"{est['label']} [{unit}]", *[_num(v) for v in est["values"]],
                 "—" if p is None else f"{p:.2f}",
                 "—" if ext is None else f"{ext:.4g}",
                 "—" if err is None else f"{err:.3g}" + how,
                 _num(est["dt_half_alone"])]  # fmt: skip
        lines.append("| " + " | ".join(cells) + " |")
    for label, why in result["failed"].items():
        lines.append(f"\n{label} failed: {why}")
    return "\n".join(lines)


def _num(v: float | None) -> str:
    return "failed" if v is None else f"{v:.4g}"


def _plots(result: dict, out: Path) -> None:
    from master.post.plots import new_axes, save

    grid = result["levels"][:-1]
    h = [lv["dx"] for lv in grid]
    for key, est in result["statistics"].items():
        if None in est["values"]:
            continue
        fig, ax = new_axes()
        ax.plot(h, est["values"], "o-", label=f"dx, dt refined together ({result['case']})")
        if est["dt_half_alone"] is not None:
            own = grid[result.get("case_level", 0)]["dx"]
            ax.plot([own], [est["dt_half_alone"]], "s", label="dt / 2 alone")
        if est["extrapolated"] is not None:
            order = "converged" if est["order"] is None else f"order {est['order']:.2f}"
            ax.axhline(est["extrapolated"], ls="--", color="k", lw=0.8,
                       label=f"extrapolated ({order})")  # fmt: skip
        ax.set_xscale("log", base=2)
        ax.set_xlabel("dx [m] (dt scaled with it)")
        ax.set_ylabel(f"{est['label']} [{est['unit']}]")
        save(fig, ax, out / f"convergence_{key}.png")


# --------------------------------------------------------------------------------------------
# The command: python -m master convergence (master.cli's table names this module)
# --------------------------------------------------------------------------------------------
def convergence_arguments(parser) -> None:
    parser.add_argument("case", help="built-in case name or a .toml case file")
    parser.add_argument("--levels", type=int, default=3, help="grids refined together (3-5)")
    parser.add_argument(
        "--coarser",
        type=int,
        default=0,
        metavar="K",
        help="start the levels K times 2 coarser than the case's grid (default 0: the case's "
        "grid is the coarsest); its error is then estimated from levels on both sides",
    )
    parser.add_argument("--out", help="output folder (default runs/convergence-<case>)")
    parser.add_argument("--set", action="append", metavar="KEY=VALUE")


def convergence_main(args) -> int:
    from master.case import load_case

    eff = load_case(args.case, args.set or [])
    out = Path(args.out) if args.out else Path("runs") / f"convergence-{eff.name}"
    res = convergence(eff, out, levels=args.levels, coarser=args.coarser)
    print(format_table(res))
    print(f"results in {out}/convergence.json")
    return 0
