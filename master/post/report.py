"""A run's and a sweep's results as one self-contained HTML page, ``report.html``, to open in a
browser: the summary as tables, every figure inlined, the case, the code's version.

The page needs nothing but itself (and, for an animation, the file it links): no external
CSS, script, font or request; every PNG of the folder is inlined as a ``data:`` URI, every
link is relative (the folder can be moved or copied whole). All text from the files
(the case, the summary, an error, file names) is escaped. The page is written whole or not
at all (a temporary file renamed over the old one).

- :func:`write_run_report`: a run's folder (``python -m master run``): ``summary.json``,
  ``case.toml``, the figures, an animation, the folder's files.
- :func:`write_sweep_report`: a sweep's folder (``python -m master sweep``): its parameters,
  the status counts, ``results.csv`` as a table (the first :data:`SWEEP_ROWS` rows) linking
  each run's own report, the sweep's figures.
"""

from __future__ import annotations

import base64
import csv
import functools
import html
import json
import math
import os
import shutil
import struct
import subprocess
import sys
from collections.abc import Iterable, Mapping, Sequence
from datetime import datetime
from pathlib import Path
from urllib.parse import quote

from master import __version__
from master.files import write_text
from master.limits import size_text

#: the page's name in the folder, and the temporary file it is written to first
REPORT = "report.html"
REPORT_TMP = REPORT + ".tmp"

#: the run's figures first in this order, then every other PNG of the folder by name
FIGURE_ORDER = (
    "contact_force.png",
    "contact_force_histogram.png",
    "psd.png",
    "head_displacement.png",
    "wires.png",
    "uplift.png",
    "contact_force_pantographs.png",
)
FIGURE_CAPTIONS = {
    "contact_force.png": "Contact force over time, raw and filtered (low-pass at cutoff_hz), "
    "the analysis window shaded",
    "contact_force_histogram.png": "Distribution of the filtered contact force over the "
    "analysis window, with the EN 50318 statistics (mean, mean +- 3 std, min, max)",
    "psd.png": "Power spectral density of the filtered contact force over the analysis window; "
    "f_s the span-passing frequency and its harmonics, f_d the dropper-passing frequency",
    "head_displacement.png": "Pantograph head displacement over time",
    "wires.png": "The catenary at the snapshot time (droppers coloured by tension), the carrier "
    "wire's displacement and the contact wire's uplift at it and three earlier times",
    "uplift.png": "Largest uplift of the contact wire at each support passed",
    "contact_force_pantographs.png": "Every pantograph's filtered contact force",
}
#: animation files, linked (never inlined), in this order of preference
ANIMATIONS = ("animation.mp4", "animation.webm", "animation.gif")
#: a sweep report shows this many rows of results.csv at most
SWEEP_ROWS = 500

#: units of summary.json's keys (a block's unit applies to the numbers in it)
UNITS = {
    "speed_kmh": "km/h",
    "dt": "s",
    "t_end": "s",
    "t_stop": "s",
    "t_reached": "s",
    "analysis_window_s": "s",
    "wall_time_s": "s",
    "loop_time_s": "s",
    "post_time_s": "s",
    "uplift_at_support_max_mm": "mm",
    "offset_m": "m",
    "contact_force": "N",
    "contact_force_raw": "N",
    "head_displacement": "m",
    "peak_rss_mib": "MiB",
    "step_us": "µs",
    "first_step_us": "µs",
    "lateness_us": "µs",
    "step_time_us": "µs",
    "loss_percent": "%",
}
#: what summary.json's keys and blocks mean (docs/cases.md), shown beside them
LABELS = {
    "pantocat_version": "the code's version",
    "case": "the case",
    "formulation": "SS: moving domain, LS: fixed line",
    "dt": "communication step",
    "t_end": "requested simulated time",
    "t_stop": "time the run ends at (steps × dt)",
    "t_reached": "time the run reached",
    "steps": "communication steps",
    "status": "ok, failed or interrupted",
    "wall_time_s": "FMU instantiation to termination",
    "loop_time_s": "stepping the FMUs",
    "post_time_s": "post-processing after the run",
    "realtime_factor": "t_end / wall_time_s",
    "analysis_window_s": "[t0, t1), the samples the statistics use",
    "uplift_at_support_max_mm": "largest uplift at a support",
    "contact_force": "filtered contact force over the analysis window",
    "contact_force_raw": "raw contact force over the analysis window",
    "head_displacement": "head displacement over the analysis window",
    "peak_rss_mib": "peak resident memory of the processes",
    "realtime": "the paced run (run --realtime)",
    "pantographs": "every pantograph (the top-level numbers are pantograph 1's)",
    "uplift_per_support_mm": "largest uplift at each support passed, over the whole run",
    "mean": "mean",
    "std": "standard deviation (population)",
    "max": "largest sample",
    "min": "smallest sample",
    "stat_max": "statistical maximum, mean + 3 std",
    "stat_min": "statistical minimum, mean − 3 std",
    "loss_percent": "contact loss: share of samples with the raw force <= 0",
}
#: columns of a list of pairs (``[[a, b], ...]``) in the summary
PAIR_COLUMNS = {"uplift_per_support_mm": ("support position [m]", "largest uplift [mm]")}

CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Helvetica, Arial, sans-serif;
  color: #1b1f24; background: #fff; margin: 0 auto; padding: 1.2em 2em 3em; max-width: 72em;
  line-height: 1.45; }
h1 { font-size: 1.6em; margin: 0.2em 0 0.3em; }
h2 { font-size: 1.25em; border-bottom: 1px solid #d0d7de; padding-bottom: 0.2em;
  margin-top: 1.8em; }
h3 { font-size: 1.05em; margin: 1.3em 0 0.4em; }
h4 { font-size: 0.95em; margin: 1em 0 0.3em; }
code, pre { font-family: ui-monospace, "DejaVu Sans Mono", Menlo, Consolas, monospace;
  font-size: 0.9em; }
pre { background: #f6f8fa; border: 1px solid #d0d7de; padding: 0.7em 0.9em;
  overflow-x: auto; white-space: pre-wrap; word-break: break-word; }
table { border-collapse: collapse; margin: 0.3em 0 0.8em; font-size: 0.92em; }
th, td { border: 1px solid #d0d7de; padding: 0.25em 0.6em; text-align: left;
  vertical-align: top; }
th { background: #f6f8fa; font-weight: 600; }
td.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
td.what, span.what { color: #57606a; }
.scroll { overflow-x: auto; }
td.long { min-width: 30em; }
td.id { white-space: nowrap; }
.meta { color: #57606a; margin: 0 0 1em; }
.headline { font-size: 1.05em; margin: 0.8em 0; }
.status { display: inline-block; padding: 0.05em 0.55em; border-radius: 0.8em;
  font-weight: 600; border: 1px solid; }
.status-ok { color: #116329; background: #dafbe1; border-color: #4ac26b; }
.status-bad { color: #82071e; background: #ffebe9; border-color: #ff8182; }
.status-other { color: #4d2d00; background: #fff8c5; border-color: #d4a72c; }
.error { border: 2px solid #cf222e; background: #ffebe9; padding: 0.6em 1em; margin: 1em 0;
  border-radius: 0.3em; }
.error pre { background: #fff; border-color: #ff8182; }
.warning { border: 1px solid #d4a72c; background: #fff8c5; padding: 0.5em 1em;
  margin: 1em 0; border-radius: 0.3em; }
nav { font-size: 0.92em; margin: 0.5em 0 1em; }
nav a { margin-right: 1em; }
figure { margin: 1.2em 0; break-inside: avoid; page-break-inside: avoid; }
figure img { max-width: 100%; height: auto; border: 1px solid #d0d7de; }
figcaption { color: #57606a; font-size: 0.92em; margin-top: 0.3em; }
a { color: #0550ae; }
footer { margin-top: 3em; color: #57606a; font-size: 0.85em; }
@media print {
  body { padding: 0; max-width: none; font-size: 10pt; }
  nav { display: none; }
  a { color: inherit; }
  h2 { break-after: avoid; page-break-after: avoid; }
  table, pre { break-inside: avoid; page-break-inside: avoid; }
}
"""


# --------------------------------------------------------------------------------------------
# Text
# --------------------------------------------------------------------------------------------
def esc(value: object) -> str:
    """``value`` as text for the page (html.escape: also quotes, for attributes)."""
    return html.escape(str(value), quote=True)


def number(value: object) -> str:
    """A summary value as the report writes it: floats with 6 significant digits, whole
    numbers whole, ``true``/``false``, ``—`` for null; other values as text (not escaped)."""
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            return str(value)
        return f"{value:.6g}"
    return str(value)


def _href(rel: str) -> str:
    """A relative link to ``rel`` (``/``-separated), percent-encoded and escaped."""
    return esc(quote(rel, safe="/"))


def _is_scalar(value: object) -> bool:
    return value is None or isinstance(value, bool | int | float | str)


def _inline(value: object) -> str:
    """A scalar or a short list of scalars as one escaped line."""
    if isinstance(value, list | tuple):
        return ", ".join(_inline(v) for v in value)
    return esc(number(value))


def _unit(key: str, block_unit: str | None) -> str:
    """The unit of ``key``: its own, else its block's."""
    return UNITS.get(key, block_unit or "")


def _status_class(status: object) -> str:
    if status == "ok":
        return "status-ok"
    if status in ("failed", "crashed"):
        return "status-bad"
    return "status-other"


# --------------------------------------------------------------------------------------------
# The summary as tables
# --------------------------------------------------------------------------------------------
def _scalar_rows(items: Iterable[tuple[str, object]], path: str, block_unit: str | None) -> str:
    """Table rows (key, value, unit, meaning) of the scalar items; each value cell carries
    ``data-key``, its dotted name in summary.json."""
    rows = []
    for key, value in items:
        dotted = f"{path}{key}"
        cls = "num" if isinstance(value, int | float) and not isinstance(value, bool) else ""
        rows.append(
            f"<tr><th><code>{esc(key)}</code></th>"
            f'<td class="{cls}" data-key="{esc(dotted)}">{_inline(value)}</td>'
            f"<td>{esc(_unit(key, block_unit))}</td>"
            f'<td class="what">{esc(LABELS.get(key, ""))}</td></tr>'
        )
    return "".join(rows)


def _table(rows: str, head: Sequence[str] = ("key", "value", "unit", "meaning")) -> str:
    cells = "".join(f"<th>{esc(h)}</th>" for h in head)
    return (
        f'<div class="scroll"><table><thead><tr>{cells}</tr></thead>'
        f"<tbody>{rows}</tbody></table></div>"
    )


def _flatten(entry: Mapping, prefix: str = "") -> list[tuple[str, object]]:
    """(dotted key, value) of the scalars and short lists in a nested mapping."""
    out: list[tuple[str, object]] = []
    for key, value in entry.items():
        if isinstance(value, Mapping):
            out += _flatten(value, f"{prefix}{key}.")
        else:
            out.append((f"{prefix}{key}", value))
    return out


def _dict_list(key: str, items: list, path: str, level: int) -> str:
    """A list of mappings (the pantographs) as one table: a row per (flattened) key, a column
    per entry."""
    flat = [dict(_flatten(e)) for e in items]
    keys: list[str] = []
    for f in flat:
        keys += [k for k in f if k not in keys]
    one = key[:-1] if key.endswith("s") else key  # "pantographs" -> "pantograph 1", ...
    head = ["key", *(f"{one} {i + 1}" for i in range(len(items))), "unit"]
    rows = []
    for k in keys:
        parts = k.split(".")
        unit = _unit(parts[-1], UNITS.get(parts[0]) if len(parts) > 1 else None)
        cells = []
        for i, f in enumerate(flat):
            v = f.get(k)
            text = (
                _pairs_inline(v) if isinstance(v, list) and v and isinstance(v[0], list) else None
            )
            cls = "num" if isinstance(v, int | float) and not isinstance(v, bool) else ""
            cells.append(
                f'<td class="{cls}" data-key="{esc(f"{path}{key}.{i + 1}.{k}")}">'
                f"{text if text is not None else _inline(v)}</td>"
            )
        rows.append(f"<tr><th><code>{esc(k)}</code></th>{''.join(cells)}<td>{esc(unit)}</td></tr>")
    return _table("".join(rows), head)


def _pairs_inline(value: list) -> str:
    return "; ".join(f"[{_inline(v)}]" for v in value)


def _section(key: str, value: object, path: str, level: int, block_unit: str | None) -> str:
    """A nested block of the summary: a heading, its scalars as a table, its nested blocks as
    sub-sections, lists of mappings and of pairs as tables of their own."""
    h = min(level, 4)
    what = LABELS.get(key, "")
    title = f"<code>{esc(key)}</code>" + (
        f' <span class="what">— {esc(what)}</span>' if what else ""
    )
    parts = [f'<h{h} id="{esc("s-" + path + key)}">{title}</h{h}>']
    here = f"{path}{key}."
    if isinstance(value, Mapping):
        unit = UNITS.get(key, block_unit)
        parts.append(_mapping(value, here, level + 1, unit))
    elif isinstance(value, list) and value and all(isinstance(v, Mapping) for v in value):
        parts.append(_dict_list(key, value, path, level))
    elif isinstance(value, list):
        cols = PAIR_COLUMNS.get(key)
        width = max((len(v) if isinstance(v, list) else 1) for v in value) if value else 1
        head = list(cols) if cols and len(cols) == width else [f"{i + 1}" for i in range(width)]
        rows = []
        for i, v in enumerate(value):
            vs = v if isinstance(v, list) else [v]
            rows.append(
                "<tr>"
                + "".join(
                    f'<td class="num" data-key="{esc(f"{here}{i}.{j}")}">{_inline(x)}</td>'
                    for j, x in enumerate(vs)
                )
                + "</tr>"
            )
        parts.append(_table("".join(rows), head) if rows else "<p>(none)</p>")
    return "".join(parts)


def _mapping(data: Mapping, path: str, level: int, block_unit: str | None) -> str:
    scalars = [
        (k, v)
        for k, v in data.items()
        if _is_scalar(v) or (isinstance(v, list) and len(v) <= 4 and all(map(_is_scalar, v)))
    ]
    out = [_table(_scalar_rows(scalars, path, block_unit))] if scalars else []
    done = {k for k, _ in scalars}
    for k, v in data.items():
        if k in done:
            continue
        out.append(_section(k, v, path, level, UNITS.get(k, block_unit)))
    return "".join(out)


def _headline(s: Mapping) -> str:
    """The contact force's statistics and the largest uplift on one line, as the command
    line prints them (empty where the summary has none)."""
    cf = s.get("contact_force")
    if not isinstance(cf, Mapping):
        return ""
    window = s.get("analysis_window_s")
    where = (
        f" (filtered, {esc(number(window[0]))}–{esc(number(window[1]))} s)"
        if isinstance(window, list) and len(window) == 2
        else ""
    )
    names = (("mean", "mean"), ("std", "std"), ("stat_max", "stat. max"),
             ("stat_min", "stat. min"), ("max", "max"), ("min", "min"))  # fmt: skip
    items = [f"{label} {esc(number(cf[k]))} N" for k, label in names if k in cf]
    if "loss_percent" in cf:
        items.append(f"contact loss {esc(number(cf['loss_percent']))} %")
    text = f"<strong>Contact force</strong>{where}: " + ", ".join(items)
    if "uplift_at_support_max_mm" in s:
        text += f"; largest uplift at a support {esc(number(s['uplift_at_support_max_mm']))} mm"
    return f'<p class="headline" id="headline">{text}.</p>'


def summary_html(summary: Mapping) -> str:
    """The summary as tables: the run's scalars, then every block (statistics, memory, the
    pantographs, the uplift per support) as a section; the error and the warnings are shown
    above it (:func:`write_run_report`), not here."""
    shown = {k: v for k, v in summary.items() if k not in ("error", "warnings")}
    return _mapping(shown, "", 3, None)


# --------------------------------------------------------------------------------------------
# Figures, files, version
# --------------------------------------------------------------------------------------------
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def figures(folder: Path, order: Sequence[str] = FIGURE_ORDER) -> list[Path]:
    """The folder's PNG files: those named in ``order`` first, in that order, then the
    others by name."""
    found = {p.name: p for p in folder.glob("*.png") if p.is_file()}
    first = [found.pop(n) for n in order if n in found]
    return first + [found[n] for n in sorted(found)]


def _caption(name: str) -> str:
    if name in FIGURE_CAPTIONS:
        return FIGURE_CAPTIONS[name]
    stem = name[:-4] if name.lower().endswith(".png") else name
    if stem.startswith("sweep_"):
        return f"The sweep's plotted outputs against {stem[6:]}"
    return stem.replace("_", " ")


def figure_html(path: Path, caption: str) -> str:
    """A ``<figure>`` with the PNG inlined as a data URI (its size from its header), or a
    note where the file is not a PNG."""
    data = path.read_bytes()
    name = esc(path.name)
    if not data.startswith(PNG_SIGNATURE) or len(data) < 24:
        return f'<p class="warning"><code>{name}</code> is not a PNG file: not shown.</p>'
    width, height = struct.unpack(">II", data[16:24])
    uri = "data:image/png;base64," + base64.b64encode(data).decode("ascii")
    return (
        f'<figure id="{esc("f-" + path.name)}"><img src="{uri}" width="{width}" '
        f'height="{height}" alt="{esc(caption)}">'
        f"<figcaption>{esc(caption)} (<code>{name}</code>)</figcaption></figure>"
    )


def _files_html(folder: Path, skip: Iterable[str] = (REPORT, REPORT_TMP)) -> str:
    """The folder's files and folders (not hidden ones), each linked, with its size."""
    rows = []
    skipped = set(skip)
    for p in sorted(folder.iterdir(), key=lambda q: q.name):
        if p.name in skipped or p.name.startswith("."):
            continue
        try:
            is_dir = p.is_dir()
            size = "folder" if is_dir else size_text(p.stat().st_size)
        except OSError:
            continue
        rel = p.name + ("/" if is_dir else "")
        rows.append(
            f'<tr><td><a href="{_href(rel)}"><code>{esc(rel)}</code></a></td>'
            f'<td class="num">{esc(size)}</td></tr>'
        )
    return _table("".join(rows), ("file", "size")) if rows else "<p>(no files)</p>"


@functools.lru_cache(maxsize=1)
def source_commit() -> str | None:
    """``<commit>`` or ``<commit> + local changes`` where this package's source is the work
    tree of a git checkout (its folder the top of the work tree, so a wheel installed into a
    virtual environment that lies inside some checkout is not taken for it); None where
    there is no git, no checkout or git fails. Asked once per process: the code a process
    runs is the code it imported."""
    git = shutil.which("git")
    if git is None:
        return None
    root = Path(__file__).resolve().parent.parent.parent
    env = {k: v for k, v in os.environ.items() if not k.startswith("GIT_")}

    def ask(*args: str) -> str | None:
        try:
            done = subprocess.run(
                [git, "--no-optional-locks", "-C", str(root), *args],
                capture_output=True,
                text=True,
                timeout=10,
                env=env,
                stdin=subprocess.DEVNULL,
            )
        except (OSError, subprocess.SubprocessError):
            return None
        return done.stdout if done.returncode == 0 else None

    top = ask("rev-parse", "--show-toplevel", "HEAD")
    if top is None:
        return None
    lines = top.split()
    if len(lines) != 2:
        return None
    try:
        if Path(lines[0]).resolve() != root:
            return None
    except OSError:
        return None
    status = ask("status", "--porcelain")
    if status is None:
        return lines[1]
    return lines[1] + (" + local changes" if status.strip() else "")


def _version_html(summary_version: object, run: bool = True) -> str:
    """The code's version: the summary's ``pantocat_version`` (``run``: a run's page), the
    version and the source's commit (:func:`source_commit`) of the code writing the page,
    and the time written."""
    rows = []
    if run:
        made = f"pantocat {esc(summary_version)}" if summary_version else "unknown (no summary)"
        rows.append(("results made by", made))
    rows.append(
        ("report written by", f"pantocat {esc(__version__)}, Python {esc(sys.version.split()[0])}")
    )
    commit = source_commit()
    if commit is not None:
        rows.append(("source commit", f"<code>{esc(commit)}</code>"))
    rows.append(
        ("report written at", esc(datetime.now().astimezone().isoformat(timespec="seconds")))
    )
    body = "".join(f"<tr><th>{esc(k)}</th><td>{v}</td></tr>" for k, v in rows)
    return f"<table><tbody>{body}</tbody></table>"


def _page(title: str, body: str) -> str:
    return (
        "<!DOCTYPE html>\n"
        '<html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>{esc(title)}</title><style>{CSS}</style></head>\n"
        f"<body>\n{body}\n"
        f"<footer>Written by pantocat {esc(__version__)}; self-contained: the figures are in "
        "this file, links are relative to its folder.</footer>\n</body></html>\n"
    )


def _write(folder: Path, text: str) -> Path:
    """``folder/report.html``, whole or not at all."""
    return write_text(folder / REPORT, text)


def _read_json(path: Path) -> tuple[dict | None, str | None]:
    """(the JSON object, None) or (None, why it cannot be read)."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None, f"no {path.name}"
    except (OSError, UnicodeDecodeError, ValueError) as err:
        return None, f"{path.name} cannot be read: {err}"
    if not isinstance(data, dict):
        return None, f"{path.name} is not a JSON object"
    return data, None


def _read_text(path: Path) -> str | None:
    try:
        return path.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return None


# --------------------------------------------------------------------------------------------
# The run's report
# --------------------------------------------------------------------------------------------
def write_run_report(out: Path) -> Path:
    """``out/report.html`` for a run's output folder ``out``: the case's name, formulation
    and status; the error and the warnings of a run that has them, above everything; the
    summary as tables; every PNG of the folder inlined (:func:`figures`), each with a
    caption; an animation linked; ``case.toml``; the folder's files; the code's version (the
    summary's ``pantocat_version``, the source's git commit where there is one) and the time
    written. A missing or unreadable ``summary.json`` is said on the page. Returns the path."""
    out = Path(out)
    summary, why = _read_json(out / "summary.json")
    s: dict = summary or {}
    case_text = _read_text(out / "case.toml")
    name = s.get("case", "(unknown case)")
    status = s.get("status", "unknown")
    formulation = s.get("formulation", "?")
    parts = [
        f"<h1>Run report: {esc(name)}</h1>",
        f'<p class="meta">formulation <strong>{esc(formulation)}</strong> · status '
        f'<span class="status {_status_class(status)}" id="status">{esc(status)}</span>'
        + (
            f" · {esc(number(s.get('speed_kmh')))} km/h · pantograph {esc(s.get('pantograph'))}"
            if "speed_kmh" in s
            else ""
        )
        + "</p>",
    ]
    figs = figures(out)
    animations = [out / n for n in ANIMATIONS if (out / n).is_file()]
    nav = [("summary", "Summary")]
    nav += [("figures", "Figures")] if figs else []
    nav += [("animation", "Animation")] if animations else []
    nav += [("case", "Case"), ("files", "Files"), ("version", "Version")]
    parts.append("<nav>" + "".join(f'<a href="#{a}">{esc(t)}</a>' for a, t in nav) + "</nav>")
    if why is not None:
        parts.append(f'<div class="error" role="alert"><strong>{esc(why)}</strong>: the run '
                     "wrote no summary (still running, killed, or refused).</div>")  # fmt: skip
    if status != "ok" and summary is not None:
        reached = s.get("t_reached")
        parts.append(
            f'<div class="error" role="alert" id="error"><strong>The run {esc(status)}'
            + (f" at t = {esc(number(reached))} s" if reached is not None else "")
            + f".</strong><pre>{esc(s.get('error', '(no error message)'))}</pre>"
            + (
                "<code>timeseries.csv</code> holds the rows recorded."
                if (out / "timeseries.csv").is_file()
                else ""
            )
            + "</div>"
        )
    warnings = s.get("warnings") or []
    if warnings:
        items = "".join(f"<li>{esc(w)}</li>" for w in warnings)
        parts.append(f'<div class="warning" id="warnings"><strong>Warnings</strong><ul>{items}'
                     "</ul></div>")  # fmt: skip
    parts.append(_headline(s))
    parts.append('<h2 id="summary">Summary</h2>')
    parts.append(summary_html(s) if summary is not None else "<p>(no summary)</p>")
    if figs:
        parts.append('<h2 id="figures">Figures</h2>')
        parts += [figure_html(p, _caption(p.name)) for p in figs]
    if animations:
        parts.append('<h2 id="animation">Animation</h2>')
        for a in animations:
            size = size_text(a.stat().st_size)
            parts.append(
                f'<p><a href="{_href(a.name)}"><code>{esc(a.name)}</code></a> ({esc(size)}; '
                "a file beside this report, opened by the browser or a player)</p>"
            )
            if a.suffix in (".mp4", ".webm"):
                parts.append(
                    f'<video controls preload="none" src="{_href(a.name)}" '
                    'style="max-width:100%"></video>'
                )
    parts.append('<h2 id="case">Case</h2>')
    parts.append(
        "<p>The effective case (<code>case.toml</code>; it runs again as a case).</p>"
        f"<pre>{esc(case_text)}</pre>"
        if case_text is not None
        else "<p>(no <code>case.toml</code>)</p>"
    )
    parts.append('<h2 id="files">Files</h2>')
    parts.append("<p>The folder's files when this page was written (links relative to it).</p>")
    parts.append(_files_html(out))
    parts.append('<h2 id="version">Version</h2>')
    parts.append(_version_html(s.get("pantocat_version")))
    return _write(out, _page(f"{name}: {status} (pantocat run)", "\n".join(parts)))


# --------------------------------------------------------------------------------------------
# The sweep's report
# --------------------------------------------------------------------------------------------
def _values_text(values: Sequence, shown: int = 6) -> str:
    """A parameter's values on one line; a long list as its first and last few."""
    vals = [number(v) if not isinstance(v, list | tuple) else str(list(v)) for v in values]
    if len(vals) > 2 * shown:
        vals = [*vals[:shown], "…", *vals[-shown:]]
    return ", ".join(vals)


def _cell_html(text: str) -> str:
    """A results.csv cell: a float shortened as :func:`number` writes it (the exact value as
    the cell's title), other text as it is."""
    try:
        int(text)
        return f'<td class="num">{esc(text)}</td>'
    except ValueError:
        pass
    try:
        value = float(text)
    except ValueError:
        return f'<td class="long">{esc(text)}</td>' if len(text) > 40 else f"<td>{esc(text)}</td>"
    return f'<td class="num" title="{esc(text)}">{esc(number(value))}</td>'


def write_sweep_report(
    out: Path,
    name: str,
    parameters: Mapping[str, Sequence] | None = None,
    *,
    description: str = "",
    settings: Mapping[str, object] | None = None,
    state: str | None = None,
    max_rows: int = SWEEP_ROWS,
) -> Path:
    """``out/report.html`` for a sweep's output folder ``out``: the sweep's ``name``,
    ``description``, swept ``parameters`` (key -> values) and other ``settings`` (shown as
    given); ``state``: a line about a sweep that did not end normally (interrupted, stopped),
    shown above everything; the status counts and the first ``max_rows`` rows of
    ``results.csv`` (with how many there are and a link to the file), each run's id linked to
    its ``run-NNNN/report.html`` where that file exists; every PNG of the folder inlined;
    ``sweep.toml``. Returns the path."""
    out = Path(out)
    parts = [f"<h1>Sweep report: {esc(name)}</h1>"]
    if description:
        parts.append(f'<p class="meta">{esc(description)}</p>')
    if state:
        parts.append(f'<div class="error" role="alert" id="state"><strong>{esc(state)}</strong>'
                     "</div>")  # fmt: skip
    figs = figures(out, ())
    nav = [("parameters", "Parameters"), ("results", "Results")]
    nav += [("figures", "Figures")] if figs else []
    nav += [("sweep", "Sweep file"), ("version", "Version")]
    parts.append("<nav>" + "".join(f'<a href="#{a}">{esc(t)}</a>' for a, t in nav) + "</nav>")

    parts.append('<h2 id="parameters">Parameters</h2>')
    params = dict(parameters or {})
    if params:
        rows = "".join(
            f'<tr><th><code>{esc(k)}</code></th><td class="num">{len(v)}</td>'
            f"<td>{esc(_values_text(v))}</td></tr>"
            for k, v in params.items()
        )
        parts.append(_table(rows, ("parameter", "count", "values")))
    else:
        parts.append("<p>(no swept parameters: one run)</p>")
    if settings:
        rows = "".join(
            f"<tr><th><code>{esc(k)}</code></th><td>{esc(_setting_text(v))}</td></tr>"
            for k, v in settings.items()
        )
        parts.append(_table(rows, ("setting", "value")))

    parts.append('<h2 id="results">Results</h2>')
    parts.append(_results_html(out, max_rows))
    if figs:
        parts.append('<h2 id="figures">Figures</h2>')
        parts += [figure_html(p, _caption(p.name)) for p in figs]
    sweep_text = _read_text(out / "sweep.toml")
    parts.append('<h2 id="sweep">Sweep file</h2>')
    parts.append(
        f"<pre>{esc(sweep_text)}</pre>" if sweep_text is not None else "<p>(no sweep.toml)</p>"
    )
    parts.append('<h2 id="version">Version</h2>')
    parts.append(_version_html(None, run=False))
    return _write(out, _page(f"sweep {name} (pantocat)", "\n".join(parts)))


def _setting_text(value: object) -> str:
    if isinstance(value, Mapping):
        return ", ".join(f"{k} = {_setting_text(v)}" for k, v in value.items()) or "(none)"
    if isinstance(value, list | tuple):
        return ", ".join(_setting_text(v) for v in value) or "(none)"
    return number(value)


def _results_html(out: Path, max_rows: int) -> str:
    """The status counts and the first ``max_rows`` rows of ``results.csv`` (the whole file
    is read once, a row at a time, for the counts)."""
    path = out / "results.csv"
    try:
        fh = open(path, newline="", encoding="utf-8")  # noqa: SIM115 - closed below
    except OSError:
        return "<p>(no <code>results.csv</code> yet)</p>"
    counts: dict[str, int] = {}
    shown: list[list[str]] = []
    with fh:
        reader = csv.reader(fh)
        header = next(reader, [])
        i_status = header.index("status") if "status" in header else None
        i_id = header.index("run_id") if "run_id" in header else None
        total = 0
        for row in reader:
            total += 1
            if i_status is not None and i_status < len(row):
                counts[row[i_status]] = counts.get(row[i_status], 0) + 1
            if len(shown) < max_rows:
                shown.append(row)
    order = ["ok", "failed", "crashed", "pending"]
    order += sorted(k for k in counts if k not in order)
    count_text = ", ".join(
        f'<span data-status="{esc(k)}">{counts.get(k, 0)} {esc(k)}</span>' for k in order
    )
    parts = [f'<p id="counts"><strong>{total} runs</strong>: {count_text}.</p>']
    link = f'<a href="{_href("results.csv")}"><code>results.csv</code></a>'
    if (out / "results.parquet").is_file():
        link += f' (and <a href="{_href("results.parquet")}"><code>results.parquet</code></a>)'
    if total > len(shown):
        parts.append(f'<p id="truncated">The first {len(shown)} of {total} runs; every run is in '
                     f"{link}.</p>")  # fmt: skip
    else:
        parts.append(f"<p>Every run, as in {link}; a run's id links its own report.</p>")
    # shown as run, run_id, status, then the rest in the file's order (the error last)
    first = [header.index(c) for c in ("run", "run_id", "status") if c in header]
    columns = first + [j for j in range(len(header)) if j not in first]
    body = []
    for row in shown:
        cells = []
        for j in columns:
            text = row[j] if j < len(row) else ""
            if j == i_id and text and (out / text / REPORT).is_file():
                cells.append(
                    f'<td class="id"><a class="run" href="{_href(f"{text}/{REPORT}")}">'
                    f"{esc(text)}</a></td>"
                )
            elif j == i_status:
                cells.append(
                    f'<td><span class="status {_status_class(text)}">{esc(text)}</span></td>'
                )
            else:
                cells.append(_cell_html(text))
        body.append(f"<tr>{''.join(cells)}</tr>")
    head = "".join(f"<th><code>{esc(header[j])}</code></th>" for j in columns)
    parts.append(
        f'<div class="scroll"><table id="results-table"><thead><tr>{head}</tr></thead>'
        f"<tbody>{''.join(body)}</tbody></table></div>"
    )
    return "".join(parts)
