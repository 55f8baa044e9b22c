"""``python -m master accuracy --speeds ... --domains ...``: how long the moving small domain
(SS) stays the unbounded line it models, by the length of its domain.

The SS holds the catenary within its domain only. A wave the pantograph sends forwards moves
ahead of it at c - v, is reflected by the droppers and masts it meets and comes back at
c + v; one sent backwards leaves at c + v and what the droppers and masts behind send back
catches the pantograph up at c - v (moving frame). Either way a wave that turns at a distance
D from the pantograph is back after D / (c - v) + D / (c + v) = 2 c D / (c^2 - v^2): the waves
that turn beyond the domain's clean part (half the domain less its damping layer) are missing
from the SS from that time on, and in the LS they are there. At 300 km/h on the EN 50318
model (c = 122 m/s, v = 83 m/s) that is 3.7 s for the 4 spans that were the default.

The study runs the EN 50318 model (as ``validate`` sets it up: EN pantograph, 120 N, the
pantograph from the middle of a span) for ``t_end`` seconds, the SS on each domain and, as the
reference, an LS long enough that no wave from its held ends reaches the pantograph before
``t_end`` (:func:`unbounded_ls`), both through the in-process cores on the speed's default
grid. It compares the filtered contact force's statistics over consecutive windows of two
spans' travel (the length of the standard's analysis section) from 1 s on: per speed and
domain the largest relative difference (SS - LS) / LS of the standard deviation, the actual
maximum and the actual minimum over those windows, with the time the waves come back from the
domain's ends. ``domains.json``, ``domains.md``.
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from master.files import check_creatable, make_folder, write_json

#: the study's default run length [s]: at 300 km/h four times the EN 50318 analysis section's
#: end, and past the time the waves turning at the ends of a domain of 6 spans come back
DOMAIN_T_END_S = 14.0
#: windows of this many spans' travel, as the standard's analysis section (spans 5 and 6)
WINDOW_SPANS = 2
#: the first window starts here [s]: after the start, where the SS and the LS both begin from
#: their static states
FIRST_WINDOW_S = 1.0
#: the statistics compared
STATISTICS = ("std", "max", "min")


def unbounded_ls(speed_kmh: float, t_end: float):
    """The EN 50318 model as an LS on which the line's held ends stay out of the run: a wave
    sent backwards from the pantograph at the start comes back from the end behind, D behind
    the start, after 2 D / (c - v); one sent forwards comes back from the end ahead, A ahead of
    the start, when it meets the pantograph, after 2 A / (c + v). With c the larger wave speed
    of the two wires and a span to spare both are after ``t_end``. The pantograph starts at
    the middle of a span, as the SS's does."""
    from fmus.catenary import CatenaryParams
    from master.studies.validate import reference_case

    p = CatenaryParams(formulation="LS", speed_kmh=speed_kmh)  # the model's wires
    c, v = max(p.carrier_wire.wave_speed, p.contact_wire.wave_speed), p.speed
    ls = reference_case(speed_kmh, "LS")
    span = float(ls.catenary.get("span", 60.0))
    behind = math.ceil(t_end * (c - v) / 2 / span) + 1  # whole spans behind the start's span
    ahead = math.ceil(t_end * (c + v) / 2 / span) + 1
    ls.catenary["spans"] = behind + 1 + ahead
    ls.catenary["start_position"] = (behind + 0.5) * span
    ls.simulation.t_end = t_end
    ls.simulation.analysis_window = [FIRST_WINDOW_S, t_end]
    ls.name = f"en50318-unbounded-{speed_kmh:g}"
    return ls


def ss_on(speed_kmh: float, spans: int, t_end: float):
    """The EN 50318 model's SS default at ``speed_kmh`` on a domain of ``spans`` spans."""
    from master.studies.validate import reference_case

    ss = reference_case(speed_kmh, "SS")
    ss.catenary["spans"] = spans
    ss.simulation.t_end = t_end
    ss.simulation.analysis_window = [FIRST_WINDOW_S, t_end]
    ss.name = f"en50318-ss-{spans}-{speed_kmh:g}"
    return ss


def clean_half_m(p) -> float:
    """The shorter distance from the pantograph to a damping layer of the SS domain of ``p``
    (to a domain end, without layers) [m]."""
    layer = p.layer_length if p.boundary == "damping-layer" else 0.0
    return min(p.pantograph_position, p.length - p.pantograph_position) - layer


