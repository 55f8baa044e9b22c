"""Cases: TOML files in layers (built-in defaults, the case file, ``--set key=value``).

A case has three tables::

    name = "thesis-tc1"
    description = "..."
    [simulation]   t_end, step (communication step = catenary dt by default), output_interval,
                   coupling ("jacobi" | "gauss-seidel"), analysis_window = [t0, t1],
                   fields_interval, snapshot_time
    [catenary]     catenary FMU parameters by name (formulation, speed_kmh, spans,
                   contact_wire.tension, ...), plus dropper_positions / dropper_lengths lists
    [pantograph]   model ("2mass", "3mass" or the path of any FMU with the interface),
                   parameter_set (built-in models), FMU parameters by name (static_uplift,
                   head.mass, ...), and [pantograph.variables] to map a foreign FMU's names

Unknown tables or simulation keys are errors naming the key and the valid ones; catenary and
pantograph keys are checked against the FMU's own variables when the run starts.
"""

from __future__ import annotations

import copy
import math
import tomllib
from importlib import resources
from pathlib import Path

from master.errors import CaseError

CASES_PACKAGE = "master.cases"

SIMULATION_DEFAULTS = {
    "t_end": 10.0,
    "step": 0.0,  # 0: the catenary's dt
    "output_interval": 0.0,  # 0: every communication step
    "coupling": "jacobi",
    "analysis_window": [],  # empty: [min(2 s, t_end / 5), t_end]
    "fields_interval": 0.1,
    "snapshot_time": 0.7,  # the thesis's Fig. 4.1/4.2 instant
    "cutoff_hz": 20.0,
}
COUPLINGS = ("jacobi", "gauss-seidel")
TOP_KEYS = {"name", "description", "simulation", "catenary", "pantograph"}


def builtin_cases() -> dict[str, str]:
    """Built-in case name -> its one-line description."""
    out = {}
    for entry in sorted(resources.files(CASES_PACKAGE).iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".toml"):
            data = tomllib.loads(entry.read_text())
            out[entry.name[:-5]] = data.get("description", "")
    return out


def _flatten(table: dict, prefix: str = "") -> dict:
    """Nested TOML tables -> dotted names (``contact_wire.tension``), except ``variables``."""
    out = {}
    for k, v in table.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and key != "variables":
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


