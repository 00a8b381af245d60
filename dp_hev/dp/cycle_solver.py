"""Prescribed-speed mode: DP over SoC for a drive cycle (the classic energy-management benchmark).

The speed trace fixes every step's kinematics; only the power split (and, for a CVT, the ratio) is
chosen. Each time step of the cycle is one stage with constant acceleration, so its exact mechanical
energy follows from the distance-domain stage model with ``ds = (v + v') dt / 2`` — the same
:func:`dp_hev.model.powertrain.stage_wheel_demand` and :func:`~dp_hev.model.powertrain.dc_power_interval` the
route DP uses. Stops are exact: at standstill the motor is idle (no current, no losses), the engine
burns its idle fuel and may charge the battery through the generator, and the battery cannot
discharge (nothing to drive). With engine start/stop (docs/model.md §6) the value functions get a second row
per step (engine stopped) and the engine may also be off, burning nothing, a start costing its penalty.

The backup is the route DP's own Bellman relaxation with a single speed node per stage, the whole backward pass in
one compiled loop (:func:`dp_hev.dp.bellman.backup_cycle`, parallel over SoC nodes); the terminal value and SoC
treatment are the same (charge sustaining within
``SolverSettings.soc_tolerance``). CVT: the ratio of each step is the one of the search grid that
minimises the step's DC-link demand (the most regeneration when braking) — optimal for the split
because the fuel is monotone in that demand; the ratio-rate limit is not applied on cycles.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import xarray as xr
from numba import get_num_threads, njit

from .._version import __version__
from ..base.numba_config import JIT
from .bellman import backup_cycle, battery_nodes, control_link_powers, terminal_value
from ..mission.drive_cycle import DriveCycle
from ..errors import FieldError, InfeasibleMissionError, SolveFailedError
from .grid import Grid
from ..model.parameters import ParameterSet
from ..model.powertrain import (INFEASIBLE_MOTOR_CURRENT, INFEASIBLE_MOTOR_MAP_SPEED, INFEASIBLE_MOTOR_MAP_TORQUE,
                                battery_alone_currents, dc_power_interval, split_fuel_currents, stage_wheel_demand)
from .rollout_kernels import interp_soc
from .stage_tables import ev_current
from .error_estimate import coarse_grid, two_grid_estimate, unavailable
from .trajectory import variable_attrs, engine_summary, stage_arrays

__all__ = ["CycleDemand", "CycleSolution", "cycle_demand", "cycle_demand_kernel", "solve_cycle", "rollout_cycle", "rollout_cycle_kernel", "cycle_trajectory",
           "ev_currents"]


@dataclass(frozen=True)
class CycleDemand:
    """Per-step arrays (K,): DC-link interval ``p_lo``/``p_hi`` (W), ``dt`` (s), ``ds`` (m), wheel power
    ``pw`` (W), ``ratio``; ``v`` (K+1,) the trace's speeds."""
    v: np.ndarray
    p_lo: np.ndarray
    p_hi: np.ndarray
    dt: np.ndarray
    ds: np.ndarray
    pw: np.ndarray
    ratio: np.ndarray
    sin_grade: np.ndarray


