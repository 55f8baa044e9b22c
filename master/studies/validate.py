"""``python -m master validate en50318``: the EN 50318:2002 reference model at 250 and 300 km/h,
in LS and SS, against the standard's acceptance ranges (``master.post.EN50318_RANGES``).

The reference model, as chosen here (docs/validation.md; the standard's Annex A input data were
not available): the thesis's catenary (Tables 4.1-4.2), the EN 50318 two-mass pantograph
reading (``parameter_set = "en50318"``) with F0 = 120 N + (m1 + m2) g, i.e. a static contact
force of exactly 120 N; LS: a line of 10 spans, the pantograph from the middle of span 1 to the
middle of span 10; the statistics over the analysis section of the two central spans (5 and 6,
x = 240-360 m), away from the line's ends and the start transient; SS: the default moving
domain (four spans, damping layers) with the pantograph at the same position relative to the
masts, the same time window. Contact force filtered at 20 Hz (zero phase); contact loss from
the raw force; uplift: maximum contact-wire uplift at the support nearest to the pantograph
while it is in the analysis section.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from master import post
from master.case import Case, load_case
from master.errors import CaseError
from master.files import check_creatable, make_folder, write_json
from master.post.stats import EN50318Quantity
from master.run import run_case

SPEEDS = (250.0, 300.0)
QUANTITY_LABELS = {
    "mean": "mean contact force Fm [N]",
    "std": "standard deviation [N]",
    "stat_max": "statistical maximum Fm + 3 sigma [N]",
    "stat_min": "statistical minimum Fm - 3 sigma [N]",
    "max": "actual maximum [N]",
    "min": "actual minimum [N]",
    "uplift_mm": "maximum uplift at support [mm]",
    "loss_percent": "loss of contact [%]",
}


def reference_case(
    speed_kmh: float,
    formulation: str,
    spans: int = 10,
    analysis_spans=(5, 6),
    overrides: list[str] | None = None,
) -> Case:
    """The effective case of the reference model at one speed and formulation."""
    if not speed_kmh > 0:  # the pantograph must cross the analysis section
        raise CaseError(f"speed_kmh = {speed_kmh:g} km/h must be > 0 for the reference model")
    eff = load_case("en50318", overrides)
    span = float(eff.catenary.get("span", 60.0))
    v = speed_kmh / 3.6
    start = 0.5 * span
    t_end = ((spans - 0.5) * span - start) / v
    t0 = ((analysis_spans[0] - 1) * span - start) / v
    t1 = (analysis_spans[1] * span - start) / v
    eff.simulation.t_end = round(t_end, 6)
    eff.simulation.analysis_window = [round(t0, 6), round(t1, 6)]
    cat = eff.catenary
    cat["speed_kmh"] = speed_kmh
    cat["formulation"] = formulation
    if formulation == "LS":
        cat["spans"] = spans
        cat["start_position"] = start
    else:
        cat.pop("spans", None)
        # the SS default: the pantograph half a node off the middle of its domain, at the
        # middle of a span (the phase of the LS's start)
        cat.pop("pantograph_position", None)
        cat.pop("start_position", None)
    eff.name = f"en50318-{formulation}-{speed_kmh:g}"
    return eff


def validate_en50318(
    out: Path,
    speeds=SPEEDS,
    formulations=("LS", "SS"),
    overrides: list[str] | None = None,
    quiet: bool = False,
    spans: int = 10,
    error_bars: bool = False,
) -> dict:
    """Run the reference model and assess it; writes ``en50318.json`` into ``out``.

    ``spans``: length of the LS line (10 for the standard's model; fewer only to test the
    tool); the analysis section is always its two central spans. ``error_bars``: each
    quantity also gets its estimated discretisation error (``error``), from
    :func:`master.studies.convergence.convergence` of the same case (three grids, the case's
    own in the middle: dx * 2, dx, dx / 2, into ``out/convergence-<form>-<speed>``): the
    Richardson estimate of the case's grid where the levels converge monotonically, else its
    spread to the finer level."""
    check_creatable(out, "output folder")  # refused before any work; made at the first write
    if spans < 4 or spans % 2:
        raise CaseError(f"spans = {spans} must be even and >= 4 (two central spans analysed)")
    central = (spans // 2, spans // 2 + 1)
    span = 60.0
    result: dict[str, Any] = {
        "standard": "EN 50318:2002 reference model (as circulated; see docs/validation.md)",
        "spans": spans,
        "analysis_section": f"spans {central[0]} and {central[1]} of {spans} "
        f"(x = {(central[0] - 1) * span:g}-{central[1] * span:g} m)",
    }
    for speed in speeds:
        key = f"{speed:g}"
        result[key] = {}
        for form in formulations:
            eff = reference_case(
                speed, form, spans=spans, analysis_spans=central, overrides=overrides
            )
            # post-processed in this process, as the study's other runs (compare.py)
            summary = run_case(eff, out / f"{form}-{key}", quiet=quiet, post_workers=False)
            stats = summary["contact_force"]
            assessment = post.en50318_assess(stats, summary["uplift_at_support_max_mm"], speed)
            result[key][form] = {
                q: {"value": a["value"], "range": list(a["range"]), "pass": a["pass"]}
                for q, a in assessment.items()
            }
            if error_bars:
                from master.studies.convergence import convergence

                conv = convergence(eff, out / f"convergence-{form}-{key}", quiet=quiet, coarser=1)
                for q, entry in result[key][form].items():
                    est = conv["statistics"].get(q)
                    if est is not None and est["error_default"] is not None:
                        entry["error"] = est["error_default"]
                        entry["error_monotone"] = est["monotone"]
                        entry["error_dt"] = est["dt_dominated"]
            result[key][form]["_run"] = {
                "analysis_window_s": summary["analysis_window_s"],
                "wall_time_s": summary["wall_time_s"],
            }
            if form == "SS":  # outside the SS's validated envelope: the table says so
                from fmus.catenary.params import envelope_warning
                from master.registry import catenary_values

                warning = envelope_warning(catenary_values(eff)[1])
                if warning:
                    result[key][form]["_run"]["envelope_warning"] = warning
    result["all_ls_pass"] = all(
        q["pass"]
        for k in result
        if k in {f"{s:g}" for s in speeds}
        for name, quantities in result[k].items()
        if name == "LS"
        for qn, q in quantities.items()
        if not qn.startswith("_")
    )
    make_folder(out)
    write_json(out / "en50318.json", result)
    return result


def _quantity(v: dict) -> EN50318Quantity:
    q: EN50318Quantity = {"value": v["value"], "range": tuple(v["range"]), "pass": v["pass"]}
    if "error" in v:
        q["error"] = v["error"]
    return q


def format_tables(result: dict) -> str:
    lines = []
    for key, per_form in result.items():
        if not isinstance(per_form, dict):
            continue
        for form, quantities in per_form.items():
            lines.append(f"{key} km/h, {form}:")
            warning = quantities.get("_run", {}).get("envelope_warning")
            if warning:
                lines.append(f"(outside the SS's envelope: {warning})")
            rows = {q: v for q, v in quantities.items() if not q.startswith("_")}
            lines.append(post.format_assessment_table({q: _quantity(v) for q, v in rows.items()}))
            lines.append("")
    return "\n".join(lines)


#: Modelling choices varied by the sensitivity study (LS only): name -> --set overrides; the
#: grid's are relative to the case's own grid (the speed's default), made by _grid_variant.
SENSITIVITY: dict[str, list[str]] = {
    "reference": [],
    "dt/2": [],
    "dx/2, dt/2": [],
    "no dropper slackening": ["catenary.slack_droppers=false"],
    "contact-wire damping x0.5": ["catenary.contact_wire.damping=0.5"],
    "contact-wire damping x2": ["catenary.contact_wire.damping=2.0"],
    "contact stiffness x2": ["catenary.contact_stiffness=100000.0"],
}


def _grid_variant(name: str, speed: float, spans: int) -> list[str]:
    """The overrides of the grid variants ``dt/2`` and ``dx/2, dt/2`` of the reference model
    at ``speed``: halves of its own grid (dt halved again where the bound requires it)."""
    from master.registry import catenary_values
    from master.studies.convergence import within_bound

    p = catenary_values(reference_case(speed, "LS", spans=spans))[1]
    if name == "dt/2":
        return [f"catenary.dt={p.dt / 2!r}"]
    dt = within_bound(p, p.dx / 2, p.dt / 2)
    return [f"catenary.dx={p.dx / 2!r}", f"catenary.dt={dt!r}"]


def sensitivity_study(out: Path, speeds=SPEEDS, spans: int = 10, quiet: bool = True) -> dict:
    """Which modelling choice moves which EN 50318 quantity: the LS reference model rerun with
    one choice changed at a time (discretisation, dropper slackening, damping, contact
    stiffness) and with a wider analysis section (spans 4-7); writes
    ``en50318_sensitivity.json`` and ``en50318_sensitivity.md``."""
    check_creatable(out, "output folder")  # refused before any work; made at the first write
    central = (spans // 2, spans // 2 + 1)
    variants = SENSITIVITY
    result: dict[str, Any] = {}
    for speed in speeds:
        key = f"{speed:g}"
        result[key] = {}
        runs = [
            (name, _grid_variant(name, speed, spans) if "/2" in name else ov, central)
            for name, ov in variants.items()
        ]
        runs.append(
            (
                f"analysis spans {central[0] - 1}-{central[1] + 1}",
                [],
                (central[0] - 1, central[1] + 1),
            )
        )
        for name, ov, section in runs:
            eff = reference_case(
                speed,
                "LS",
                spans=spans,
                analysis_spans=section,
                overrides=ov + ["simulation.fields_interval=0"],
            )
            folder = out / "sensitivity" / f"{key}-{len(result[key])}"
            s = run_case(eff, folder, quiet=quiet, post_workers=False)  # as compare.py
            a = post.en50318_assess(s["contact_force"], s["uplift_at_support_max_mm"], speed)
            result[key][name] = {q: {"value": v["value"], "pass": v["pass"]} for q, v in a.items()}
    make_folder(out)
    write_json(out / "en50318_sensitivity.json", result)
    (out / "en50318_sensitivity.md").write_text(_sensitivity_markdown(result))
    return result


def _sensitivity_markdown(result: dict) -> str:
    qs = list(QUANTITY_LABELS)
    lines = ["# EN 50318 reference model (LS): sensitivity to modelling choices", ""]
    for key, rows in result.items():
        ranges = post.EN50318_RANGES[key]
        lines += [
            f"## {key} km/h",
            "",
            "| variant | " + " | ".join(qs) + " |",
            "|---|" + "---|" * len(qs),
            "| *range* | " + " | ".join(f"{ranges[q][0]:g}-{ranges[q][1]:g}" for q in qs) + " |",
        ]
        for name, vals in rows.items():
            cells = [f"{vals[q]['value']:.2f}" + ("" if vals[q]["pass"] else " **x**") for q in qs]
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
        lines.append("")
    lines.append("**x** = outside the acceptance range.")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------------------------
# The command: python -m master validate (master.cli's table names this module)
# --------------------------------------------------------------------------------------------
def validate_arguments(parser) -> None:
    parser.add_argument("standard", choices=["en50318"])
    parser.add_argument("--out", help="output folder (default runs/validate-en50318)")
    parser.add_argument("--set", action="append", metavar="KEY=VALUE")
    parser.add_argument(
        "--speed",
        type=float,
        action="append",
        choices=[250.0, 300.0],
        help="speed [km/h] (repeatable; default both)",
    )
    parser.add_argument(
        "--spans", type=int, default=10, help="LS line length in spans (10 = the standard's model)"
    )
    parser.add_argument(
        "--sensitivity",
        action="store_true",
        help="also rerun the LS with one modelling choice changed at a time",
    )
    parser.add_argument(
        "--error-bars",
        action="store_true",
        help="each quantity with its estimated discretisation error (the case also on two "
        "refined grids, as `convergence` runs it)",
    )


def validate_main(args) -> int:
    """The exit code is 1 where some LS quantity is outside the standard's range."""
    out = Path(args.out) if args.out else Path("runs") / "validate-en50318"
    speeds = tuple(args.speed) if args.speed else (250.0, 300.0)
    res = validate_en50318(
        out, speeds=speeds, overrides=args.set or [], spans=args.spans, error_bars=args.error_bars
    )
    print(format_tables(res))
    if args.sensitivity:
        sensitivity_study(out, speeds=speeds, spans=args.spans)
        print(f"sensitivity study in {out}/en50318_sensitivity.md")
    verdict = "every LS quantity passes" if res["all_ls_pass"] else "some LS quantities fail"
    print(f"{verdict}; results in {out}/en50318.json")
    return 0 if res["all_ls_pass"] else 1
