"""Runs of a case through the in-process cores (the master's Jacobi loop, one step = dt), for
the studies that compare many runs' statistics without writing each run's files."""

from __future__ import annotations

from master import post


def core_run(eff):
    """The case through the in-process cores (the master's Jacobi loop, one step = dt):
    run_in_process's rows, and the catenary's parameters."""
    from dataclasses import replace

    from fmus.catenary import make_catenary
    from fmus.pantograph.core import TwoMassPantograph
    from master.cosim import run_in_process
    from master.registry import catenary_values, pantograph_values

    cat_params = catenary_values(eff)[1]
    pan_params = pantograph_values(eff, cat_params.dt)[1]
    cat = make_catenary(cat_params)
    pan_params = replace(pan_params, initial_head_displacement=cat.contact_wire_at_pantograph())
    rows = run_in_process(cat, TwoMassPantograph(pan_params, cat_params.dt), eff.simulation.t_end,
                          cat_params.dt)  # fmt: skip
    return rows, cat_params


def window_statistics(rows, dt: float, window) -> dict:
    """The EN 50318 statistics of the filtered contact force of ``rows`` (run_in_process's) over
    ``window``, and the largest uplift at the support there (``uplift_mm``)."""
    t = rows[:, 0]
    stats = post.contact_statistics(rows[:, 1], t, dt, window)["contact_force"]
    sel = post.window_mask(t, dt, window)
    stats["uplift_mm"] = float(rows[sel, 5].max() * 1e3)
    return stats
