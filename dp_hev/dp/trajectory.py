"""The rolled-out trajectory as an ``xarray.Dataset`` (docs/model.md §1 quantities, SI, CF-style attributes).

Two dimensions: ``distance`` (the K+1 stage boundaries: states such as time, speed, SoC, cumulative
fuel) and ``segment`` (the K stages, coordinate = midpoint distance: controls, powers, motor operating
point and the per-component energy losses of that stage, in J).
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from .discretisation import Discretisation
from .rollout_kernels import DETAIL_NAMES, N_DETAILS, stage_details

__all__ = ["build_trajectory", "stage_arrays", "LOSS_COMPONENTS", "summarise", "variable_attrs"]

#: Energy-loss components, in the order of the power flow.
LOSS_COMPONENTS = ("primary", "rectifier", "battery", "dcdc", "inverter", "motor", "transmission", "brake",
                   "aerodynamic", "rolling")

_META = {
    "time": ("s", "time"),
    "distance": ("m", "distance driven"),
    "speed": ("m/s", "vehicle speed"),
    "soc": ("1", "battery state of charge"),
    "fuel_mass": ("kg", "cumulative fuel mass"),
    "curvature": ("1/m", "road curvature (smoothed, signed)"),
    "ratio_node": ("1", "CVT ratio state at the stage boundary"),
    "speed_limit": ("m/s", "lowest legal speed limit over the stage"),
    "dwell_time": ("s", "time waited at an intermediate stop at this node (engine idling)"),
    "segment_curvature": ("1/m", "largest |curvature| over the stage"),
    "ratio": ("1", "operating transmission ratio"),
    "stage_time": ("s", "stage duration"),
    "acceleration": ("m/s2", "longitudinal acceleration"),
    "generator_power": ("W", "generator power Pg"),
    "rectifier_power": ("W", "rectifier output power Pr"),
    "battery_power": ("W", "battery power at the DC link Pb"),
    "battery_low_side_power": ("W", "battery terminal power Pbl"),
    "battery_current": ("A", "battery current (discharge > 0)"),
    "dc_link_power": ("W", "inverter DC-side power Pr + Pb"),
    "motor_electric_power": ("W", "motor electrical power Pe"),
    "motor_speed": ("rad/s", "motor speed"),
    "motor_current": ("A", "motor q-axis current (NaN with a motor map: a map has no current)"),
    "motor_d_current": ("A", "motor d-axis current (< 0 where the field is weakened; 0 with id = 0)"),
    "engine_on": ("1", "engine running in the stage (1) or stopped (0, start/stop)"),
    "dwell_engine_on": ("1", "engine idling through the dwell of an intermediate stop (1) or stopped (0, start/stop)"),
    "engine_start": ("1", "engine starts charged to the stage (the start penalty is in its fuel); the last stage "
                     "also carries the restart a mission ending with the engine stopped owes"),
    "motor_torque": ("N m", "motor shaft torque (motoring > 0)"),
    "motor_power": ("W", "motor shaft power Pm"),
    "motor_efficiency": ("1", "motor efficiency"),
    "wheel_power": ("W", "wheel power demand Pt + Ph"),
    "traction_power": ("W", "transmission output power Pt"),
    "brake_power": ("W", "mechanical brake power Ph (<= 0)"),
    "fuel_mass_rate": ("kg/s", "fuel mass rate"),
    "fuel_energy": ("J", "fuel chemical energy used in the stage"),
    "battery_chemical_energy": ("J", "battery chemical energy Voc*ib*dt released in the stage"),
    "kinetic_energy_change": ("J", "change of kinetic energy over the stage"),
    "potential_energy_change": ("J", "change of potential energy over the stage"),
}
for _c in LOSS_COMPONENTS:
    _META[f"loss_{_c}"] = ("J", f"{_c} energy loss in the stage")


def stage_arrays(c, v, ratio_op, ib, soc, p_lo, pw, dt, ds, sin_grade, heating_value_J_per_kg,
                 engine_on=None) -> tuple[dict, dict]:
    """Every per-stage and per-node quantity of a path of stages, from its states and controls.

    Parameters
    ----------
    c : KernelConstants
    v : (K+1,) speeds at the stage boundaries; soc : (K+1,) or (K,) SoC at the boundaries (the first K are the
    stages' starts, where the battery is evaluated); ratio_op, ib, p_lo, pw, dt : (K,) operating ratio, battery
    current, lowest DC-link power, wheel power, stage time; ds, sin_grade : (K,) or scalar stage length
    (m) and mean sin(grade); engine_on : (K,), optional, 1 where the engine runs (default: always).

    Returns
    -------
    (nodes, segments) : dicts of arrays, (K+1,) and (K,), named as in the trajectory Dataset.
    """
    v0, v1 = v[:-1], v[1:]
    K = dt.size
    ds = np.broadcast_to(np.asarray(ds, float), (K,))
    det = np.empty((K, N_DETAILS))
    engine_on = np.ones(K) if engine_on is None else np.asarray(engine_on, float)
    soc0 = np.ascontiguousarray(np.asarray(soc, float)[:K])
    stage_details(v0, v1, ratio_op, ib, soc0, p_lo, pw, dt, engine_on, c, det)
    d = {name: det[:, i] for i, name in enumerate(DETAIL_NAMES)}
    # an off -> on switch burns the start penalty (fuel-equivalent, docs/model.md §6); a mission starts running
    starts = ((np.concatenate([[1.0], engine_on[:-1]]) == 0.0) & (engine_on == 1.0)).astype(float)
    if K and engine_on[-1] == 0.0:
        starts[-1] += 1.0     # and ends running: a mission that ends stopped owes the start that follows
    fuel_stage = d["fuel_mass_rate"] * dt + starts * c.start_penalty_kg
    pm, pe = d["motor_power"], d["motor_electric_power"]
    with np.errstate(divide="ignore", invalid="ignore"):
        eff = np.where(pm > 0, pm / pe, pe / pm)
        accel = np.where(ds > 0, (v1 ** 2 - v0 ** 2) / (2 * np.where(ds > 0, ds, 1.0)), (v1 - v0) / dt)
    eff = np.where(np.abs(pm) > 1.0, eff, np.nan)
    losses = {
        "primary": fuel_stage * heating_value_J_per_kg - d["generator_power"] * dt,
        "rectifier": (d["generator_power"] - d["rectifier_power"]) * dt,
        "battery": d["battery_resistance"] * ib ** 2 * dt,
        "dcdc": (d["battery_low_side_power"] - d["battery_power"]) * dt,
        "inverter": (d["dc_link_power"] - d["motor_electric_power"]) * dt,
        "motor": (d["motor_electric_power"] - d["motor_power"]) * dt,
        "transmission": (d["motor_power"] - d["wheel_power"]) * dt,
        "brake": -d["brake_power"] * dt,
        "aerodynamic": c.drag_N_s2_per_m2 * ds * 0.5 * (v0 ** 2 + v1 ** 2),
        "rolling": c.rolling_N * ds,
    }
    seg = {
        "ratio": ratio_op, "stage_time": dt, "acceleration": accel,
        "generator_power": d["generator_power"], "rectifier_power": d["rectifier_power"],
        "battery_power": d["battery_power"], "battery_low_side_power": d["battery_low_side_power"],
        "battery_current": ib, "dc_link_power": d["dc_link_power"],
        "motor_electric_power": pe, "motor_speed": d["motor_speed"], "motor_current": d["motor_current"],
        "motor_d_current": d["motor_d_current"], "engine_on": engine_on, "engine_start": starts,
        "motor_torque": d["motor_torque"], "motor_power": pm, "motor_efficiency": eff,
        "wheel_power": pw, "traction_power": d["wheel_power"], "brake_power": d["brake_power"],
        "fuel_mass_rate": d["fuel_mass_rate"], "fuel_energy": fuel_stage * heating_value_J_per_kg,
        "battery_chemical_energy": d["battery_open_circuit_voltage"] * ib * dt,
        "kinetic_energy_change": 0.5 * c.mass_kg * (v1 ** 2 - v0 ** 2),
        "potential_energy_change": c.mass_kg * c.gravity_m_per_s2 * np.asarray(sin_grade) * ds,
    }
    for name, val in losses.items():
        seg[f"loss_{name}"] = val
    nodes = {"time": np.concatenate([[0.0], np.cumsum(dt)]), "speed": v,
             "fuel_mass": np.concatenate([[0.0], np.cumsum(fuel_stage)])}
    return nodes, seg


def build_trajectory(disc: Discretisation, path: dict, route_s_m: np.ndarray, route_curvature: np.ndarray,
                     heating_value_J_per_kg: float, attrs: dict | None = None) -> xr.Dataset:
    """Assemble the trajectory Dataset from the rollout path arrays.

    Parameters
    ----------
    path : dict
        ``v`` (K+1,) speeds, ``ir`` (K+1,) ratio node indices, ``soc`` (K+1,), ``ib``, ``ratio_op``, ``p_lo``, ``dt``,
        ``pw`` (K,) from :func:`dp_hev.dp.rollout_kernels.rollout_path`.
    route_s_m, route_curvature : the route's samples, for the curvature at the stage boundaries.
    heating_value_J_per_kg : QHV, for the fuel energy.
    """
    edges = disc.edges_m
    engine_on = 1.0 - path["e"][1:] if "e" in path else None
    nodes, seg = stage_arrays(disc.constants, path["v"], path["ratio_op"], path["ib"], path["soc"], path["p_lo"], path["pw"],
                              path["dt"], disc.stage_length_m, disc.sin_grade, heating_value_J_per_kg, engine_on)
    seg["speed_limit"] = disc.speed_limit_m_per_s
    seg["segment_curvature"] = disc.curvature_per_m
    if disc.stop_edges.size:
        # the car waits at each intermediate stop with the engine idling (no power flows): the dwell adds
        # to the time and the idle fuel of every later node; a node's time is its arrival time
        c = disc.constants
        dwell = disc.dwell_at_edge_s
        idling = np.ones(edges.size)
        if engine_on is not None and disc.n_engine == 2:
            # start/stop: a running engine idles through the dwell if that is cheaper than a restart, else
            # it is stopped and restarted (a start charged to the next stage); a stopped one stays stopped
            for k in disc.stop_edges:
                arrive, leave = engine_on[k - 1] == 1.0, engine_on[k] == 1.0
                idle = arrive and leave and c.idle_fuel_kg_per_s * dwell[k] <= c.start_penalty_kg
                idling[k] = float(idle)
                if arrive and leave and not idle:
                    seg["engine_start"][k] += 1.0
                    nodes["fuel_mass"][k + 1:] += c.start_penalty_kg
            nodes["dwell_engine_on"] = np.where(dwell > 0, idling, 0.0)
        waited = np.concatenate([[0.0], np.cumsum(dwell)[:-1]])
        idle_waited = np.concatenate([[0.0], np.cumsum(dwell * idling)[:-1]])
        nodes["time"] = nodes["time"] + waited
        nodes["fuel_mass"] = nodes["fuel_mass"] + c.idle_fuel_kg_per_s * idle_waited
        nodes["dwell_time"] = dwell
    nodes["soc"] = path["soc"]
    nodes["curvature"] = np.interp(edges, route_s_m, route_curvature)
    if disc.ratio_mode == "state":
        nodes["ratio_node"] = disc.ratios[path["ir"]]
    data = {}
    for name, val in nodes.items():
        data[name] = ("distance", np.asarray(val, float), variable_attrs(name))
    for name, val in seg.items():
        data[name] = ("segment", np.asarray(val, float), variable_attrs(name))
    mid = 0.5 * (edges[:-1] + edges[1:])
    coords = {
        "distance": ("distance", edges, {"units": "m", "long_name": "distance along the route"}),
        "segment": ("segment", mid, {"units": "m", "long_name": "stage midpoint distance"}),
    }
    # time is a coordinate along the distance (a second axis to plot against), not a result variable
    return xr.Dataset(data, coords=coords, attrs=dict(attrs or {})).set_coords("time")


def variable_attrs(name: str) -> dict:
    """The ``units`` and ``long_name`` attributes of the trajectory variable ``name``."""
    units, long_name = _META[name]
    return {"units": units, "long_name": long_name}


def summarise(traj: xr.Dataset, target_trip_time_s: float, fuel_density_kg_per_L: float) -> dict:
    """Headline numbers of a trajectory (the keys of ``dp-hev solve --json``)."""
    fuel = float(traj.fuel_mass[-1])
    dist = float(traj.distance[-1])
    h = np.diff(np.asarray(traj.distance.values, float))
    return {
        "fuel_g": fuel * 1e3,
        "fuel_economy_km_per_L": (dist / 1e3) / (fuel / fuel_density_kg_per_L) if fuel > 0 else float("inf"),
        "trip_time_s": float(traj.time[-1]),
        "target_trip_time_s": float(target_trip_time_s),
        "soc_initial": float(traj.soc[0]),
        "soc_final": float(traj.soc[-1]),
        "distance_m": dist,
        "stages": int(h.size), "stage_length_min_m": float(h.min()), "stage_length_max_m": float(h.max()),
        **engine_summary(traj),
    }


def engine_summary(traj: xr.Dataset) -> dict:
    """Engine starts and the time with the engine stopped, s, stages and stop dwells (start/stop; zeros
    when the engine always runs)."""
    if "engine_on" not in traj:
        return {}
    off = traj.engine_on.values == 0
    off_s = float(traj.stage_time.values[off].sum())
    if "dwell_engine_on" in traj:
        off_s += float((traj.dwell_time * (1 - traj.dwell_engine_on)).sum())
    return {"engine_starts": int(traj.engine_start.values.sum()), "engine_off_time_s": off_s}
