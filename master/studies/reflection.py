"""``python -m master reflection``: reflection coefficient of the SS boundaries against
wavenumber (section 2.3 of the thesis: first-order ABCs absorb only low wavenumbers).

For each wire (undamped, so that only the boundary takes energy out) a one-directional wave
packet of carrier wavenumber omega_x dx travels to the rear (left) or front (right) boundary and
back; R = amplitude left after the packet has gone / initial amplitude. Held ('pinned') ends,
for comparison, reflect everything. Writes reflection.json and reflection.png.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from master.errors import CaseError
from master.files import check_creatable, make_folder, write_json
from master.post import plots


def reflection_study(
    out: Path, speed_kmh: float = 250.0, dx: float = 0.4, dt: float = 7e-4, thetas=None
) -> dict:
    check_creatable(out, "output folder")  # refused before any work; made at the first write
    from fmus.catenary import CatenaryParams, make_catenary
    from fmus.catenary.params import WireParams, carrier_wire_default, contact_wire_default
    from fmus.catenary.waves import reflection_table

    try:  # the SS's own checks of the speed and the grid (finite, >= 0, the wave speed, dt)
        make_catenary(CatenaryParams(formulation="SS", speed_kmh=speed_kmh, dx=dx, dt=dt))
    except ValueError as err:
        raise CaseError(f"the SS at {speed_kmh:g} km/h: {err}") from None
    thetas = np.linspace(0.05, 2.0, 14) if thetas is None else np.asarray(thetas)
    v = speed_kmh / 3.6
    result: dict[str, Any] = {"speed_kmh": speed_kmh, "dx": dx, "dt": dt, "wires": {}}
    for w in (carrier_wire_default(), contact_wire_default()):
        undamped = WireParams(w.mass_per_length, w.tension, w.bending_stiffness, 0.0, w.name)
        result["wires"][w.name] = reflection_table(undamped, v, dx, dt, thetas)
    make_folder(out)
    write_json(out / "reflection.json", result)
    _plot(out / "reflection.png", result)
    return result


def _plot(path: Path, result: dict):
    fig, ax = plots.new_axes((8, 4.5))
    styles = {"carrier_wire": "-", "contact_wire": "--"}
    for name, tab in result["wires"].items():
        for key, color in (("left_abc", "C0"), ("right_abc", "C1"), ("right_pinned", "C7")):
            ax.plot(
                tab["theta"],
                tab[key],
                styles[name],
                color=color,
                marker="o",
                ms=3,
                label=f"{name}, {key.replace('_', ' ')}",
            )
    ax.set_xlabel(r"wavenumber $\omega_x \Delta x$ [rad]")
    ax.set_ylabel("reflection coefficient |R| [-]")
    ax.set_title(
        f"SS boundaries at {result['speed_kmh']:g} km/h, dx = {result['dx']:g} m, "
        f"dt = {result['dt']:g} s"
    )
    ax.set_yscale("log")
    ax.legend(fontsize=7, ncol=2)
    plots.save(fig, ax, path, legend=None, tight=True, grid="both")


# --------------------------------------------------------------------------------------------
# The command: python -m master reflection (master.cli's table names this module)
# --------------------------------------------------------------------------------------------
def reflection_arguments(parser) -> None:
    parser.add_argument("--out", default="runs/reflection")
    parser.add_argument("--speed-kmh", type=float, default=250.0)


def reflection_main(args) -> int:
    out = Path(args.out)
    res = reflection_study(out, speed_kmh=args.speed_kmh)
    for name, tab in res["wires"].items():
        print(f"{name}: theta " + " ".join(f"{t:.2f}" for t in tab["theta"]))
        for key in ("left_abc", "right_abc", "right_pinned"):
            print(f"  {key:<13}" + " ".join(f"{r:.3f}" for r in tab[key]))
    print(f"results in {out}/ (reflection.json, reflection.png)")
    return 0
