"""One run of a case through the FMUs: set-up, the co-simulation, and the output folder.

Output folder (default ``runs/<case>``):

- ``timeseries.csv``: time [s], contact_force [N] (raw), contact_force_filtered [N] (zero-phase
  low-pass, ``cutoff_hz``), head_displacement [m], head_velocity [m/s],
  contact_wire_displacement [m], uplift_at_support [m], pantograph_x [m], dropper_1..n [N]
  (droppers of the span under the pantograph). Written while the run goes (the writer worker
  follows ``timeseries.raw``, the rows the loop appends), so a run that fails or is killed
  keeps what it computed; the filtered column is added when the run ends.
- ``fields.csv``: both wires every ``fields_interval`` s (written by the catenary FMU).
- ``summary.json``: statistics over the analysis window (see README), wall time, real-time
  factor, the processes' peak memory; ``case.toml``: the effective case; PNG plots.

The post-processing runs in two worker processes forked at the start (master/post/pipeline.py):
the stats worker (scipy.signal: filter, statistics, PSD) and the writer worker (matplotlib:
the CSV and the plots); ``parallel=False`` or ``PANTOCAT_RUN_WORKERS=0`` does the same in
this process.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from master import __version__
from master.case import Case, write_case
from master.cosim import CoSimSetup, run_fmus
from master.errors import CaseError, CoSimError
from master.files import RawRecorder, read_raw, read_raw_band
from master.registry import (
    BUILTIN_PANTOGRAPHS,
    catenary_values,
    ensure_fmus,
    pantograph_values,
)


def run_case(eff: Case, out: Path, pantograph: str | None = None, quiet: bool = False,
             catenary_fmu: Path | None = None, parallel: bool = True) -> dict:
    """Run the effective case ``eff`` into the folder ``out``; return the summary.
    ``catenary_fmu``: that catenary FMU instead of the built one (an SSP package's).
    ``parallel``: post-process in worker processes that overlap the run (master/post/pipeline.py);
    False does the same in this process (same files)."""
    from master.post import pipeline

    sim = eff.simulation
    if pantograph:
        eff.pantograph.model = pantograph
    # forked first: the workers import scipy.signal and matplotlib while this process sets up
    stats_w, writer_w = pipeline.start_workers(parallel)
    pipeline.TRACE("workers started")
    try:
        return _run_case(eff, out, sim, quiet, catenary_fmu, stats_w, writer_w)
    finally:
        stats_w.close()
        writer_w.close()


def _run_case(eff, out, sim, quiet, catenary_fmu, stats_w, writer_w) -> dict:
    from master.post import pipeline

    cat_values, cat_params = catenary_values(eff)
    step = sim.step or cat_params.dt
    if abs(round(step / cat_params.dt) * cat_params.dt - step) > 1e-9 * step:
        raise CaseError(f"simulation.step = {step:g} s must be a whole multiple of the catenary "
                        f"dt = {cat_params.dt:g} s")
    pan_values, _ = pantograph_values(eff, step)
    model = eff.pantograph.model
    names = ["catenary.fmu"] + ([BUILTIN_PANTOGRAPHS[model]] if model in BUILTIN_PANTOGRAPHS
                                else [])
    if model not in BUILTIN_PANTOGRAPHS and not Path(model).exists():
        builtin = sorted(k for k in BUILTIN_PANTOGRAPHS if not k.startswith("pantograph_"))
        raise CaseError(f"pantograph {model!r} is neither a built-in model "
                        f"({', '.join(builtin)}) nor an existing FMU file")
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
    names_ts = ["time", "contact_force", "head_displacement", "head_velocity",
                "contact_wire_displacement", "uplift_at_support", "pantograph_x"] + [
        f"dropper_{i}" for i in range(1, n_drop + 1)]
    setup = CoSimSetup(
        catenary_fmu=paths["catenary.fmu"], pantograph_fmu=pan_path,
        catenary_values=cat_values, pantograph_values=pan_values, t_end=sim.t_end,
        step=step, record_every=record_every, coupling=sim.coupling,
        head_name=eff.pantograph.variable("head_displacement"),
        velocity_name=eff.pantograph.variable("head_velocity"),
        force_name=eff.pantograph.variable("contact_force"), dropper_count=n_drop)
    n_steps = int(round(sim.t_end / step))
    ts_path = out / "timeseries.csv"
    raw_path = out / "timeseries.raw"
    bar = None
    if not quiet:
        from tqdm import tqdm

        bar = tqdm(total=n_steps, unit="step", delay=1.0, disable=not sys.stderr.isatty(),
                   desc=eff.name, mininterval=0.5)
    last = [0]

    def progress(k):
        if bar is not None and k - last[0] >= 500:
            bar.update(k - last[0])
            last[0] = k

    status, error, timing = "ok", None, None
    recorder = RawRecorder(raw_path, len(names_ts))
    # the writer worker writes timeseries.csv from the raw stream while the run goes
    writer_w.submit(pipeline.stream_csv, str(ts_path), names_ts, str(raw_path), with_stop=True)
    pipeline.TRACE("run starts")
    try:
        timing = run_fmus(setup, recorder.record, progress, record_block=recorder.record_block)
    except CoSimError as err:
        status, error = "failed", str(err)
    except KeyboardInterrupt:
        status, error = "interrupted", "interrupted by the user (Ctrl-C)"
    finally:
        recorder.close()
        if bar is not None:
            bar.close()
    pipeline.TRACE("run ends")
    stats_w.release()
    writer_w.release()
    win = eff.window
    dt_rec = step * record_every
    filtered_path = out / "timeseries.filtered.raw"
    if status == "ok":
        stats_w.submit(pipeline.summarize, str(raw_path), len(names_ts), win, dt_rec,
                       sim.cutoff_hz, str(filtered_path))
        n_rows = n_steps // record_every + 1
        fields_file = str(fields) if sim.fields_interval > 0 else None
        if n_rows <= pipeline.PLOT_SAMPLES:
            t_head = read_raw(raw_path, len(names_ts), [0, 2])
            writer_w.submit(pipeline.plot_head_and_wires, str(out), t_head[:, 0], t_head[:, 1],
                           fields_file, sim.snapshot_time, eff.name)
        else:  # a long record: its range per bin (as summarize does for the force)
            size = n_rows // (pipeline.PLOT_SAMPLES // 10)
            first, lo, hi = read_raw_band(raw_path, len(names_ts), 2, size)
            mid = (first + 0.5 * size) * dt_rec
            writer_w.submit(pipeline.plot_head_and_wires, str(out), None, None, fields_file,
                           sim.snapshot_time, eff.name, (mid, lo, hi, size * dt_rec))
    else:
        writer_w.submit(len, ())  # any message ends the stream job
    streamed = writer_w.result()  # timeseries.csv is complete now (the next job ended it)
    summary = {"pantocat_version": __version__, "case": eff.name,
               "formulation": cat_params.formulation,
               "speed_kmh": cat_params.speed_kmh, "dt": step, "t_end": sim.t_end,
               "steps": n_steps, "pantograph": model, "coupling": sim.coupling,
               "status": status}
    if status != "ok":
        summary["error"] = error
        summary["t_reached"] = streamed["t_last"] or 0.0
        (out / "summary.json").write_text(json.dumps(summary, indent=2))
        raw_path.unlink(missing_ok=True)
        if status == "interrupted":
            raise KeyboardInterrupt
        raise CoSimError(f"{error} (the time series up to t = {summary['t_reached']:.4g} s is "
                         f"in {ts_path})")
    numbers = stats_w.result()
    raw_path.unlink(missing_ok=True)
    plot = numbers.pop("plot")
    writer_w.submit(pipeline.add_filtered_column_from, str(ts_path), str(filtered_path))
    writer_w.submit(pipeline.plot_force_and_psd, str(out), plot, win, eff.name)
    rss = {"master": pipeline.peak_rss_mib(), "stats": numbers.pop("peak_rss_mib")}
    summary.update({
        "wall_time_s": timing["wall_time_s"],
        "realtime_factor": sim.t_end / timing["wall_time_s"],
        "analysis_window_s": list(win),
        **numbers,
    })
    writer_w.result()  # head displacement and wires
    writer_w.result()  # the filtered column
    rss["writer"] = writer_w.result()
    summary["peak_rss_mib"] = rss
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    pipeline.TRACE("summary written")
    return summary