def parse_value(text: str):
    """A --set value: TOML syntax (numbers, true/false, "strings", [lists]), else a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def load_case(case: str | Path | None, overrides: list[str] | None = None) -> dict:
    """The effective case: defaults, then the case (built-in name or TOML path), then
    ``overrides`` ("table.key=value")."""
    name = case or "thesis-tc1"
    path = Path(name)
    if path.suffix == ".toml" and path.exists():
        text = path.read_text()
    elif path.suffix == ".toml":
        raise CaseError(f"case file {str(path)!r} does not exist")
    else:
        cases = builtin_cases()
        if name not in cases:
            raise CaseError(f"unknown case {name!r}; built-in cases: {', '.join(cases)} "
                            "(or give the path of a .toml case file)")
        text = resources.files(CASES_PACKAGE).joinpath(f"{name}.toml").read_text()
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise CaseError(f"case {name!r} is not valid TOML: {err}") from None
    unknown = set(data) - TOP_KEYS
    if unknown:
        raise CaseError(f"unknown key(s) {', '.join(sorted(unknown))} in case {name!r}; valid "
                        f"top-level keys: {', '.join(sorted(TOP_KEYS))}")
    eff = {
        "name": data.get("name", path.stem if path.suffix == ".toml" else name),
        "description": data.get("description", ""),
        "simulation": copy.deepcopy(SIMULATION_DEFAULTS),
        "catenary": {},
        "pantograph": {"model": "2mass", "parameter_set": "en50318", "variables": {}},
    }
    sim = data.get("simulation", {})
    for k in sim:
        if k not in SIMULATION_DEFAULTS:
            raise CaseError(f"unknown simulation key {k!r}; valid: "
                            f"{', '.join(SIMULATION_DEFAULTS)}")
    eff["simulation"].update(sim)
    eff["catenary"].update(_flatten(data.get("catenary", {})))
    eff["pantograph"].update(_flatten(data.get("pantograph", {})))
    for item in overrides or []:
        apply_override(eff, item)
    validate_simulation(eff)
    return eff


def apply_override(eff: dict, item: str) -> None:
    """Apply one ``table.key=value`` (``simulation.t_end=5``, ``catenary.speed_kmh=300``,
    ``pantograph.static_uplift=260``)."""
    if "=" not in item:
        raise CaseError(f"--set {item!r} needs the form table.key=value, e.g. "
                        "catenary.speed_kmh=300")
    key, _, text = item.partition("=")
    key = key.strip()
    table, _, sub = key.partition(".")
    if table not in ("simulation", "catenary", "pantograph") or not sub:
        raise CaseError(f"--set key {key!r} must start with simulation., catenary. or "
                        "pantograph. (e.g. catenary.speed_kmh=300)")
    if table == "simulation" and sub not in SIMULATION_DEFAULTS:
        raise CaseError(f"unknown simulation key {sub!r}; valid: {', '.join(SIMULATION_DEFAULTS)}")
    value = parse_value(text.strip())
    if table == "pantograph" and sub.startswith("variables."):
        eff["pantograph"].setdefault("variables", {})[sub.split(".", 1)[1]] = value
    else:
        eff[table][sub] = value


def _number(key, value, positive=True):
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise CaseError(f"simulation.{key} = {value!r} must be a finite number")
    if positive and value <= 0:
        raise CaseError(f"simulation.{key} = {value!r} must be > 0")
    return float(value)


def validate_simulation(eff: dict) -> None:
    sim = eff["simulation"]
    sim["t_end"] = _number("t_end", sim["t_end"])
    for k in ("step", "output_interval"):
        sim[k] = _number(k, sim[k], positive=False)
        if sim[k] < 0:
            raise CaseError(f"simulation.{k} = {sim[k]!r} must be >= 0 (0 = default)")
    sim["fields_interval"] = _number("fields_interval", sim["fields_interval"], positive=False)
    sim["cutoff_hz"] = _number("cutoff_hz", sim["cutoff_hz"])
    sim["snapshot_time"] = _number("snapshot_time", sim["snapshot_time"], positive=False)
    if sim["coupling"] not in COUPLINGS:
        raise CaseError(f"simulation.coupling = {sim['coupling']!r}; valid: "
                        f"{', '.join(COUPLINGS)}")
    win = sim["analysis_window"]
    if win:
        if (not isinstance(win, list) or len(win) != 2
                or not all(isinstance(x, int | float) for x in win)):
            raise CaseError(f"simulation.analysis_window = {win!r} must be [t0, t1] in seconds")
        if not 0 <= win[0] < win[1] <= sim["t_end"] + 1e-9:
            raise CaseError(f"simulation.analysis_window = {win!r} must satisfy 0 <= t0 < t1 <= "
                            f"t_end = {sim['t_end']:g} s")


def analysis_window(eff: dict) -> tuple[float, float]:
    sim = eff["simulation"]
    if sim["analysis_window"]:
        return float(sim["analysis_window"][0]), float(sim["analysis_window"][1])
    return min(2.0, sim["t_end"] / 5), sim["t_end"]


def write_case(eff: dict, path: Path) -> None:
    """Write the effective case as TOML next to the results."""
    import tomli_w

    data = copy.deepcopy(eff)
    data["pantograph"] = {k: v for k, v in data["pantograph"].items() if k != "variables"}
    if eff["pantograph"].get("variables"):
        data["pantograph"]["variables"] = dict(eff["pantograph"]["variables"])
    path.write_text(tomli_w.dumps(data))
