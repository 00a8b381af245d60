"""Re-simulate a distance-domain trajectory through the exact model and list its constraint violations.

Input: speeds at the stage boundaries, the operating ratio and the battery current of every stage
(the states and controls any distance-domain solver produces: the DP, the continuous optimum, a
controller). The exact, non-smoothed powertrain of docs/model.md §1 (the same Numba kernels the DP uses)
then fixes everything else: the wheel demand of each constant-acceleration stage, the motor operating
point, the generator power that covers what the battery does not (never spent on the brake), the SoC
trace, fuel and losses. Nothing is clipped silently: where a control is infeasible the stage's
violation is measured and reported with its distance.
"""

from __future__ import annotations

import math

import numpy as np
import xarray as xr

from ..dp.discretisation import Discretisation
from ..model.powertrain import (battery_link_powers, dissipation_torque, motor_map_electric_power, motor_map_excess,
                                transmission_motor_power)
from ..mission.scenario import Scenario
from .stage_demand import stage_demand
from ..dp.trajectory import build_trajectory, summarise

__all__ = ["resimulate", "largest_violation", "TOLERANCES"]

#: Tolerances below which a violation is reported as satisfied (units as in the violation table).
TOLERANCES = {
    "speed_limit": 1e-3, "speed_min": 1e-3, "accel_diamond": 1e-3, "motor_current": 1e-2, "motor_voltage": 1e-2,
    "battery_current": 1e-2, "battery_surplus": 20.0, "generator_power": 1.0, "soc_window": 1e-6,
    "final_soc": 1e-3, "trip_time": 2e-3, "cvt_ratio_rate": 1e-6, "stops": 1e-3,
    "engine_stopped": 1.0, "motor_torque": 1e-2, "motor_speed": 1e-3,
}

_UNITS = {"speed_limit": "m/s", "speed_min": "m/s", "accel_diamond": "1 (diamond value - 1)", "motor_current": "A",
          "motor_voltage": "V", "battery_current": "A", "battery_surplus": "W", "generator_power": "W",
          "soc_window": "1", "final_soc": "1", "trip_time": "1 (relative)",
          "cvt_ratio_rate": "1 (ratio change beyond the rate limit)", "stops": "m/s (speed above v_min at a stop)",
          "engine_stopped": "W (DC-link demand the battery leaves uncovered while the engine is stopped)",
          "motor_torque": "N m (beyond the motor map's envelope)", "motor_speed": "rad/s (beyond the motor map's speeds)"}


def _worst(name, amount, where_m):
    """Violation record of the largest positive ``amount`` (0 and no location when there is none)."""
    amount = np.asarray(amount, float)
    worst, at = 0.0, None
    if amount.size and np.any(np.isfinite(amount)):
        i = int(np.nanargmax(amount))
        if amount[i] > 0:
            worst, at = float(amount[i]), float(where_m[i])
    return {"max": worst, "unit": _UNITS[name], "at_m": at, "tolerance": TOLERANCES[name],
            "ok": worst <= TOLERANCES[name]}


def largest_violation(viol: dict) -> dict:
    """The constraint of a violation table with the largest violation relative to its tolerance."""
    name = max(viol, key=lambda k: viol[k]["max"] / viol[k]["tolerance"])
    x = viol[name]
    return {"constraint": name, "value": x["max"], "unit": x["unit"], "at_m": x["at_m"],
            "relative_to_tolerance": x["max"] / x["tolerance"], "ok": x["ok"]}