def waves_back_s(p) -> float:
    """When the first waves that turn beyond the clean part of the SS domain of ``p``
    (:func:`clean_half_m`) would be back at the pantograph [s]: 2 c D / (c^2 - v^2) (module
    docstring), c the wire whose waves come back first."""
    d, v = clean_half_m(p), p.speed
    return min(2 * c * d / (c * c - v * v)
               for c in (p.carrier_wire.wave_speed, p.contact_wire.wave_speed))  # fmt: skip


def _windowed(case) -> dict:
    """Run ``case`` through the cores: the statistics per window of WINDOW_SPANS spans'
    travel from FIRST_WINDOW_S on, dx, dt and (SS) the clean half and when its waves are back."""
    from master.studies.cores import core_run, window_statistics

    rows, p = core_run(case)
    width = WINDOW_SPANS * p.span / p.speed
    count = math.floor((case.simulation.t_end - FIRST_WINDOW_S) / width + 1e-9)
    windows = [(FIRST_WINDOW_S + k * width, FIRST_WINDOW_S + (k + 1) * width) for k in range(count)]
    out = {"windows": windows, "stats": [window_statistics(rows, p.dt, w) for w in windows],
           "dx": p.dx, "dt": p.dt}  # fmt: skip
    if p.formulation == "SS":
        out.update(clean_half_m=clean_half_m(p), waves_back_s=waves_back_s(p))
    return out


def domain_study(out: Path, speeds, domains, t_end: float = DOMAIN_T_END_S) -> dict:
    """Each domain's SS against the unbounded LS per speed (module docstring):
    ``domains.json`` (every window's statistics, both formulations) and ``domains.md``."""
    from master.run.plan import check_values_and_times

    check_creatable(out, "output folder")
    cases = {}
    for speed in speeds:  # every case checked before any run, the SS first (its speed limit)
        for n in domains:
            cases[(speed, n)] = ss_on(speed, n, t_end)
        cases[(speed, 0)] = unbounded_ls(speed, t_end)
    for case in cases.values():
        case.simulation.validate()
        check_values_and_times(case.copy())
    keys = list(cases)
    workers = max(1, min(len(keys), os.cpu_count() or 1))
    with ProcessPoolExecutor(max_workers=workers) as pool:
        results = dict(zip(keys, pool.map(_windowed, [cases[k] for k in keys]), strict=True))
    rows = []
    for speed in speeds:
        ref = results[(speed, 0)]
        for n in domains:
            ss = results[(speed, n)]
            windows: list[dict] = []
            for w, s_ss, s_ls in zip(ss["windows"], ss["stats"], ref["stats"], strict=False):
                rel = {f"rel_{k}": (s_ss[k] - s_ls[k]) / abs(s_ls[k]) for k in STATISTICS}
                windows.append({"window": list(w), "ss": s_ss, "ls": s_ls, **rel})
            row = {"speed_kmh": float(speed), "spans": n, "dx": ss["dx"], "dt": ss["dt"],
                   "clean_half_m": ss["clean_half_m"], "waves_back_s": ss["waves_back_s"],
                   "windows": windows}  # fmt: skip
            for k in STATISTICS:
                worst = max(windows, key=lambda r: abs(r[f"rel_{k}"]))  # noqa: B023 (used now)
                row[f"worst_{k}"] = worst[f"rel_{k}"]
                row[f"worst_{k}_n"] = worst["ss"][k] - worst["ls"][k]
                row[f"worst_{k}_at"] = worst["window"][0]
            rows.append(row)
    result = {
        "t_end_s": t_end,
        "window_spans": WINDOW_SPANS,
        "first_window_s": FIRST_WINDOW_S,
        "reference": {f"{s:g}": cases[(s, 0)].catenary for s in speeds},
        "rows": rows,
    }
    make_folder(out)
    write_json(out / "domains.json", result)
    (out / "domains.md").write_text(domain_table(rows) + "\n")
    return result


def domain_table(rows) -> str:
    head = ["km/h", "spans", "dx [m]", "clean half [m]", "waves back after [s]",
            "std: largest difference", "max", "min"]  # fmt: skip
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [f"{r['speed_kmh']:g}", str(r["spans"]), f"{r['dx']:g}",
                 f"{r['clean_half_m']:.0f}", f"{r['waves_back_s']:.1f}"]  # fmt: skip
        for k in STATISTICS:
            cells.append(f"{100 * r[f'worst_{k}']:+.1f} % ({r[f'worst_{k}_n']:+.2f} N, "
                         f"from {r[f'worst_{k}_at']:.2f} s)")  # fmt: skip
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)
