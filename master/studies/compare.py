"""``python -m master compare CASE``: the case in both formulations, SS against LS (chapter 4).

Both runs go through the FMUs (``master.run.run_case``) into ``OUT/SS`` and ``OUT/LS``; the LS is
the same case with ``formulation = "LS"`` and 16 spans (the thesis's reference). They are
compared in the moving frame:

- fit (eq. 4.1 in its normalised form, ``post.fit``) of the pantograph-head displacement and of
  the filtered contact force, over the whole run (as the thesis's figures) and over the analysis
  window;
- the contact-wire fit over time (Fig. 4.8): at every snapshot of ``fields.csv``, the SS contact
  wire over its domain against the LS contact wire at the same positions relative to the
  pantograph;
- wall times of both runs.

Writes ``compare.json`` and the figures of the thesis's kind with LS and SS overlaid.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from master import post
from master.case import Case, load_case
from master.files import (
    check_creatable,
    make_folder,
    read_fields,
    read_snapshot,
    read_timeseries_csv,
    write_json,
)
from master.run import run_case

#: the fewest spans of the LS reference line (the thesis's 16); more where the run needs them
LS_SPANS = 16


def contact_wire_fit_over_time(ss_fields: Path, ls_fields: Path, xp_domain: float):
    """Fit of the SS contact wire against the LS one, in the moving frame, at each snapshot."""
    ss, ls = read_fields(ss_fields), read_fields(ls_fields)
    t_s, x_s, w_s = ss.time, ss.x, ss.contact
    t_l, xp_l, x_l, w_l = ls.time, ls.pantograph_x, ls.x, ls.contact
    n = min(len(t_s), len(t_l))
    if not np.allclose(t_s[:n], t_l[:n], atol=1e-9):
        raise ValueError("SS and LS snapshots are not at the same times")
    fits = np.empty(n)
    for k in range(n):
        ref = np.interp(x_s - xp_domain + xp_l[k], x_l, w_l[k])
        fits[k] = post.fit(w_s[k], ref)
    return t_s[:n], fits


def ls_spans(start: float, speed_kmh: float, t_end: float, span: float) -> int:
    """Spans of an LS line on which a pantograph starting at ``start`` [m] runs ``t_end``
    [s] at ``speed_kmh`` and still has a whole span ahead of it at the end (the held line end
    reflects): at least :data:`LS_SPANS`."""
    import math

    return max(LS_SPANS, math.ceil((start + speed_kmh / 3.6 * t_end + span) / span - 1e-9))


def ls_case(eff: Case) -> Case:
    """The LS reference of an SS case: same everything, a fixed line of :func:`ls_spans`
    spans (16, or as many as the run needs)."""
    ls = eff.copy(name=f"{eff.name}-ls")
    cat = ls.catenary
    cat["formulation"] = "LS"
    # the LS reference is the thesis's: held line ends, slackening droppers
    for key in (
        "boundary",
        "start_position",
        "pantograph_position",
        "slack_droppers",
        "layer_length",
        "layer_damping",
        "mast_blend_width",
        "mast_constraint",
    ):
        cat.pop(key, None)
    ss_params = _params(eff)
    if ss_params.described_line is not None:  # the same line, from the same place on it
        cat["spans"] = len(ss_params.described_line.spans)
        cat["start_position"] = ss_params.start_position
        return ls
    # the LS pantograph starts at the same position relative to the masts as in the SS, the
    # rear-most of a train (docs/pantographs.md) two spans or more into the line
    import math

    rear = -min((0.0, *ss_params.pantograph_offsets))
    start = 2 * ss_params.span + ss_params.start_position % ss_params.span
    cat["start_position"] = start = start + math.ceil(rear / ss_params.span - 1e-9) * ss_params.span
    cat["spans"] = ls_spans(start, ss_params.speed_kmh, eff.simulation.t_end, ss_params.span)
    return ls


def _params(eff):
    from master.registry import catenary_values

    return catenary_values(eff)[1]


def _ls_spans_of(folder: Path):
    """The spans of the LS run in ``folder`` (its case.toml), None where it does not say."""
    import tomllib

    try:
        return tomllib.loads((folder / "case.toml").read_text())["catenary"].get("spans")
    except (OSError, KeyError, tomllib.TOMLDecodeError):
        return None


def compare(eff: Case, out: Path, reference: Path | None = None, quiet: bool = False) -> dict:
    """Run the SS case ``eff`` and its LS reference (or reuse the LS run folder ``reference``),
    compare them, write compare.json and figures into ``out``."""
    check_creatable(out, "output folder")  # refused before any work; made at the first write
    eff = eff.copy()
    eff.catenary["formulation"] = "SS"
    sim = eff.simulation
    if not sim.fields_interval:
        sim.fields_interval = 0.05
    make_folder(out)
    # post-processed in this process: a study's runs come one after another, and workers
    # started for each would import scipy and matplotlib again each time
    ss_sum = run_case(eff.copy(), out / "SS", quiet=quiet, post_workers=False)
    if reference is None:
        reference = out / "LS"
        ls_sum = run_case(ls_case(eff), reference, quiet=quiet, post_workers=False)
    else:
        ls_sum = json.loads((reference / "summary.json").read_text())
    ss = read_timeseries_csv(out / "SS" / "timeseries.csv")
    ls = read_timeseries_csv(reference / "timeseries.csv")
    n = min(len(ss["time"]), len(ls["time"]))
    t = ss["time"][:n]
    win = eff.window
    sel = post.window_mask(t, t[1] - t[0], win)
    fits = {}
    for key, col in (
        ("head_displacement", "head_displacement"),
        ("contact_force", "contact_force_filtered"),
    ):
        fits[key] = post.fit(ss[col][:n], ls[col][:n])
        fits[f"{key}_window"] = post.fit(ss[col][:n][sel], ls[col][:n][sel])
    dt_rec = t[1] - t[0]
    for k in range(2, len(eff.pantographs) + 1):  # several pantographs: each one's fits
        fk = [post.lowpass(d[f"contact_force_{k}"][:n], dt_rec) for d in (ss, ls)]
        hk = [d[f"head_displacement_{k}"][:n] for d in (ss, ls)]
        fits[f"head_displacement_{k}"] = post.fit(*hk)
        fits[f"contact_force_{k}"] = post.fit(*fk)
        fits[f"head_displacement_{k}_window"] = post.fit(hk[0][sel], hk[1][sel])
        fits[f"contact_force_{k}_window"] = post.fit(fk[0][sel], fk[1][sel])
    xp_domain = _params(eff).pantograph_position
    tf, cw_fit = contact_wire_fit_over_time(
        out / "SS" / "fields.csv", reference / "fields.csv", xp_domain
    )
    dt = t[1] - t[0]
    peaks = {}
    curves = []
    for name, data in (("LS", ls), ("SS", ss)):
        f, pxx = post.psd(data["contact_force_filtered"][:n][sel], dt)
        peaks[name] = [float(v) for v in post.psd_peaks(f, pxx, 0.5, 20.0, 4)]
        curves.append((name, f, pxx))
    result = {
        "case": eff.name,
        "ls_spans": _ls_spans_of(reference),
        "fit": fits,
        "fit_definition": "1 - ||x - x_ref||^2 / ||x_ref - mean(x_ref)||^2, x = SS, x_ref = LS",
        "contact_wire_fit": {
            "mean": float(np.mean(cw_fit)),
            "min": float(np.min(cw_fit)),
            "time_of_min_s": float(tf[np.argmin(cw_fit)]),
        },
        "wall_time_s": {"SS": ss_sum["wall_time_s"], "LS": ls_sum["wall_time_s"]},
        "analysis_window_s": list(win),
        "psd_peaks_hz": peaks,
        "summary": {"SS": ss_sum, "LS": ls_sum},
    }
    write_json(out / "compare.json", result)
    name = eff.name
    post.plot_overlay(
        out / "head_displacement.png",
        [("LS", t, ls["head_displacement"][:n]), ("SS", t, ss["head_displacement"][:n])],
        "head displacement [m]",
        f"{name}: pantograph-head displacement (fit {fits['head_displacement']:.2f})",
    )
    post.plot_overlay(
        out / "contact_force.png",
        [("LS", t, ls["contact_force_filtered"][:n]), ("SS", t, ss["contact_force_filtered"][:n])],
        "contact force, 0-20 Hz [N]",
        f"{name}: filtered contact force (fit {fits['contact_force']:.2f})",
    )
    post.plot_psd(out / "psd.png", curves, marks=[("span passing", 1.16), ("droppers", 10.4)])
    post.plot_fit_over_time(
        out / "contact_wire_fit.png",
        tf,
        [("contact wire, SS vs LS", cw_fit)],
        title=f"{name}: fit of the contact wire over time",
    )
    _snapshot(out, reference, xp_domain, sim.snapshot_time, name)
    return result


def _snapshot(out: Path, reference: Path, xp_domain: float, when: float, name: str):
    ts, _, x_s, c_s, w_s = read_snapshot(out / "SS" / "fields.csv", when)
    tl, xp_l, x_l, c_l, w_l = read_snapshot(reference / "fields.csv", when)
    x_cut = x_s - xp_domain + xp_l
    post.plot_wires(
        out / "wires.png",
        [
            ("LS", x_s, np.interp(x_cut, x_l, c_l), np.interp(x_cut, x_l, w_l)),
            ("SS", x_s, c_s, w_s),
        ],
        title=f"{name}: LS (cut-out) and SS at t = {ts:.2f} s",
        xlabel="moving-frame coordinate x [m] (from the SS domain's rear boundary)",
    )


def compare_command(case: str, out: Path | None, overrides: list[str]) -> dict:
    eff = load_case(case, overrides)
    out = out or Path("runs") / f"compare-{eff.name}"
    return compare(eff, out)


# --------------------------------------------------------------------------------------------
# The command: python -m master compare (master.cli's table names this module)
# --------------------------------------------------------------------------------------------
def compare_arguments(parser) -> None:
    parser.add_argument("case", nargs="?", default="thesis-tc1")
    parser.add_argument("--out", help="output folder (default runs/compare-<case>)")
    parser.add_argument("--set", action="append", metavar="KEY=VALUE")


def compare_main(args) -> int:
    res = compare_command(args.case, Path(args.out) if args.out else None, args.set or [])
    f = res["fit"]
    print(
        f"{res['case']}: SS vs LS ({res['ls_spans']} spans) fit of the head displacement "
        f"{f['head_displacement']:.3f}, of the filtered contact force {f['contact_force']:.3f}"
        f" (analysis window: {f['head_displacement_window']:.3f}, "
        f"{f['contact_force_window']:.3f}); contact-wire fit mean "
        f"{res['contact_wire_fit']['mean']:.3f}, min {res['contact_wire_fit']['min']:.3f}; "
        f"wall time SS {res['wall_time_s']['SS']:.2f} s, LS {res['wall_time_s']['LS']:.2f} s"
    )
    k = 2
    while f"contact_force_{k}" in f:  # several pantographs: each one's fits
        print(
            f"  pantograph {k}: fit of the head displacement {f[f'head_displacement_{k}']:.3f}, "
            f"of the filtered contact force {f[f'contact_force_{k}']:.3f} (analysis window: "
            f"{f[f'head_displacement_{k}_window']:.3f}, {f[f'contact_force_{k}_window']:.3f})"
        )
        k += 1
    return 0