@njit(**JIT)
def cycle_demand_kernel(v, time_s, sin_grade, ratios, standstill_ratio, c):
    """Every step's demand in one compiled loop (why: the CVT searches ~400 ratios a step on the default grid, ~4 s a cycle in Python).

    Parameters
    ----------
    v, time_s, sin_grade : ndarray (K+1,)
        The trace's speeds (m/s), times (s) and grade sines at its samples.
    ratios : ndarray (n,)
        The ratios searched for the least DC-link demand (one, the FT's, for an FT).
    standstill_ratio : float
        The ratio recorded for standstill steps.
    c : KernelConstants

    Returns
    -------
    (p_lo, p_hi, dt, ds, pw, ratio, sin_grade_step, fail_k, fail_code) : arrays (K,) in W, W, s, m, W, 1, 1; the
    first step the motor cannot meet (-1 if none) and the reason code of the last ratio tried there.
    """
    K = v.size - 1
    p_lo, p_hi, dt, ds = np.zeros(K), np.zeros(K), np.zeros(K), np.zeros(K)
    pw, ratio, sg = np.zeros(K), np.zeros(K), np.zeros(K)
    for k in range(K):
        v0, v1 = v[k], v[k + 1]
        dt[k] = time_s[k + 1] - time_s[k]
        sg[k] = 0.5 * (sin_grade[k] + sin_grade[k + 1])
        if v0 + v1 <= 0.0:    # standstill: motor idle, brakes hold the car on a grade
            ratio[k] = standstill_ratio
            continue
        dsk = 0.5 * (v0 + v1) * dt[k]
        pwk, _, _ = stage_wheel_demand(v0, v1, dsk, sg[k], c)
        ww = 0.5 * (v0 + v1) / c.wheel_radius_m
        best_lo, best_hi, best_n = math.inf, math.nan, math.nan   # the least DC-link demand
        code = 0
        for n in ratios:
            lo, hi, _, _, code = dc_power_interval(n * ww, pwk, c)
            if code == 0 and lo < best_lo:
                best_lo, best_hi, best_n = lo, hi, n
        if not math.isfinite(best_lo):
            return p_lo, p_hi, dt, ds, pw, ratio, sg, k, code
        p_lo[k], p_hi[k], ratio[k], ds[k], pw[k] = best_lo, best_hi, best_n, dsk, pwk
    return p_lo, p_hi, dt, ds, pw, ratio, sg, -1, 0


@njit(**JIT)
def ev_currents(p_lo, c):
    """Each step's pure-electric battery current (A) at the reference SoC (:func:`~dp_hev.dp.stage_tables.ev_current`),
    shape (K,)."""
    out = np.empty(p_lo.shape[0])
    for k in range(p_lo.shape[0]):
        out[k] = ev_current(p_lo[k], c.soc_ref, c)
    return out


def cycle_demand(cycle: DriveCycle, params: ParameterSet, transmission: str, search_ratios: np.ndarray) -> CycleDemand:
    """The demand of every step (:func:`cycle_demand_kernel`); raises :class:`InfeasibleMissionError` at the first
    step the motor cannot meet (naming the time, the speed, the acceleration and the binding limit)."""
    c = params.kernel_constants(transmission)
    v = np.asarray(cycle.speed_m_per_s, float)
    tr = params.transmission
    ratios = np.array([tr.ft_ratio]) if transmission == "ft" else np.asarray(search_ratios, float)
    standstill = tr.ft_ratio if transmission == "ft" else tr.cvt_ratio_max
    p_lo, p_hi, dt, ds, pw, ratio, sg, k, code = cycle_demand_kernel(
        v, np.asarray(cycle.time_s, float), np.asarray(cycle.sin_grade, float), ratios, float(standstill), c)
    if k >= 0:
        v0, v1 = float(v[k]), float(v[k + 1])
        what = ("current limit (torque)" if code == INFEASIBLE_MOTOR_CURRENT else
                "torque envelope of [motor.map]" if code == INFEASIBLE_MOTOR_MAP_TORQUE else
                "speed range of [motor.map]" if code == INFEASIBLE_MOTOR_MAP_SPEED else
                "voltage limit (speed, with field weakening)" if params.motor.field_weakening else
                "voltage limit (speed, id = 0; the field_weakening extension lifts it)")
        raise InfeasibleMissionError(
            f"cycle {cycle.name}: at t = {cycle.time_s[k]:g} s ({v0 * 3.6:.1f} -> {v1 * 3.6:.1f} km/h, "
            f"{(v1 - v0) / dt[k]:+.2f} m/s^2) the motor cannot meet the demand with the "
            f"{transmission.upper()}: {what}; the {transmission.upper()} car tops out near "
            f"{_top_speed_kmh(params, transmission):.0f} km/h")
    return CycleDemand(v=v, p_lo=p_lo, p_hi=p_hi, dt=dt, ds=ds, pw=pw, ratio=ratio, sin_grade=sg)


def _top_speed_kmh(params: ParameterSet, transmission: str) -> float:
    n = params.transmission.ft_ratio if transmission == "ft" else params.transmission.cvt_ratio_min
    return params.motor.top_speed_rad_per_s / n * params.vehicle.wheel_radius_m * 3.6


