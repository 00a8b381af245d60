"""Stage tables: power demand, feasibility and duration of every speed (and ratio) transition.

For stage ``k`` (distance ``s_k`` to ``s_{k+1}``, length ``ds``) and a transition ``v -> v'`` with ratio
``N -> N'`` the vehicle accelerates uniformly (docs/model.md §3). Nothing here depends on SoC: the tables
are computed once per stage and shared by every SoC node of the Bellman backup (:mod:`dp_hev.dp.bellman`).
With a battery whose voltage varies with SoC (docs/model.md §9) the backup evaluates the battery at each node;
the tables' pure-electric current ``ib_ev`` is then the one at the window's middle (``c.soc_ref``).

A transition is checked against, in order: the speed limit over the stage (:data:`SPEED_LIMIT`), the
acceleration diamond at equally spaced points of the stage, each with the largest curvature next to it
(:data:`ACCEL_DIAMOND`; with two points: the stage's largest curvature at both ends), the
motor's current and voltage limits at the stage's mean motor speed (:data:`MOTOR_CURRENT`,
:data:`MOTOR_VOLTAGE`; with a motor map its torque envelope and speeds, :data:`MOTOR_MAP_TORQUE`,
:data:`MOTOR_MAP_SPEED`), the CVT ratio rate (:data:`RATIO_RATE`) and whether battery and generator
together can supply the demand (:data:`POWER_SUPPLY`). Feasible transitions store the DC-link power
interval ``[p_lo, p_hi]`` (see :func:`dp_hev.model.powertrain.dc_power_interval`), the stage time and the
pure-electric battery current ``ib_ev`` (the kink of the fuel cost, always offered as a control).

Ratio modes: ``fixed`` (FT, one ratio), ``free`` (the ratio minimising ``p_lo`` per transition, from a
fine search grid: no rate limit, a lower bound for the CVT), ``state`` (ratio a DP state, operating
ratio ``(N+N')/2``, ``|N'-N| <= rate_max * dt``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ..base.numba_config import JIT
from ..model.powertrain import (INFEASIBLE_MOTOR_MAP_SPEED, INFEASIBLE_MOTOR_MAP_TORQUE, battery_current,
                                dc_power_interval, dcdc_link_power, dcdc_low_side_power,
                                stage_wheel_demand)

__all__ = [
    "FEASIBLE", "SPEED_LIMIT", "ACCEL_DIAMOND", "MOTOR_CURRENT", "MOTOR_VOLTAGE", "RATIO_RATE", "POWER_SUPPLY",
    "MOTOR_MAP_TORQUE", "MOTOR_MAP_SPEED",
    "REASONS", "stage_kinematics", "kinematic_table", "powertrain_demand", "transition", "transition_codes", "free_transition", "ev_current", "stage_table_fixed", "stage_table_free", "stage_table_state",
]

FEASIBLE = 0
SPEED_LIMIT = 1
ACCEL_DIAMOND = 2
MOTOR_CURRENT = 3
MOTOR_VOLTAGE = 4
RATIO_RATE = 5
POWER_SUPPLY = 6
MOTOR_MAP_TORQUE = INFEASIBLE_MOTOR_MAP_TORQUE      # 7: the codes dc_power_interval returns
MOTOR_MAP_SPEED = INFEASIBLE_MOTOR_MAP_SPEED        # 8

#: Human-readable binding constraint for each reason code.
REASONS = {
    SPEED_LIMIT: "speed limit",
    ACCEL_DIAMOND: "acceleration diamond (longitudinal and lateral acceleration with the road curvature)",
    MOTOR_CURRENT: "motor current limit",
    MOTOR_VOLTAGE: "motor voltage limit (back-EMF with id = 0)",
    RATIO_RATE: "CVT ratio rate limit",
    POWER_SUPPLY: "generator + battery power limit",
    MOTOR_MAP_TORQUE: "motor map torque envelope ([motor.map] torque_max_N_m / torque_min_N_m)",
    MOTOR_MAP_SPEED: "motor map speed range ([motor.map] speed_rad_per_s)",
}

_TOL = 1e-12


@njit(**JIT)
def stage_kinematics(v0, v1, ds, curv, vlim, sin_grade, c):
    """The ratio-independent part of a transition: speed limit, acceleration diamond, wheel demand.

    ``curv`` (P,), P >= 2, bounds ``|Theta|`` at the points ``s_k + i ds / (P - 1)`` (each the largest of the
    sub-intervals it bounds, :meth:`dp_hev.mission.route.Route.curvature_profile`). At constant acceleration
    ``v^2`` is linear in distance, so the diamond ``|Fv / m| / ax_max + v^2 Theta / ay_max`` with ``Theta`` fixed
    is convex along a sub-interval: checked at its two points with the bound, it holds all along it.

    Returns
    -------
    (code, pw, dt) : reason code (0, :data:`SPEED_LIMIT` or :data:`ACCEL_DIAMOND`), wheel power W,
    stage time s.
    """
    if v0 > vlim * (1.0 + _TOL) or v1 > vlim * (1.0 + _TOL):
        return SPEED_LIMIT, math.nan, math.nan
    pw, dt, accel = stage_wheel_demand(v0, v1, ds, sin_grade, c)
    base = c.mass_kg * accel + c.rolling_N + c.mass_kg * c.gravity_m_per_s2 * sin_grade
    n = curv.shape[0] - 1
    u0 = v0 * v0
    du = v1 * v1 - u0
    for i in range(n + 1):
        u = v1 * v1 if i == n else u0 + du * (i / n)
        fv = base + c.drag_N_s2_per_m2 * u
        if abs(fv / c.mass_kg) / c.accel_long_max + u * curv[i] / c.accel_lat_max > 1.0 + _TOL:
            return ACCEL_DIAMOND, math.nan, math.nan
    return FEASIBLE, pw, dt


@njit(**JIT)
def kinematic_table(speeds, speeds_to, ds, curv, vlim, sin_grade, c):
    """:func:`stage_kinematics`'s reason code of every transition ``speeds[i] -> speeds_to[j]``: int8 (n, m).

    The kinematics alone (speed limit, acceleration diamond), whatever the powertrain: what bounds the speeds a
    controller can still drive (:func:`dp_hev.simulate.stepper.viable_speeds`).
    """
    code = np.empty((speeds.shape[0], speeds_to.shape[0]), np.int8)
    for i in range(speeds.shape[0]):
        for j in range(speeds_to.shape[0]):
            code[i, j] = stage_kinematics(speeds[i], speeds_to[j], ds, curv, vlim, sin_grade, c)[0]
    return code


@njit(inline="always", **JIT)
def powertrain_demand(pw, dt, ds, ratio, c):
    """The ratio-dependent part: DC-link power interval at the stage's mean motor speed.

    Returns
    -------
    (code, p_lo, p_hi) : reason code (0, motor or :data:`POWER_SUPPLY`), DC-link power bounds W.
    """
    wm = ratio * (ds / dt) / c.wheel_radius_m
    p_lo, p_hi, _, _, code = dc_power_interval(wm, pw, c)
    if code != 0:
        return code, math.nan, math.nan
    pb_max = dcdc_link_power(c.pbl_max_W, c)      # the most the battery gives over its SoC window
    if p_lo > pb_max + c.eta_r * c.pg_max_W:
        return POWER_SUPPLY, math.nan, math.nan
    return FEASIBLE, p_lo, p_hi


@njit(**JIT)
def transition(v0, v1, ds, curv, vlim, sin_grade, ratio, c):
    """One transition of one stage (:func:`stage_kinematics` then :func:`powertrain_demand`).

    Parameters
    ----------
    v0, v1 : float
        Speeds at the stage's start and end, m/s.
    ds : float
        Stage length, m.
    curv : (P,) float
        ``|Theta|`` bounds at P >= 2 equally spaced points of the stage, 1/m (:func:`stage_kinematics`).
    vlim : float
        Lowest speed limit over the stage, m/s.
    sin_grade : float
        Mean ``sin(gamma)`` over the stage.
    ratio : float
        Operating transmission ratio.

    Returns
    -------
    (code, p_lo, p_hi, dt, pw) : reason code (0 feasible), DC-link power interval W, stage time s,
    wheel power W.
    """
    nan = math.nan
    code, pw, dt = stage_kinematics(v0, v1, ds, curv, vlim, sin_grade, c)
    if code != 0:
        return code, nan, nan, nan, nan
    code, p_lo, p_hi = powertrain_demand(pw, dt, ds, ratio, c)
    if code != 0:
        return code, nan, nan, nan, nan
    return FEASIBLE, p_lo, p_hi, dt, pw


@njit(**JIT)
def ev_current(p_lo, soc, c):
    """Battery current that supplies ``p_lo`` alone (pure electric) at state of charge ``soc``, clamped to the
    C-rate limits."""
    ib = battery_current(dcdc_low_side_power(p_lo, c), soc, c)
    if math.isnan(ib) or ib > c.ib_max_A:
        return c.ib_max_A
    return max(ib, c.ib_min_A)


@njit(cache=True, parallel=True)
def stage_table_fixed(speeds, speeds_to, ds, curv, vlim, sin_grade, ratio, c, code, p_lo, p_hi, dt, ib_ev):
    """Fill the tables of a fixed-ratio stage; outputs have shape (n_v, n_v') indexed ``[v, v']``.

    ``speeds`` (n_v,) are the speed nodes at the stage's start, ``speeds_to`` (n_v',) at its end (the same
    array on a full grid; two windows of one lattice in a banded pass, :mod:`dp_hev.dp.band`).
    """
    n = speeds.shape[0]
    m = speeds_to.shape[0]
    for i in prange(n):
        for j in range(m):
            r, lo, hi, d, _ = transition(speeds[i], speeds_to[j], ds, curv, vlim, sin_grade, ratio, c)
            code[i, j] = r
            p_lo[i, j] = lo
            p_hi[i, j] = hi
            dt[i, j] = d
            ib_ev[i, j] = ev_current(lo, c.soc_ref, c) if r == 0 else math.nan


@njit(**JIT)
def transition_codes(v0, v1, ds, curv, vlim, sin_grade, ratios, c):
    """The reason code of :func:`transition` (0 feasible) at each ratio of ``ratios`` (n,), the stage's kinematics
    evaluated once (why: a controller scanning the feasible ratio band calls it every stage)."""
    out = np.empty(ratios.shape[0], np.int64)
    code, pw, d = stage_kinematics(v0, v1, ds, curv, vlim, sin_grade, c)
    if code != 0:
        out[:] = code
        return out
    for m in range(ratios.shape[0]):
        out[m] = powertrain_demand(pw, d, ds, ratios[m], c)[0]
    return out


@njit(**JIT)
def free_transition(v0, v1, ds, curv, vlim, sin_grade, ratios, c):
    """The transition with the ratio of ``ratios`` that needs the least DC-link power (``free`` mode).

    Returns
    -------
    (code, p_lo, p_hi, dt, pw, ratio) : as :func:`transition`, plus the chosen ratio. Where no ratio is
    feasible, ``code`` is the reason for the first ratio tried.
    """
    nan = math.nan
    code, pw, d = stage_kinematics(v0, v1, ds, curv, vlim, sin_grade, c)
    if code != 0:
        return code, nan, nan, nan, nan, nan
    best = math.inf
    first = 0
    out = (0, nan, nan, nan, nan, nan)
    for m in range(ratios.shape[0]):
        r, lo, hi = powertrain_demand(pw, d, ds, ratios[m], c)
        if r == 0:
            if lo < best:
                best = lo
                out = (0, lo, hi, d, pw, ratios[m])
        elif first == 0:
            first = r
    if best < math.inf:
        return out
    return (first, nan, nan, nan, nan, nan)


@njit(cache=True, parallel=True)
def stage_table_free(speeds, speeds_to, ds, curv, vlim, sin_grade, ratios, c, code, p_lo, p_hi, dt, ib_ev, ratio_op):
    """Fill the tables of a free-ratio stage (:func:`free_transition` per transition).

    Outputs have shape (n_v, n_v'); ``ratio_op`` holds the chosen ratio. Speeds as :func:`stage_table_fixed`.
    """
    n = speeds.shape[0]
    m = speeds_to.shape[0]
    for i in prange(n):
        for j in range(m):
            r, lo, hi, d, _, rat = free_transition(speeds[i], speeds_to[j], ds, curv, vlim, sin_grade, ratios, c)
            code[i, j] = r
            p_lo[i, j] = lo
            p_hi[i, j] = hi
            dt[i, j] = d
            ratio_op[i, j] = rat
            ib_ev[i, j] = ev_current(lo, c.soc_ref, c) if r == 0 else math.nan


@njit(cache=True, parallel=True)
def stage_table_state(speeds, speeds_to, ds, curv, vlim, sin_grade, ratios, ratios_to, half, c, code, p_lo, p_hi, dt,
                      ib_ev):
    """Fill the tables of a ratio-state stage; outputs have shape (n_N, n_v, n_v', n_N') ``[N, v, v', N']``.

    ``ratios`` (n_N,) at the stage's start and ``ratios_to`` (n_N,) at its end are windows of one uniform
    lattice of spacing ``2 half`` (the same array on a full grid): the operating ratio ``(N_a + N_b)/2``
    then takes ``2 n_N - 1`` values (index ``a + b``), each evaluated once per speed transition. Speeds as
    :func:`stage_table_fixed`.
    """
    nr = ratios.shape[0]
    n = speeds.shape[0]
    n_to = speeds_to.shape[0]
    base = 0.5 * (ratios[0] + ratios_to[0])
    for i in prange(n):
        m_code = np.empty(2 * nr - 1, np.int8)
        m_lo = np.empty(2 * nr - 1)
        m_hi = np.empty(2 * nr - 1)
        for j in range(n_to):
            r0, pw, d = stage_kinematics(speeds[i], speeds_to[j], ds, curv, vlim, sin_grade, c)
            if r0 == 0:
                for m in range(2 * nr - 1):
                    r, lo, hi = powertrain_demand(pw, d, ds, base + m * half, c)
                    m_code[m] = r
                    m_lo[m] = lo
                    m_hi[m] = hi
            for a in range(nr):
                for b in range(nr):
                    r = r0
                    if r == 0:
                        if abs(ratios_to[b] - ratios[a]) > c.ratio_rate_max_per_s * d * (1.0 + 1e-9):
                            r = RATIO_RATE
                        else:
                            r = m_code[a + b]
                    code[a, i, j, b] = r
                    if r == 0:
                        p_lo[a, i, j, b] = m_lo[a + b]
                        p_hi[a, i, j, b] = m_hi[a + b]
                        dt[a, i, j, b] = d
                        ib_ev[a, i, j, b] = ev_current(m_lo[a + b], c.soc_ref, c)
                    else:
                        p_lo[a, i, j, b] = math.nan
                        p_hi[a, i, j, b] = math.nan
                        dt[a, i, j, b] = math.nan
                        ib_ev[a, i, j, b] = math.nan