def resimulate(scenario: Scenario, disc: Discretisation, speed_m_per_s, ratio, battery_current_A,
               attrs: dict | None = None, engine_on=None) -> tuple[xr.Dataset, dict, dict]:
    """Exact-model trajectory of given distance-domain states and controls.

    Parameters
    ----------
    scenario : Scenario
    disc : Discretisation
        The stage geometry (edges, curvature, speed limit, grade) and constants; any ratio mode.
    speed_m_per_s : array, shape (K+1,)
        Speed at the stage boundaries.
    ratio : array, shape (K,)
        Operating transmission ratio of each stage (the FT ratio for an FT).
    battery_current_A : array, shape (K,)
        Battery current of each stage (discharge > 0).
    engine_on : array, shape (K,), optional
        1 where the engine runs, 0 where it is stopped (start/stop: no fuel; a start burns the start
        penalty; any generation needed there is reported as ``engine_stopped``). Default: always running.

    Returns
    -------
    (trajectory, summary, violations)
        The Dataset of :func:`dp_hev.dp.trajectory.build_trajectory`; the summary of
        :func:`dp_hev.dp.trajectory.summarise`; ``{constraint: {max, unit, at_m, tolerance, ok}}`` for speed
        limit, v_min, acceleration diamond, motor current and voltage (with a motor map: its torque envelope and
        speeds, ``motor_torque`` and ``motor_speed``), battery current, battery surplus
        (discharging into a stage that cannot use it), generator power, SoC window, final SoC, trip time,
        and (CVT) the ratio-rate limit ``|dN/dt| <= rate`` between neighbouring stages.
    """
    c = disc.constants
    p = scenario.parameters
    K = disc.n_stages
    v = np.asarray(speed_m_per_s, float)
    ratio = np.broadcast_to(np.asarray(ratio, float), (K,)).copy()
    ib = np.asarray(battery_current_A, float)
    if v.shape != (K + 1,) or ib.shape != (K,):
        raise ValueError(f"expected speeds ({K + 1},) and currents ({K},), got {v.shape} and {ib.shape}")
    d = stage_demand(disc, v, ratio)
    pw, dt = d.pw, d.dt
    p_lo, p_hi = d.p_lo.copy(), d.p_hi.copy()
    # Acceleration diamond at the curvature points of every stage (v^2 linear within it), as the DP checks it.
    v0, v1 = np.maximum(v[:-1], 1e-9), np.maximum(v[1:], 1e-9)
    base = (c.mass_kg * (v1 ** 2 - v0 ** 2) / (2 * disc.stage_length_m) + c.rolling_N
            + c.mass_kg * c.gravity_m_per_s2 * disc.sin_grade)
    pts = disc.curvature_points_per_m
    n = pts.shape[1] - 1
    u = v0[:, None] ** 2 + (v1 ** 2 - v0 ** 2)[:, None] * (np.arange(n + 1) / n)[None, :]
    u[:, n] = v1 ** 2
    diamond = np.max(np.abs((base[:, None] + c.drag_N_s2_per_m2 * u) / c.mass_kg) / c.accel_long_max
                     + u * pts / c.accel_lat_max, axis=1) - 1.0
    i_over, v_over = np.zeros(K), np.zeros(K)
    kq = 1.5 * c.pole_pairs * c.flux_Wb
    t_over, w_over = np.zeros(K), np.zeros(K)
    for k in np.flatnonzero(d.code != 0):
        # Measure how far the demand is outside the motor's limits (no brake assumed while motoring).
        wm = ratio[k] * 0.5 * (v0[k] + v1[k]) / c.wheel_radius_m
        if c.motor_model != 0.0:
            # a motor map: the torque beyond its envelope, the speed beyond its speeds (docs/model.md §8)
            w_over[k], t_over[k], tm, t_min, t_max, wc = motor_map_excess(wm, pw[k], c)
            tc = min(max(tm, t_min), t_max)
            # the simulation goes on with the loss of the nearest point on the map (reported, not clipped)
            pe = wm * tm + motor_map_electric_power(wc, tc, c) - wc * tc
            p_lo[k] = p_hi[k] = pe / c.eta_i if pe > 0 else pe * c.eta_i
            continue
        iq = (transmission_motor_power(pw[k], c) / wm - dissipation_torque(wm, c)) / kq
        i_over[k] = abs(iq) - c.imax_A
        vq = c.rm_ohm * iq + c.pole_pairs * wm * c.flux_Wb
        vd = c.pole_pairs * wm * c.lq_H * iq
        v_over[k] = math.hypot(vq, vd) - c.v_phase_max_V
        pe = wm * kq * iq + 1.5 * c.rm_ohm * iq * iq
        p_lo[k] = p_hi[k] = pe / c.eta_i if pe > 0 else pe * c.eta_i
    soc = np.concatenate([[p.mission.soc_initial], p.mission.soc_initial - np.cumsum(ib * dt) / c.capacity_C])
    pb = battery_link_powers(np.ascontiguousarray(ib, dtype=float), soc[:-1], c)   # each stage at its start SoC
    pg = np.maximum(p_lo - pb, 0.0) / c.eta_r
    path = {"v": v, "ir": np.zeros(K + 1, np.int64), "soc": soc, "ib": ib, "ratio_op": ratio, "p_lo": p_lo,
            "p_hi": p_hi, "dt": dt, "pw": pw}
    off = np.zeros(K, bool)
    if engine_on is not None:
        off = np.asarray(engine_on, float).reshape(K) == 0.0
        path["e"] = np.concatenate([[0], off.astype(np.int64)])
        pg = np.where(off, 0.0, pg)      # a stopped engine generates nothing: the shortfall is a violation
    traj = build_trajectory(disc, path, scenario.route.s_m, scenario.route.curvature_per_m,
                            p.primary_source.fuel_heating_value_J_per_kg, attrs=attrs)
    summary = summarise(traj, scenario.trip_time_s, p.primary_source.fuel_density_kg_per_L)
    edges, mid = disc.edges_m, 0.5 * (disc.edges_m[:-1] + disc.edges_m[1:])
    vlim_node = np.minimum(np.concatenate([[np.inf], disc.speed_limit_m_per_s]),
                           np.concatenate([disc.speed_limit_m_per_s, [np.inf]]))
    b = p.battery
    viol = {
        "speed_limit": _worst("speed_limit", v - vlim_node, edges),
        "speed_min": _worst("speed_min", p.mission.speed_min_m_per_s - v, edges),
        "accel_diamond": _worst("accel_diamond", diamond, mid),
        **({"motor_torque": _worst("motor_torque", t_over, mid), "motor_speed": _worst("motor_speed", w_over, mid)}
           if c.motor_model != 0.0 else
           {"motor_current": _worst("motor_current", i_over, mid), "motor_voltage": _worst("motor_voltage", v_over, mid)}),
        "battery_current": _worst("battery_current", np.maximum(ib - b.discharge_current_max_A,
                                                                -b.charge_current_max_A - ib), mid),
        "battery_surplus": _worst("battery_surplus", pb - p_hi, mid),
        "generator_power": _worst("generator_power", pg - p.primary_source.generator_power_max_W, mid),
        "soc_window": _worst("soc_window", np.maximum(soc - b.soc_max, b.soc_min - soc), edges),
        "final_soc": _worst("final_soc", [abs(soc[-1] - soc[0])], [edges[-1]]),
        "trip_time": _worst("trip_time", [abs(summary["trip_time_s"] / scenario.trip_time_s - 1)], [edges[-1]]),
    }
    if engine_on is not None:
        viol["engine_stopped"] = _worst("engine_stopped", np.where(off, np.maximum(p_lo - pb, 0.0), 0.0), mid)
    if disc.stop_edges.size:
        viol["stops"] = _worst("stops", v[disc.stop_edges] - p.mission.speed_min_m_per_s, edges[disc.stop_edges])
    if scenario.transmission == "cvt" and K > 1:
        # operating ratios of neighbouring stages may differ by the rate limit over half of each stage
        step = p.transmission.cvt_ratio_rate_max_per_s * 0.5 * (dt[:-1] + dt[1:])
        viol["cvt_ratio_rate"] = _worst("cvt_ratio_rate", np.abs(np.diff(ratio)) - step, edges[1:-1])
    return traj, summary, viol