@dataclass
class CycleSolution:
    """Result of :func:`solve_cycle`: value functions ``values`` (K+1, n_soc), or (K+1, 2, n_soc) with
    engine start/stop (running, stopped), the ``trajectory`` Dataset
    (dims ``time`` and ``step``), its ``summary``, and the inputs."""
    cycle: DriveCycle
    parameters: ParameterSet
    transmission: str
    grid: Grid
    socs: np.ndarray
    demand: CycleDemand
    values: np.ndarray
    trajectory: xr.Dataset
    summary: dict
    wall_time_s: float = 0.0


def solve_cycle(cycle: DriveCycle, parameters: ParameterSet, transmission: str, grid: Grid,
                penalty_kg: float = 5.0, soc_tolerance: float = 1e-3, error_estimate: bool = True) -> CycleSolution:
    """Optimal charge-sustaining split (and CVT ratio) for a drive cycle, with its discretisation-error
    estimate (``error_estimate``: the same cycle on the coarse level, :mod:`dp_hev.dp.error_estimate`).

    Raises
    ------
    InfeasibleMissionError
        The powertrain cannot follow the trace somewhere (time, speed and the binding limit named).
    SolveFailedError
        The rolled-out final SoC misses SoC(0) by more than ``soc_tolerance``.
    """
    t0 = time.perf_counter()
    p = parameters
    c = p.kernel_constants(transmission)
    search = grid.ratio_nodes(p.transmission.cvt_ratio_min, p.transmission.cvt_ratio_max, grid.ratio_search_step)
    d = cycle_demand(cycle, p, transmission, search)
    t_demand = time.perf_counter()
    socs = grid.soc_nodes(p.battery.soc_min, p.battery.soc_max, p.mission.soc_initial)
    K = d.dt.size
    ib_grid = np.linspace(-p.battery.charge_current_max_A, p.battery.discharge_current_max_A,
                          grid.battery_current_points)
    pb_grid = control_link_powers(ib_grid, c)
    bat = battery_nodes(socs, c)
    n_e = 2 if p.primary_source.start_stop else 1
    # rows: engine running; with start/stop a second row per step, engine stopped (docs/model.md §6)
    V = np.empty((K + 1, n_e, socs.size))
    V[K] = terminal_value(1, 1, socs, p.mission.soc_initial, penalty_kg)[0, 0]
    if n_e == 2:
        V[K, 1] += c.start_penalty_kg     # the cycle ends with the engine running, as it starts
    # one compiled loop over the steps, the SoC nodes split between the threads (a step has one transition)
    backup_cycle(V, d.p_lo, d.p_hi, d.dt, ev_currents(d.p_lo, c), ib_grid, pb_grid, bat, grid.soc_step,
                 c.start_penalty_kg, c, max(1, get_num_threads()))
    t_backward = time.perf_counter()
    soc0 = float(socs[int(round((p.mission.soc_initial - socs[0]) / grid.soc_step))])
    ib, engine_on = rollout_cycle(V, socs, d, soc0, c, grid.rollout_current_points)
    t_rollout = time.perf_counter()
    traj = cycle_trajectory(cycle, d, ib, soc0, p, transmission, engine_on)
    summary = cycle_summary(traj, cycle, transmission, grid.name, p.primary_source.fuel_density_kg_per_L)
    t_end = time.perf_counter()
    summary["wall_time_s"] = t_end - t0
    # where the time goes (dp-hev bench prints it): this level's phases, then the estimate's levels
    summary["phase_times_s"] = {"demand": t_demand - t0, "backward": t_backward - t_demand,
                                "rollout": t_rollout - t_backward, "trajectory": t_end - t_rollout}
    if abs(summary["soc_final"] - summary["soc_initial"]) > soc_tolerance:
        raise SolveFailedError(f"cycle {cycle.name}: final SoC {summary['soc_final']:.5f} misses SoC(0) = "
                               f"{summary['soc_initial']:.5f} by more than {soc_tolerance:g}; refine the grid's soc_step")
    if error_estimate:
        summary.update(_estimate(cycle, p, transmission, grid, penalty_kg, soc_tolerance, summary))
        summary["wall_time_s"] = time.perf_counter() - t0
        summary["phase_times_s"]["estimate_levels"] = summary["wall_time_s"] - (t_end - t0)
    values = V[:, 0] if n_e == 1 else V      # (K+1, n_soc) as in 0.2, or (K+1, 2, n_soc) with start/stop
    return CycleSolution(cycle, p, transmission, grid, socs, d, values, traj, summary, summary["wall_time_s"])


