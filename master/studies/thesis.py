"""``python -m master report thesis``: the thesis's chapter 4 and Fig. 5.1, regenerated.

Runs TC1, TC2 and TC3 through the FMUs in SS and LS (``master.studies.compare``; TC3 is
compared with TC2's LS run, as in the thesis), measures the mean time per step of the LS for 1
to 16 spans against the SS (Fig. 5.1, in-process cores), and writes ``report.md`` with the
figures and a table of every number of the thesis's chapter 4 (docs/validation.md): the
thesis's value and ours, with the reason where they differ.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from master import post
from master.case import load_case
from master.files import check_creatable, make_folder, read_timeseries_csv, write_json
from master.post import plots
from master.studies.compare import compare

THESIS = {
    "tc1_mean": 42.0,
    "tc1_fit_head": 0.86,
    "tc1_fit_force": 0.66,
    "tc1_psd": (1.2, 10.4),
    "tc1_runtime_ls": 90.1,
    "tc1_runtime_ss": 14.9,
    "tc2_mean": 121.0,
    "tc2_fit_head": 0.6,
    "tc3_fit_head": 0.35,
    "crossover_spans": 2,
}


def step_cost_study(spans=range(1, 17), steps: int = 1500, repeat: int = 3) -> dict:
    """Mean wall time per step [us] of the LS core for each number of spans and of the thesis's
    SS core (one span), in-process, constant 120 N force; best of ``repeat`` runs of ``steps``
    steps (``master.studies.accuracy.step_cost``)."""
    from fmus.catenary import CatenaryParams
    from master.studies.accuracy import step_cost

    ss = step_cost(CatenaryParams.thesis_ss(), steps, repeat)
    ls = {}
    for n_spans in spans:
        p = CatenaryParams(formulation="LS", spans=n_spans, pantograph_position=5.0)
        n = min(steps, int((p.length - 6.0) / (p.speed * p.dt)))
        ls[n_spans] = step_cost(p, n, repeat)
    crossover = next((s for s, c in ls.items() if c > ss), None)
    return {"ss_us": ss, "ls_us": ls, "crossover_spans": crossover}


def _peak_near(f, pxx, lo, hi):
    sel = (f >= lo) & (f <= hi)
    return float(f[sel][np.argmax(pxx[sel])])


def _psd_peaks(folder: Path, window):
    ts = read_timeseries_csv(folder / "timeseries.csv")
    t = ts["time"]
    sel = post.window_mask(t, t[1] - t[0], window)
    f, pxx = post.psd(ts["contact_force_filtered"][sel], t[1] - t[0], pad=16)
    return _peak_near(f, pxx, 0.5, 3.0), _peak_near(f, pxx, 8.0, 13.0)


def thesis_report(out: Path, quick: bool = False) -> dict:
    """Run everything and write ``report.md`` + ``report.json`` into ``out``.

    ``quick`` shortens the runs to 3 s (for tests; the numbers are then not the thesis's)."""
    check_creatable(out, "output folder")  # refused before any work; made at the first write
    make_folder(out)
    # the runs without their own figures: the report links the comparisons' (compare.py)
    over = ["simulation.plots=false"] + (["simulation.t_end=3.0"] if quick else [])
    res = {}
    for case in ("thesis-tc1", "thesis-tc2"):
        res[case] = compare(load_case(case, over), out / case.split("-")[1], quiet=True)
    res["thesis-tc3"] = compare(
        load_case("thesis-tc3", over), out / "tc3", reference=out / "tc2" / "LS", quiet=True
    )
    # the same with the literal reading of Table 4.3 (docs/model.md)
    literal = over + ['pantograph.parameter_set="thesis-table"']
    alt = {
        case: compare(
            load_case(case, literal), out / f"{case.split('-')[1]}-thesis-table", quiet=True
        )["fit"]
        for case in ("thesis-tc1", "thesis-tc2")
    }
    # the masts held at the nearest node instead of their exact position (TC2 against TC2's LS)
    alt["thesis-tc2-nearest-node"] = compare(
        load_case("thesis-tc2", over + ['catenary.mast_constraint="nearest-node"']),
        out / "tc2-nearest-node",
        reference=out / "tc2" / "LS",
        quiet=True,
    )["fit"]
    study = step_cost_study(range(1, 17), steps=300 if quick else 1500, repeat=1 if quick else 3)
    _plot_study(out / "runtime_vs_spans.png", study)
    win = res["thesis-tc1"]["analysis_window_s"]
    peaks = {f: _psd_peaks(out / "tc1" / f, win) for f in ("SS", "LS")}
    rows = _table(res, study, peaks)
    report = {
        "cases": {
            k: {kk: v[kk] for kk in ("fit", "contact_wire_fit", "wall_time_s", "psd_peaks_hz")}
            for k, v in res.items()
        },
        "fits_thesis_table_pantograph": alt,
        "runtime_study": study,
        "table": rows,
    }
    write_json(out / "report.json", report)
    (out / "report.md").write_text(
        _markdown(rows, res, study, quick, notes(res, alt, study, peaks))
    )
    return report


def _table(res, study, peaks):
    s1, s2, s3 = (res[c]["summary"] for c in ("thesis-tc1", "thesis-tc2", "thesis-tc3"))
    f1, f2, f3 = (res[c]["fit"] for c in ("thesis-tc1", "thesis-tc2", "thesis-tc3"))
    g = 9.81
    m = 7.2 + 15.0

    def mean(s, form):
        return s[form]["contact_force"]["mean"]

    return [
        [
            "TC1",
            "mean contact force [N] (static F0 - mg = %.1f)" % (260 - m * g),
            THESIS["tc1_mean"],
            mean(s1, "SS"),
            mean(s1, "LS"),
        ],
        [
            "TC1",
            "fit SS vs LS, head displacement",
            THESIS["tc1_fit_head"],
            f1["head_displacement"],
            None,
        ],
        [
            "TC1",
            "fit SS vs LS, contact force 0-20 Hz",
            THESIS["tc1_fit_force"],
            f1["contact_force"],
            None,
        ],
        [
            "TC1",
            "PSD peak, span passing [Hz]",
            THESIS["tc1_psd"][0],
            peaks["SS"][0],
            peaks["LS"][0],
        ],
        ["TC1", "PSD peak, droppers [Hz]", THESIS["tc1_psd"][1], peaks["SS"][1], peaks["LS"][1]],
        [
            "TC1",
            "runtime of the run (10 s simulated), SS [s]",
            THESIS["tc1_runtime_ss"],
            res["thesis-tc1"]["wall_time_s"]["SS"],
            None,
        ],
        [
            "TC1",
            "runtime of the run (10 s simulated), LS [s]",
            THESIS["tc1_runtime_ls"],
            None,
            res["thesis-tc1"]["wall_time_s"]["LS"],
        ],
        [
            "TC2",
            "mean contact force [N] (static F0 - mg = %.1f)" % (340 - m * g),
            THESIS["tc2_mean"],
            mean(s2, "SS"),
            mean(s2, "LS"),
        ],
        [
            "TC2",
            "fit SS vs LS, head displacement",
            THESIS["tc2_fit_head"],
            f2["head_displacement"],
            None,
        ],
        [
            "TC3",
            "fit SS vs LS, head displacement",
            THESIS["tc3_fit_head"],
            f3["head_displacement"],
            None,
        ],
        [
            "Fig. 5.1",
            "crossover: LS slower per step than SS from [spans]",
            THESIS["crossover_spans"],
            study["crossover_spans"],
            None,
        ],
    ]


def _fmt(v):
    if v is None:
        return ""
    if isinstance(v, int | np.integer):
        return str(v)
    return f"{v:.3g}" if abs(v) < 10 else f"{v:.1f}"


def _plot_study(path: Path, study: dict):
    fig, ax = plots.new_axes((8, 4.5))
    spans = list(study["ls_us"])
    ax.plot(spans, [study["ls_us"][s] for s in spans], "o-", label="LS (fixed line)")
    ax.axhline(study["ss_us"], color="C1", label="SS (one-span moving domain)")
    ax.set_xlabel("number of spans")
    ax.set_ylabel("mean wall time per step [us]")
    ax.set_title("Runtime per step against line length (thesis Fig. 5.1)")
    plots.save(fig, ax, path, tight=True)


def _markdown(rows, res, study, quick, note_lines):
    lines = ["# The thesis's chapter 4, regenerated", ""]
    if quick:
        lines += [
            "**Quick mode: 3 s runs; the numbers below are not comparable with the thesis.**",
            "",
        ]
    lines += [
        "Generated by `python -m master report thesis`. Set-up: Tables 4.1-4.3 (pantograph: the "
        "EN 50318 reading, see docs/model.md), 250 km/h, dx = 0.4 m, dt = 7e-4 s, 10 s; "
        "SS = one span, "
        "thesis boundaries; LS = 16 spans, slackening droppers. Fits: 1 - ||x - x_ref||^2 / "
        "||x_ref - mean(x_ref)||^2 over the whole run, x = SS, x_ref = LS.",
        "",
        "| case | quantity | thesis | ours, SS | ours, LS |",
        "|---|---|---|---|---|",
    ]
    for case, what, thesis, ss, ls in rows:
        lines.append(f"| {case} | {what} | {_fmt(thesis)} | {_fmt(ss)} | {_fmt(ls)} |")
    lines += ["", "## Why ours differs where it does", ""]
    lines += note_lines
    for case in ("tc1", "tc2", "tc3"):
        r = res[f"thesis-{case}"]
        lines += [
            "",
            f"## {case.upper()}",
            "",
            f"Fit head displacement {r['fit']['head_displacement']:.3f}, filtered contact "
            f"force {r['fit']['contact_force']:.3f}; contact-wire fit over time: mean "
            f"{r['contact_wire_fit']['mean']:.3f}, lowest "
            f"{r['contact_wire_fit']['min']:.3f} at t = "
            f"{r['contact_wire_fit']['time_of_min_s']:.2f} s.",
            "",
            f"![head displacement]({case}/head_displacement.png)",
            f"![filtered contact force]({case}/contact_force.png)",
            f"![PSD]({case}/psd.png)",
            f"![contact-wire fit]({case}/contact_wire_fit.png)",
            f"![wires at 0.7 s]({case}/wires.png)",
        ]
    lines += [
        "",
        "## Runtime per step against line length (Fig. 5.1)",
        "",
        f"SS: {study['ss_us']:.1f} us per step; LS: "
        + ", ".join(f"{s} spans {c:.1f}" for s, c in study["ls_us"].items())
        + " us.",
        "",
        "![runtime vs spans](runtime_vs_spans.png)",
        "",
    ]
    return "\n".join(lines) + "\n"


def notes(res, alt, study, peaks) -> list[str]:
    """The reasons for the differences, with the numbers of this run (each item names the runs
    or checks it rests on)."""
    s1, s2 = res["thesis-tc1"]["summary"], res["thesis-tc2"]["summary"]
    f1, f2, f3 = (res[c]["fit"] for c in ("thesis-tc1", "thesis-tc2", "thesis-tc3"))
    m = (7.2 + 15.0) * 9.81
    ls = study["ls_us"]
    return [
        "- **Mean contact force.** Ours is the static contact force F0 - (m1 + m2) g "
        f"({260 - m:.1f} N for TC1, {340 - m:.1f} N for TC2) within "
        f"{max(abs(s1['SS']['contact_force']['mean'] - (260 - m)), abs(s2['LS']['contact_force']['mean'] - (340 - m))):.1f} N"  # noqa: E501
        " in both formulations: over whole span passages the mean contact force is the "
        "pantograph's static balance (slightly less, as the frame spring c2 = 50 N/m is "
        "compressed by the mean uplift). The thesis's 42 N and 121 N are the same quantity.",
        "- **Fits, TC1.** Ours: head displacement "
        f"{f1['head_displacement']:.2f} (thesis 0.86), filtered contact force "
        f"{f1['contact_force']:.2f} (thesis 0.66), with the SS overshooting the LS between the "
        "droppers as in the thesis's Fig. 4.3. The thesis does not say which pantograph "
        "reading it used: with the literal reading of Table 4.3 (`parameter_set = "
        f'"thesis-table"`) the fits are {alt["thesis-tc1"]["head_displacement"]:.2f} and '
        f"{alt['thesis-tc1']['contact_force']:.2f}. Both readings give fits of the thesis's "
        "size; the remaining few hundredths depend on choices the thesis leaves open (the "
        "blending width b, 5 m here; where the LS pantograph starts relative to the masts, the "
        "same phase as the SS here; the fit formula, the normalised one of docs/model.md).",
        f"- **Fit, TC2.** Ours is {f2['head_displacement']:.2f} (literal reading "
        f"{alt['thesis-tc2']['head_displacement']:.2f}), not the thesis's 0.6. Our SS does show "
        "the thesis's mechanism: the entering mast pulls the carrier wire down and the SS loses "
        f"contact ({s2['SS']['contact_force']['loss_percent']:.1f} % of the window against "
        f"{s2['LS']['contact_force']['loss_percent']:.1f} % in the LS); the contact-wire fit "
        f"drops to {res['thesis-tc2']['contact_wire_fit']['min']:.2f} at t = "
        f"{res['thesis-tc2']['contact_wire_fit']['time_of_min_s']:.2f} s. Our mast is held at "
        "its exact position between nodes (a Lagrange multiplier on the interpolated "
        "displacement), so it moves continuously through the domain; the thesis applies a "
        'Dirichlet condition "for the mast position" without saying how between nodes. Held '
        'at the nearest node instead (`mast_constraint = "nearest-node"`), our TC2 fit is '
        f"{alt['thesis-tc2-nearest-node']['head_displacement']:.2f}: not the cause either. We "
        "have not found which unstated choice of the thesis gives 0.6.",
        f"- **TC3.** Ours is {f3['head_displacement']:.2f}, close to TC2's, not 0.35: the "
        "equivalent stiffness of eq. (4.2) is small (14 N/m at midspan, 537 N/m one node from a "
        "mast, per node at dx = 0.4 m). As the boundary condition T w' = Z w_t + k w it adds a "
        "restoring force k w of a few newtons per cm at the boundary, which barely changes the "
        "SS. The thesis does not say how its springs entered the boundary rows; a much stiffer "
        "spring would change the SS more, but no statement supports one.",
        f"- **PSD.** The span-passing peak is at {peaks['LS'][0]:.2f} Hz (v/l = 1.16 Hz; the "
        "thesis reads ~1.2 Hz off its figure); the dropper peak at "
        f"{peaks['LS'][1]:.2f} Hz (thesis 10.4 Hz): the pantograph meets droppers every "
        "6.5 m (10.7 Hz) and 5.5 m (12.6 Hz). Peaks are located on a zero-padded periodogram of "
        "the analysis window (its resolution is 1/8 Hz).",
        "- **Runtime.** Absolute times are not comparable (the thesis's MATLAB on a 2013 "
        "laptop, ours through the FMUs on this machine). The thesis's SS lost to the LS below "
        "two spans because its A^-1 was dense, O(n^2) per step. Ours factors the tridiagonal A "
        "once, O(n) per step, so the SS costs about as much as an LS of "
        f"{study['crossover_spans'] or '>16'} spans: the SS's fixed per-step work (droppers "
        "and masts moving, the pseudo-static shift, the mast constraint) against the LS's cost "
        f"per node (LS {ls[1]:.1f} us at 1 span, {ls[16]:.1f} us at 16 spans; SS "
        f"{study['ss_us']:.1f} us).",
    ]


# --------------------------------------------------------------------------------------------
# The command: python -m master report (master.cli's table names this module)
# --------------------------------------------------------------------------------------------
def report_arguments(parser) -> None:
    parser.add_argument("study", choices=["thesis"])
    parser.add_argument("--out", help="output folder (default runs/report-thesis)")
    parser.add_argument("--quick", action="store_true", help="3 s runs (for tests)")


def report_main(args) -> int:
    out = Path(args.out) if args.out else Path("runs") / "report-thesis"
    rep = thesis_report(out, quick=args.quick)
    for case, what, thesis, ss, ls in rep["table"]:
        vals = " / ".join("" if v is None else f"{v:.4g}" for v in (ss, ls))
        print(f"{case:<9} {what:<55} thesis {thesis:<6} ours (SS / LS) {vals}")
    print(f"report in {out}/report.md")
    return 0
