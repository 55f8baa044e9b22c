"""One run of a case through the FMUs: set-up, the co-simulation, and the output folder.

Output folder (default ``runs/<case>``):

- ``timeseries.csv``: time [s], contact_force [N] (raw), contact_force_filtered [N] (zero-phase
  low-pass, ``cutoff_hz``), head_displacement [m], head_velocity [m/s],
  contact_wire_displacement [m], uplift_at_support [m], pantograph_x [m], dropper_1..n [N]
  (droppers of the span under the pantograph). Written while the run goes (the writer worker
  follows ``timeseries.raw``, the rows the loop appends), so a run that fails or is killed
  keeps what it computed; the filtered column is added when the run ends. (Without the
  workers the CSV is written from the raw file when the run ends or fails.)
- ``fields.csv``: both wires every ``fields_interval`` s (written by the catenary FMU).
- ``summary.json``: statistics over the analysis window (docs/cases.md), wall time, real-time
  factor, the processes' peak memory; ``case.toml``: the effective case; PNG plots.

The post-processing runs in two worker processes started at the start (master/post/pipeline.py):
the stats worker (scipy.signal: filter, statistics, PSD) and the writer worker (matplotlib:
the CSV and the plots); ``post_workers=False`` (``run --no-post-workers``) does the same in
this process.
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path
from typing import Any

from master import __version__
from master.case import Case, write_case
from master.cosim import CoSimSetup, run_fmus
from master.cosim.engine import row_names
from master.errors import CaseError, CoSimError
from master.files import RawRecorder, read_raw, read_raw_band, write_json
from master.registry import (
    BUILTIN_PANTOGRAPHS,
    catenary_values,
    ensure_fmus,
    pantograph_values,
)

log = logging.getLogger(__name__)


def run_case(
    eff: Case,
    out: Path,
    pantograph: str | None = None,
    quiet: bool = False,
    catenary_fmu: Path | None = None,
    post_workers: bool = True,
) -> dict:
    """Run the effective case ``eff`` into the folder ``out``; return the summary.
    ``catenary_fmu``: that catenary FMU instead of the built one (an SSP package's).
    ``post_workers``: post-process in two worker processes that overlap the run
    (master/post/pipeline.py); False does the same in this process (same files): for callers
    that fill the cores already, such as a sweep's runs."""
    from master.post import pipeline

    sim = eff.simulation
    if pantograph:
        eff.pantograph.model = pantograph
    # first: the workers import scipy.signal and matplotlib while this process sets up
    post = pipeline.start(post_workers)
    log.info(
        "post-processing %s",
        "in two worker processes" if isinstance(post, pipeline.PostWorkers) else "in this process",
    )
    try:
        return _run_case(eff, out, sim, quiet, catenary_fmu, post)
    finally:
        post.close()


def _run_case(eff, out, sim, quiet, catenary_fmu, post) -> dict:
    from master.post import pipeline

    cat_values, cat_params = catenary_values(eff)
    step = sim.step or cat_params.dt
    if abs(round(step / cat_params.dt) * cat_params.dt - step) > 1e-9 * step:
        raise CaseError(
            f"simulation.step = {step:g} s must be a whole multiple of the catenary "
            f"dt = {cat_params.dt:g} s"
        )
    pan_values, _ = pantograph_values(eff, step)
    model = eff.pantograph.model
    names = ["catenary.fmu"] + (
        [BUILTIN_PANTOGRAPHS[model]] if model in BUILTIN_PANTOGRAPHS else []
    )
    if model not in BUILTIN_PANTOGRAPHS and not Path(model).exists():
        builtin = sorted(k for k in BUILTIN_PANTOGRAPHS if not k.startswith("pantograph_"))
        raise CaseError(
            f"pantograph {model!r} is neither a built-in model "
            f"({', '.join(builtin)}) nor an existing FMU file"
        )
    if catenary_fmu is not None:
        names = names[1:]
    paths = ensure_fmus(names) if names else {}
    if catenary_fmu is not None:
        paths["catenary.fmu"] = Path(catenary_fmu)
    pan_path = paths[BUILTIN_PANTOGRAPHS[model]] if model in BUILTIN_PANTOGRAPHS else Path(model)

    out.mkdir(parents=True, exist_ok=True)
    write_case(eff, out / "case.toml")
    record_every = max(1, round(sim.output_interval / step)) if sim.output_interval else 1
    n_drop = cat_values.get("droppers.count", len(cat_params.dropper_positions))
    cat_values = dict(cat_values)
    fields = out / "fields.csv"
    if sim.fields_interval > 0:
        cat_values["fields_file"] = str(fields.resolve())
        cat_values["fields_interval"] = sim.fields_interval
    names_ts = row_names(n_drop)
    setup = CoSimSetup(
        catenary_fmu=paths["catenary.fmu"],
        pantograph_fmu=pan_path,
        catenary_values=cat_values,
        pantograph_values=pan_values,
        t_end=sim.t_end,
        step=step,
        record_every=record_every,
        coupling=sim.coupling,
        head_name=eff.pantograph.variable("head_displacement"),
        velocity_name=eff.pantograph.variable("head_velocity"),
        force_name=eff.pantograph.variable("contact_force"),
        dropper_count=n_drop,
    )
    n_steps = int(round(sim.t_end / step))
    ts_path = out / "timeseries.csv"
    raw_path = out / "timeseries.raw"
    bar = None
    if not quiet:
        from tqdm import tqdm

        bar = tqdm(
            total=n_steps,
            unit="step",
            delay=1.0,
            disable=not sys.stderr.isatty(),
            desc=eff.name,
            mininterval=0.5,
        )
    last = [0]

    def progress(k):
        if bar is not None and k - last[0] >= 500:
            bar.update(k - last[0])
            last[0] = k

    status, error, timing = "ok", None, None
    recorder = RawRecorder(raw_path, len(names_ts))
    # the writer worker writes timeseries.csv from the raw stream while the run goes
    post.start_stream(str(ts_path), names_ts, str(raw_path))
    try:
        log.info("run starts")
        timing = run_fmus(setup, recorder.record, progress, record_block=recorder.record_block)
    except CoSimError as err:
        status, error = "failed", str(err)
    except KeyboardInterrupt:
        status, error = "interrupted", "interrupted by the user (Ctrl-C)"
    finally:
        recorder.close()
        if bar is not None:
            bar.close()
    log.info("run ends: %s", status)
    stream = post.end_stream()  # the CSV gets the rest of the raw file and closes
    summary = {
        "pantocat_version": __version__,
        "case": eff.name,
        "formulation": cat_params.formulation,
        "speed_kmh": cat_params.speed_kmh,
        "dt": step,
        "t_end": sim.t_end,
        "steps": n_steps,
        "pantograph": model,
        "coupling": sim.coupling,
        "status": status,
    }
    if status != "ok":
        streamed = post.result(stream)  # timeseries.csv holds every row recorded
        summary["error"] = error
        summary["t_reached"] = streamed["t_last"] or 0.0
        write_json(out / "summary.json", summary)
        raw_path.unlink(missing_ok=True)
        if status == "interrupted":
            raise KeyboardInterrupt
        raise CoSimError(
            f"{error} (the time series up to t = {summary['t_reached']:.4g} s is in {ts_path})"
        )

    win = eff.window
    dt_rec = step * record_every
    filtered_path = out / "timeseries.filtered.raw"
    stats = post.submit(
        "stats",
        pipeline.summarize,
        str(raw_path),
        len(names_ts),
        win,
        dt_rec,
        sim.cutoff_hz,
        str(filtered_path),
    )
    # the head displacement for its plot, read here while the stats worker reads its columns
    n_rows = n_steps // record_every + 1
    fields_file = str(fields) if sim.fields_interval > 0 else None
    if n_rows <= pipeline.PLOT_SAMPLES:
        t_head = read_raw(raw_path, len(names_ts), [0, 2])
        head: dict[str, Any] = dict(t=t_head[:, 0], head=t_head[:, 1], band=None)
    else:  # a long record: its range per bin (as summarize does for the force)
        size = n_rows // (pipeline.PLOT_SAMPLES // 10)
        first, lo, hi = read_raw_band(raw_path, len(names_ts), 2, size)
        head = dict(t=None, head=None, band=((first + 0.5 * size) * dt_rec, lo, hi, size * dt_rec))
    head_plot = post.submit(
        "writer",
        pipeline.plot_head_and_wires,
        str(out),
        head["t"],
        head["head"],
        fields_file,
        sim.snapshot_time,
        eff.name,
        head["band"],
    )
    numbers = post.result(stats)
    streamed = post.result(stream)
    raw_path.unlink(missing_ok=True)
    column = post.submit(
        "writer", pipeline.add_filtered_column_from, str(ts_path), str(filtered_path)
    )
    plots = post.submit(
        "writer", pipeline.plot_force_and_psd, str(out), numbers.plot, win, eff.name
    )
    assert timing is not None  # the run ended ok
    summary.update(
        {
            "wall_time_s": timing["wall_time_s"],
            "realtime_factor": sim.t_end / timing["wall_time_s"],
            "analysis_window_s": list(win),
            **numbers.numbers,
        }
    )
    post.result(head_plot)
    post.result(column)
    summary["peak_rss_mib"] = {
        "master": pipeline.peak_rss_mib(),
        "stats": numbers.peak_rss_mib,
        "writer": post.result(plots),
    }
    write_json(out / "summary.json", summary)
    log.info("summary written: %d rows in timeseries.csv", streamed["rows"])
    return summary