def _estimate(cycle, p, transmission, grid, penalty_kg, soc_tolerance, summary) -> dict:
    """Error-estimate entries of a cycle solve: its coarse level (the SoC step and, for a CVT, the ratio
    search step doubled: :func:`~dp_hev.dp.error_estimate.coarse_grid`), guarded by the level before it (steps x4)
    as a banded route solve is. Why the guard: the SoC step's convergence is not monotone; measured on WLTC 3b CVT,
    coarse grid: 1210.526 g at SoC step 0.0025 and nearly the same at 0.005 (estimate 0.047 g), yet 1210.415 g at
    0.00125 and 1210.231 g on the default grid -- the pair alone hid a 0.3 g error. (A level too coarse to solve
    leaves the unguarded pair.)"""
    try:
        g2 = coarse_grid(grid)
        coarse = solve_cycle(cycle, p, transmission, g2, penalty_kg, soc_tolerance, error_estimate=False)
    except (FieldError, SolveFailedError) as err:
        return unavailable(f"the coarse level could not be solved: {err}")
    try:
        coarser = solve_cycle(cycle, p, transmission, coarse_grid(g2), penalty_kg, soc_tolerance,
                              error_estimate=False).summary
    except (FieldError, SolveFailedError):
        coarser = None
    return two_grid_estimate(summary, coarse.summary, None, g2.name, coarser)


@njit(**JIT)
def rollout_cycle_kernel(V, socs, p_lo, p_hi, dt, soc0, fine, c):
    """The forward rollout of a cycle in one compiled loop (why: ~0.6 s of Python per level on WLTC).

    Parameters
    ----------
    V : ndarray (K+1, n_e, n_soc)
        Value functions (kg); ``n_e = 2`` with start/stop (running, stopped).
    socs : ndarray (n_soc,)
        The equally spaced SoC nodes.
    p_lo, p_hi, dt : ndarray (K,)
        Each step's DC-link interval (W) and duration (s).
    soc0 : float
    fine : ndarray (n,)
        The battery currents tried each step (A), the step's pure-electric current added.

    Returns
    -------
    (ib, engine_on, fail_k) : (K,) battery current A, 1.0 where the engine runs; the first step without a finite
    control (-1 if none).
    """
    K, n_e = dt.shape[0], V.shape[1]
    n = fine.shape[0] + 1
    step = socs[1] - socs[0]
    ib = np.zeros(K)
    engine_on = np.ones(K)
    cand = np.empty(n)
    cand[:n - 1] = fine
    soc, e_prev = soc0, 0
    for k in range(K):
        cand[n - 1] = ev_current(p_lo[k], soc, c)
        fuel, _, ok = split_fuel_currents(cand, soc, p_lo[k], p_hi[k], dt[k], c)
        restart = c.start_penalty_kg if e_prev == 1 else 0.0
        best, be, bj = math.inf, 0, 0
        v_on = V[k + 1, 0]        # (the row taken once a step: a view per candidate costs its reference counts)
        for j in range(n):        # engine running (row 0) first, then stopped: the order of a flat argmin
            s1 = soc - cand[j] * dt[k] / c.capacity_C
            t = (fuel[j] if ok[j] else math.inf) + interp_soc(v_on, (s1 - socs[0]) / step) + restart
            if t < best:
                best, be, bj = t, 0, j
        if n_e == 2:     # engine stopped: the battery alone meets the demand, no fuel
            alone = battery_alone_currents(cand, soc, p_lo[k], p_hi[k], c)
            v_off = V[k + 1, 1]
            for j in range(n):
                s1 = soc - cand[j] * dt[k] / c.capacity_C
                t = (0.0 if alone[j] else math.inf) + interp_soc(v_off, (s1 - socs[0]) / step)
                if t < best:
                    best, be, bj = t, 1, j
        if not best < math.inf:
            return ib, engine_on, k
        ib[k] = cand[bj]
        engine_on[k] = 1.0 - be
        soc, e_prev = soc - cand[bj] * dt[k] / c.capacity_C, be
    return ib, engine_on, -1


