"""A dp_hev parameter set from a FASTSim-3 vehicle file (NREL's FASTSim, YAML): what maps onto the series HEV.

FASTSim describes a vehicle by its chassis (mass, drag coefficient and frontal area, rolling-resistance
coefficient, wheel radius, wheelbase), its fuel converter (maximum shaft power, efficiency over the fraction of
that power, idle fuel power), its battery (energy, SoC window) and its electric machine (efficiency over the
fraction of its power). dp_hev's model (docs/model.md §1, §7) takes from it:

* the chassis: ``mass_kg``, ``rolling_resistance_N = c_rr m g``, ``drag_coefficient_N_s2_per_m2 = rho/2 Cd A``
  (air density :data:`AIR_DENSITY_KG_PER_M3`), ``wheel_radius_m``, ``wheelbase_m``;
* the fuel converter as the engine-generator's operating line (``primary_source.model = "table"``): at each
  shaft power ``P`` the fuel rate ``(P / eta_fc(P / P_max) + P_idle) / QHV`` (FASTSim's efficiency linear between its
  points, resampled finely), the electrical output ``Pg = eta_g P`` with a generator efficiency ``eta_g`` that
  FASTSim does not have for these vehicles (an **assumption**, a command option), and ``Pg_max = eta_g P_max``;
* the electric machine (``em``: its peak power and its efficiency over the fraction of that power) as a traction
  motor **map** (``motor.model = "map"``, docs/model.md §8): FASTSim's efficiency depends on the power alone, so the
  loss at a speed and torque is ``|w T| (1/eta - 1)`` motoring and ``|w T| (1 - eta)`` generating with
  ``eta = eta_em(|w T| / P_max)`` (linear between FASTSim's points, its last value beyond them); FASTSim has no
  torque-speed envelope, so the map's envelope is an **assumption**: the base set's motor envelope (its speeds and
  torques) capped at FASTSim's peak power, ``|T| <= min(T_base(w), P_max / w)``; the machine's efficiency is
  FASTSim's from the battery's side, so the inverter's efficiency is set to 1 (it is in the map);
* the battery's SoC window and its energy as ``capacity_C = E / Voc`` at the base set's open-circuit voltage;
* a constant transmission efficiency as the fixed transmission's.

Everything else — the battery's voltage, resistance and current limits, the CVT, the mission limits — stays the
base set's, and the written file says so line by line. Auxiliary loads (``pwr_aux_base_watts``) are not modelled.
A vehicle file without an ``em`` block (a conventional vehicle) keeps the base set's motor.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError

__all__ = ["fastsim_parameter_text", "fastsim_resource_yaml", "fastsim_motor_map", "AIR_DENSITY_KG_PER_M3",
           "RESAMPLE_POINTS", "MOTOR_MAP_SPEED_STEP_RAD_PER_S", "MOTOR_MAP_TORQUE_STEP_N_M"]

#: air density of the drag force's ``rho/2 Cd A`` (sea level, 20 degC; FASTSim's default is the same order)
AIR_DENSITY_KG_PER_M3 = 1.2
#: shaft powers at which FASTSim's efficiency curve is resampled into the fuel table
RESAMPLE_POINTS = 121
#: the imported motor map's node spacing at most (its loss is smooth in the power, bilinear between the nodes)
MOTOR_MAP_SPEED_STEP_RAD_PER_S = 20.0
MOTOR_MAP_TORQUE_STEP_N_M = 10.0


def _load_yaml(path: Path) -> dict:
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{path}: FASTSim vehicle file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read FASTSim vehicle file ({exc})") from None
    return _parse_yaml(text, path)


def _parse_yaml(text: str, path: Path) -> dict:
    """The vehicle mapping of a FASTSim-3 YAML ``text``; ``path`` names it in messages."""
    import yaml
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        where = getattr(exc, "problem_mark", None)
        at = f" at line {where.line + 1}" if where is not None else ""
        raise InputError(f"{path}: malformed YAML{at}") from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: not a FASTSim-3 vehicle file (expected a mapping with pt_type and chassis)")
    return data


def _resource_key(name: str) -> str:
    """A FASTSim resource name as compared: case, ``.yaml`` and spaces versus underscores do not matter."""
    return name.lower().removesuffix(".yaml").replace(" ", "_")


def fastsim_resource_yaml(name: str) -> tuple[str, str, str]:
    """A vehicle FASTSim ships (``fastsim.Vehicle.list_resources()``, e.g. ``2016_TOYOTA_Prius_Two``), as FASTSim-3
    YAML: ``(its resource file name, the YAML text, FASTSim's version)``.

    The name is matched ignoring case, the ``.yaml`` suffix and spaces against underscores. Needs the optional
    ``fastsim`` package (``pip install 'dp_hev[fastsim]'``); a vehicle file needs nothing.

    Raises
    ------
    InputError
        FASTSim not installed, or no vehicle of that name (the message lists FASTSim's vehicles).
    """
    try:
        import fastsim
    except ImportError:
        raise InputError(f"vehicle import fastsim {name}: not a file, and FASTSim (to look up its vehicle "
                         f"{name!r}) is not installed; allowed a FASTSim-3 vehicle .yaml file, or pip install "
                         f"'dp_hev[fastsim]'") from None
    names = [Path(str(r)).name for r in fastsim.Vehicle.list_resources()]
    match = [n for n in names if _resource_key(n) == _resource_key(name)]
    if not match:
        raise InputError(f"vehicle import fastsim {name}: no such file, and FASTSim {fastsim.__version__} ships no vehicle "
                         f"of that name; allowed a .yaml file or one of: {', '.join(n.removesuffix('.yaml') for n in names)}")
    veh = fastsim.Vehicle.from_resource(match[0])
    return match[0], veh.to_yaml(), str(fastsim.__version__)


def _get(d: Any, keys: str, path: Path, allowed: str = "a number > 0"):
    """The value at the dotted ``keys`` of ``d``, a finite number within ``allowed``'s sense (> 0), else one line."""
    cur = d
    for k in keys.split("."):
        if not isinstance(cur, dict) or k not in cur:
            raise InputError(f"{path}: no {keys} (a FASTSim-3 vehicle file has it); allowed {allowed}")
        cur = cur[k]
    if isinstance(cur, bool) or not isinstance(cur, (int, float)) or not np.isfinite(cur) or cur <= 0:
        raise InputError(f"{path}: {keys} = {cur!r}: allowed {allowed}")
    return float(cur)


def _curve(block: dict, path: Path, name: str = "fc", key: str = "eff_interp_from_pwr_out") -> tuple[np.ndarray, np.ndarray]:
    """FASTSim's efficiency over output-power fraction of the block ``name``: the fuel converter's
    (``fc.eff_interp_from_pwr_out``) or the electric machine's (``em.eff_interp_achieved``)."""
    where = f"pt_type.*.{name}.{key}"
    interp = block.get(key)
    def array(x):
        # FASTSim-3's arrays come as ndarray's serde form ({v, dim, data}: its resource files) or as plain lists
        # (what FASTSim 3.1's Vehicle.to_yaml writes)
        return np.asarray(x["data"] if isinstance(x, dict) else x, float)

    try:
        data = interp["data"]
        frac, eff = array(data["grid"][0]), array(data["values"])
    except (KeyError, IndexError, TypeError, ValueError):
        raise InputError(f"{path}: {where}: allowed FASTSim-3's 1-D interpolator (data.grid[0] and data.values, as "
                         f"lists or as {{v, dim, data}})") from None
    strategy = interp.get("strategy", "Linear")
    if strategy != "Linear":
        raise InputError(f"{path}: {where}.strategy = {strategy!r}: allowed 'Linear'")
    if frac.ndim != 1 or frac.shape != eff.shape or frac.size < 2 or not np.all(np.diff(frac) > 0):
        raise InputError(f"{path}: {where}: allowed increasing power fractions with one efficiency each")
    if frac[0] != 0.0 or abs(frac[-1] - 1.0) > 1e-9:
        raise InputError(f"{path}: {where}: power fractions from {frac[0]:g} to {frac[-1]:g}; allowed 0 to 1")
    if not np.all((eff > 0) & (eff < 1)):
        raise InputError(f"{path}: {where}: efficiencies {eff.min():g}-{eff.max():g}; allowed in (0, 1)")
    return frac, eff


def fastsim_motor_map(em: dict, base_set, path: Path):
    """The traction-motor map of FASTSim's electric machine ``em`` (module docstring: loss from its efficiency over
    power fraction, the base set's envelope capped at its peak power).

    Returns
    -------
    (TractionMap, p_max_W, (frac, eff)) : the map, FASTSim's peak power, its efficiency curve.
    """
    from .traction_maps import TractionMap, traction_map_from_dq
    p_max = _get(em, "pwr_out_max_watts", path)
    frac, eff = _curve(em, path, "em", "eff_interp_achieved")
    if base_set.motor.model == "dq":
        ref = traction_map_from_dq(base_set, MOTOR_MAP_SPEED_STEP_RAD_PER_S, MOTOR_MAP_TORQUE_STEP_N_M)
    else:
        ref = base_set.motor.map
    w = np.asarray(ref.speed_rad_per_s, float)
    t_lo, t_hi = ref.envelope()
    with np.errstate(divide="ignore"):
        cap = p_max / w                                  # inf at standstill
    t_max, t_min = np.minimum(t_hi, cap), np.maximum(t_lo, -cap)
    step = MOTOR_MAP_TORQUE_STEP_N_M
    t = np.arange(np.floor(t_min.min() / step), np.ceil(t_max.max() / step) + 1) * step
    # FASTSim's efficiency at each node's power fraction; TractionMap turns it into the loss (motoring and generating)
    e = np.interp(np.minimum(np.abs(w[:, None] * t[None, :]) / p_max, 1.0), frac, eff)
    m = TractionMap(speed_rad_per_s=tuple(w.tolist()), torque_N_m=tuple(t.tolist()),
                    torque_max_N_m=tuple(t_max.tolist()), torque_min_N_m=tuple(t_min.tolist()),
                    efficiency=tuple(tuple(row) for row in e.tolist()))
    return m, p_max, (frac, eff)


def _motor_lines(em: dict, base: str, base_set, path: Path) -> list[str]:
    """The ``[inverter]``, ``[motor]`` and ``[motor.map]`` lines of the imported machine."""
    m, p_max, (frac, eff) = fastsim_motor_map(em, base_set, path)
    vec = lambda xs: "[" + ", ".join(f"{x:.6g}" for x in xs) + "]"
    return ["", "[inverter]",
            "efficiency = 1.0                             # FASTSim's machine efficiency is from the battery's side: "
            "the inverter is in the map",
            "", "[motor]",
            'model = "map"                                # em: efficiency over power fraction as a map '
            "(docs/model.md §8)",
            "", "[motor.map]",
            f"# efficiency at each node: eta = em.eff_interp_achieved(|w T| / {p_max:g} W) (the loss |w T| (1/eta - 1) "
            "motoring, |w T| (1 - eta) generating):",
            "# fractions " + " ".join(f"{x:g}" for x in frac) + ", efficiencies " + " ".join(f"{x:g}" for x in eff),
            f"# envelope: {base}'s motor envelope capped at em.pwr_out_max_watts {p_max:g} W, |T| <= P_max / w "
            "(ASSUMPTION: FASTSim has no torque limit)",
            "speed_rad_per_s = " + vec(m.speed_rad_per_s),
            "torque_N_m = " + vec(m.torque_N_m),
            "torque_max_N_m = " + vec(m.torque_max_N_m),
            "torque_min_N_m = " + vec(m.torque_min_N_m),
            "efficiency = [" + ", ".join(vec(row) for row in m.efficiency) + "]"]


def fastsim_parameter_text(path: str | Path, *, base: str = "series-hev", generator_efficiency: float = 0.93,
                           name: str | None = None, source: str | None = None, vehicle_yaml: str | None = None) -> str:
    """The text of a parameter file that extends ``base`` with what maps from the FASTSim-3 vehicle at ``path``.

    Parameters
    ----------
    path : str or Path
        A FASTSim-3 vehicle YAML file (``pt_type`` HEV, PHEV or conventional: it must have a fuel converter).
    base : str
        The shipped parameter set the file extends (everything FASTSim does not give).
    generator_efficiency : float
        The generator's shaft-to-electrical efficiency, in (0, 1] (FASTSim's vehicles have none for a series
        generator: an assumption the file records).
    name : str, optional
        The set's name (default: the vehicle's FASTSim name, made a file-name-like word).
    source : str, optional
        Where the vehicle file came from, for the written file's header (default: the file's name).
    vehicle_yaml : str, optional
        The vehicle's YAML itself, instead of reading ``path`` (a vehicle FASTSim ships,
        :func:`fastsim_resource_yaml`); ``path`` then only names it in messages.

    Raises
    ------
    InputError
        One line naming the file, the key and what is allowed.
    """
    from .parameters import load_parameters
    path = Path(path)
    if not (0.0 < generator_efficiency <= 1.0):
        raise InputError(f"--generator-efficiency {generator_efficiency!r}: allowed in (0, 1]")
    d = _load_yaml(path) if vehicle_yaml is None else _parse_yaml(vehicle_yaml, path)
    pt = d.get("pt_type")
    if not isinstance(pt, dict) or len(pt) != 1:
        raise InputError(f"{path}: pt_type: allowed one powertrain type (HEV, PHEV, ConventionalVehicle)")
    kind, train = next(iter(pt.items()))
    if not isinstance(train, dict) or not isinstance(train.get("fc"), dict):
        raise InputError(f"{path}: pt_type {kind} has no fuel converter (fc): dp_hev optimises series hybrids, "
                         f"allowed HEV, PHEV or ConventionalVehicle")
    fc = train["fc"]
    base_set = load_parameters(base)
    qhv = base_set.primary_source.fuel_heating_value_J_per_kg
    mass = _get(d, "mass_kilograms", path)
    ch = "chassis"
    cd, area = _get(d, f"{ch}.drag_coef", path), _get(d, f"{ch}.frontal_area_square_meters", path)
    crr, radius = _get(d, f"{ch}.wheel_rr_coef", path), _get(d, f"{ch}.wheel_radius_meters", path)
    wheelbase = _get(d, f"{ch}.wheel_base_meters", path)
    p_max = _get(fc, "pwr_out_max_watts", path)
    idle = fc.get("pwr_idle_fuel_watts", 0.0) or 0.0
    if isinstance(idle, bool) or not isinstance(idle, (int, float)) or not np.isfinite(idle) or idle < 0:
        raise InputError(f"{path}: fc.pwr_idle_fuel_watts = {idle!r}: allowed a number >= 0")
    frac, eff = _curve(fc, path)
    # FASTSim interpolates the efficiency linearly in the power fraction; the fuel power P / eta(P) is then not
    # linear between its points, so it is resampled (plus FASTSim's own points) for dp_hev's linear table
    f = np.union1d(np.linspace(0.0, 1.0, RESAMPLE_POINTS), frac)
    shaft = f * p_max
    fuel_power = np.where(f > 0, shaft / np.interp(f, frac, eff), 0.0) + idle
    fuel = fuel_power / qhv
    if np.any(np.diff(fuel) < 0):
        k = int(np.argmax(np.diff(fuel) < 0))
        raise InputError(f"{path}: fc.eff_interp_from_pwr_out: the fuel power falls from {fuel_power[k]:.6g} W to "
                         f"{fuel_power[k + 1]:.6g} W as the output grows; allowed an efficiency curve whose fuel "
                         f"power does not fall")
    pg = generator_efficiency * shaft
    em = train.get("em") if isinstance(train.get("em"), dict) else None
    lines = [
        f"# dp_hev parameter set imported from the FASTSim-3 vehicle {source or path.name} ({d.get('name', '?')}, "
        f"pt_type {kind})",
        "# by `dp-hev vehicle import fastsim`. What maps onto dp_hev's series HEV is below; everything else is",
        f"# {base}'s (docs/model.md §1): {'the motor, ' if em is None else ''}the battery's voltage, resistance and "
        "current limits,",
        "# the CVT and the mission limits. Not modelled: FASTSim's auxiliary load"
        f" ({d.get('pwr_aux_base_watts', 0)} W).",
        f'extends = "{base}"',
        f'name = "{name or _word(str(d.get("name") or path.stem))}"',
        f'description = "{str(d.get("name") or path.stem)} (FASTSim-3 {kind}): chassis, fuel converter'
        f'{"" if em is None else ", electric machine"} imported, the rest {base}"',
        "",
        "[vehicle]",
        f"mass_kg = {mass!r}                             # mass_kilograms",
        f"rolling_resistance_N = {crr * mass * base_set.vehicle.gravity_m_per_s2:.6g}           "
        f"# wheel_rr_coef {crr:g} x m g",
        f"drag_coefficient_N_s2_per_m2 = {0.5 * AIR_DENSITY_KG_PER_M3 * cd * area:.6g}    "
        f"# rho/2 Cd A: drag_coef {cd:g} x frontal area {area:g} m^2, air {AIR_DENSITY_KG_PER_M3:g} kg/m^3 (ASSUMPTION)",
        f"wheel_radius_m = {radius!r}                      # wheel_radius_meters",
        f"wheelbase_m = {wheelbase!r}                          # wheel_base_meters",
        "",
        "[primary_source]",
        'model = "table"                                # the fuel converter as an operating line (docs/model.md §7)',
        f"generator_power_max_W = {pg[-1]:.6g}               # eta_g x fc.pwr_out_max_watts {p_max:g} W",
        "",
        "[primary_source.fuel_table]",
        f"# fuel rate = (P / eta_fc(P / Pmax) + pwr_idle_fuel_watts {idle:g} W) / QHV {qhv:g} J/kg at shaft power P;",
        f"# electrical power = eta_g P with eta_g = {generator_efficiency:g} (ASSUMPTION: FASTSim has no series generator)",
        "electrical_power_W = [" + ", ".join(f"{x:.8g}" for x in pg) + "]",
        "fuel_rate_kg_per_s = [" + ", ".join(f"{x:.8g}" for x in fuel) + "]",
    ]
    res = train.get("res")
    if isinstance(res, dict) and res.get("energy_capacity_joules"):
        energy = _get(res, "energy_capacity_joules", path)
        voc = base_set.battery.open_circuit_voltage_V
        lo, hi = res.get("min_soc"), res.get("max_soc")
        lines += ["", "[battery]",
                  f"capacity_C = {energy / voc:.6g}                   # energy_capacity_joules {energy:g} J / Voc {voc:g} V "
                  f"({base}'s voltage)"]
        if isinstance(lo, (int, float)) and isinstance(hi, (int, float)) and 0 <= lo < hi <= 1:
            lines += [f"soc_min = {float(lo)!r}                         # min_soc",
                      f"soc_max = {float(hi)!r}                         # max_soc"]
    tr = train.get("transmission")
    if isinstance(tr, dict) and isinstance(tr.get("eff_interp"), (int, float)) and not isinstance(tr["eff_interp"], bool):
        lines += ["", "[transmission]", f"ft_efficiency = {float(tr['eff_interp'])!r}                 # transmission.eff_interp"]
    if em is not None:
        lines += _motor_lines(em, base, base_set, path)
    return "\n".join(_aligned(line) for line in lines) + "\n"


def _aligned(line: str, column: int = 45) -> str:
    """``key = value    # comment`` with the comments in one column (as the shipped files are written)."""
    if line.startswith("#") or "  # " not in line:
        return line
    code, _, comment = line.partition("  # ")
    code = code.rstrip()
    return f"{code:<{column - 1}} # {comment.strip()}"


def _word(text: str) -> str:
    out = "".join(ch.lower() if ch.isalnum() else "-" for ch in text).strip("-")
    while "--" in out:
        out = out.replace("--", "-")
    return out or "fastsim-vehicle"