def rollout_cycle(V: np.ndarray, socs: np.ndarray, d: CycleDemand, soc0: float, c,
                  n_currents: int) -> tuple[np.ndarray, np.ndarray]:
    """Battery current of every step, re-optimised forward over a fine current grid (plus the pure-electric
    current) with continuous SoC and the stored value functions interpolated in SoC; with start/stop
    (``V`` (K+1, 2, n_soc)) also the engine state, a start costing ``c.start_penalty_kg``
    (:func:`rollout_cycle_kernel`).

    Returns
    -------
    (ib, engine_on) : (K,) battery current A, and 1.0 where the engine runs in the step.
    """
    V = V if V.ndim == 3 else V[:, None, :]
    fine = np.linspace(c.ib_min_A, c.ib_max_A, n_currents)
    ib, engine_on, k = rollout_cycle_kernel(np.ascontiguousarray(V, float), np.asarray(socs, float), d.p_lo, d.p_hi,
                                            d.dt, float(soc0), fine, c)
    if k >= 0:
        soc = soc0 - float(np.sum(ib[:k] * d.dt[:k])) / c.capacity_C
        raise SolveFailedError(f"cycle rollout: no feasible control at step {k} (SoC {soc:.4f})")
    return ib, engine_on


def cycle_trajectory(cycle: DriveCycle, d: CycleDemand, ib: np.ndarray, soc0: float, p: ParameterSet,
                     transmission: str, engine_on: np.ndarray | None = None) -> xr.Dataset:
    """The trajectory Dataset of a cycle solution: dims ``time`` (samples) and ``step`` (intervals)."""
    c = p.kernel_constants(transmission)
    soc = soc0 - np.concatenate([[0.0], np.cumsum(ib * d.dt)]) / c.capacity_C
    nodes, seg = stage_arrays(c, d.v, d.ratio, ib, soc, d.p_lo, d.pw, d.dt, d.ds, d.sin_grade,
                              p.primary_source.fuel_heating_value_J_per_kg, engine_on)
    t = nodes.pop("time")
    nodes["soc"] = soc
    nodes["distance"] = np.concatenate([[0.0], np.cumsum(d.ds)])
    data = {name: ("time", np.asarray(val, float), variable_attrs(name)) for name, val in nodes.items()}
    data.update({name: ("step", np.asarray(val, float), variable_attrs(name)) for name, val in seg.items()})
    coords = {"time": ("time", cycle.time_s - cycle.time_s[0], {"units": "s", "long_name": "time into the cycle"}),
              "step": ("step", 0.5 * (t[:-1] + t[1:]), {"units": "s", "long_name": "step midpoint time"})}
    return xr.Dataset(data, coords=coords, attrs={"cycle": cycle.name, "transmission": transmission,
                                                   "dp_hev_version": __version__})


def cycle_summary(traj: xr.Dataset, cycle: DriveCycle, transmission: str, grid_name: str, rho_kg_per_L: float) -> dict:
    """Headline numbers of a cycle trajectory."""
    fuel = float(traj.fuel_mass[-1])
    dist = float(traj.distance[-1])
    return {"cycle": cycle.name, "transmission": transmission, "ratio_mode": "fixed" if transmission == "ft" else "free",
            "grid": grid_name, "fuel_g": fuel * 1e3, "fuel_economy_km_per_L": dist / 1e3 / (fuel / rho_kg_per_L),
            "duration_s": cycle.duration_s, "distance_m": dist,
            "average_speed_km_per_h": dist / cycle.duration_s * 3.6,
            "soc_initial": float(traj.soc[0]), "soc_final": float(traj.soc[-1]), **engine_summary(traj)}
