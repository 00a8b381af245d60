"""Numba kernels of the forward rollout (docs/model.md §3): re-optimised controls, continuous SoC.

From the initial state the rollout walks the stages forward. At each stage it re-optimises the
control over every feasible next speed (and ratio) node and a fine battery-current grid (plus the
pure-electric point), scoring each by its stage cost plus the *linearly interpolated* stored
``V_{k+1}`` at the continuous next SoC. The SoC is therefore not snapped to nodes.

They have no NumPy twin: the rollout is tested end to end (a store's rollout reproduces the solve, and every
trajectory re-simulates through the exact model).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .bellman import stage_cost, control_current
from ..base.numba_config import JIT, POWER_TOL_W
from ..model.powertrain import (battery_voc_rb, dc_power_interval, dcdc_link_power, fuel_rate,
                                inverter_ac_power, motor_d_current, motor_q_current, motor_torque, operating_current,
                                transmission_wheel_power)
from .stage_tables import RATIO_RATE, ev_current, free_transition, transition

__all__ = ["interp_soc", "rollout_path", "stage_details", "N_DETAILS", "DETAIL_NAMES"]


@njit(inline="always", **JIT)
def interp_soc(vn, x):
    """Linear interpolation of ``vn`` (n_soc,) at fractional node index ``x``; ``inf`` outside the window."""
    n = vn.shape[0]
    if x < -1e-9 or x > n - 1 + 1e-9:
        return math.inf
    if x <= 0.0:
        return vn[0]
    if x >= n - 1:
        return vn[n - 1]
    q = int(math.floor(x))
    w = x - q
    if w == 0.0:
        return vn[q]
    return (1.0 - w) * vn[q] + w * vn[q + 1]


@njit(inline="always", **JIT)
def _table_control(u, ib_grid, ib_ev, voc, r_dis, r_chg, eta_dc):
    """Battery current and DC-link power of control ``u`` (the grid, then the pure-electric current) with the battery
    table's voltage and resistances at the stage's SoC (scalars, so the call copies no constants)."""
    ib = ib_grid[u] if u < ib_grid.shape[0] else ib_ev
    pbl = ib * (voc - (r_dis if ib > 0.0 else r_chg) * ib)
    return ib, (pbl * eta_dc if pbl > 0.0 else pbl / eta_dc)


@njit(inline="always", **JIT)
def _candidate(mode, v0, v1, ds, curv, vlim, grade, ratio_from, ratio_to, search_ratios, c):
    if mode == 0:
        r, lo, hi, d, pw = transition(v0, v1, ds, curv, vlim, grade, ratio_from, c)
        return r, lo, hi, d, pw, ratio_from
    if mode == 1:
        return free_transition(v0, v1, ds, curv, vlim, grade, search_ratios, c)
    rop = 0.5 * (ratio_from + ratio_to)
    r, lo, hi, d, pw = transition(v0, v1, ds, curv, vlim, grade, rop, c)
    if r == 0 and abs(ratio_to - ratio_from) > c.ratio_rate_max_per_s * d * (1.0 + 1e-9):
        r = RATIO_RATE
    return r, lo, hi, d, pw, rop


@njit(inline="always", **JIT)
def interp_speed_soc(V_k, b, q, wv, x):
    """Bilinear interpolation of ``V_k[b]`` (n_v, n_soc) at speed node ``q + wv`` and SoC index ``x``."""
    a = interp_soc(V_k[b, q], x)
    if wv == 0.0:
        return a
    return (1.0 - wv) * a + wv * interp_soc(V_k[b, q + 1], x)


@njit(inline="always", **JIT)
def _engine_step(e_prev, e, n_e, penalty, stay):
    """Extra cost of engine option ``e`` (0 running, 1 stopped) after ``e_prev``: the start penalty for a
    start; at an intermediate stop (``stay`` = idle fuel of its dwell, kg) a running engine that runs on
    either idled through the dwell or was stopped and restarted, whichever is cheaper. ``-1`` when the
    option does not exist (the engine always runs)."""
    if e >= n_e:
        return -1.0
    if n_e == 1:
        return 0.0
    if e_prev == 1:
        return penalty if e == 0 else 0.0
    return min(stay, penalty) if e == 0 else 0.0


@njit(**JIT)
def _last_stage_value(V_K, mode, v1, v_end, ratio1, ratios, r_off, search_ratios, ds, curv, vlim, grade, ib_grid,
                      pb_grid, soc1, soc_min, inv_step, mu, e_prev, n_e, penalty, stay, c):
    """Exact cost-to-go of the final stage from a continuous speed ``v1``, SoC ``soc1`` and engine block
    ``e_prev``.

    The final stage must end at ``v_min`` (a node), so its cost-to-go needs no interpolation in speed:
    evaluating it exactly makes the rolled-out trip time vary smoothly with ``mu`` where the
    interpolated value would make the penultimate speed jump between nodes. ``V_K`` holds the ratio
    window starting at global ratio node ``r_off``.
    """
    best = math.inf
    n_r = V_K.shape[0] // n_e if mode == 2 else 1
    n_u = ib_grid.shape[0]
    table = c.battery_model != 0.0
    voc, r_dis = battery_voc_rb(1.0, soc1, c)         # the battery at the stage's SoC (a table's; else the constants)
    r_chg = battery_voc_rb(-1.0, soc1, c)[1]
    for b in range(n_r):
        r, lo, hi, d, w, rop = _candidate(mode, v1, v_end, ds, curv, vlim, grade, ratio1, ratios[r_off + b],
                                          search_ratios, c)
        if r != 0:
            continue
        ib_ev = ev_current(lo, soc1, c)
        for e in range(2):
            extra = _engine_step(e_prev, e, n_e, penalty, stay)
            if extra < 0.0:
                continue
            for u in range(n_u + 1):
                if table:
                    ib, pb = _table_control(u, ib_grid, ib_ev, voc, r_dis, r_chg, c.eta_dc)
                else:
                    ib, pb = control_current(u, ib_grid, pb_grid, ib_ev, c)
                cost = stage_cost(pb, lo, hi, d, mu, c, 1.0 - e)
                if cost == math.inf:
                    continue
                val = cost + extra + interp_soc(V_K[e * n_r + b, 0], (soc1 - ib * d / c.capacity_C - soc_min) * inv_step)
                if val < best:
                    best = val
    return best


@njit(cache=True, parallel=True)
def rollout_path(V, mus, k_start, mode, speeds, speed_sub, ratios, search_ratios, ds, curv, vlim, grade,
                 ib_fine, pb_fine, ib_grid, pb_grid, soc_min, soc_step, c, v_path, ir_path, soc_path, ib_path, ratio_op, p_lo, p_hi,
                 dt, pw, e_path, stay_fuel, v_off, r_off):
    """Roll out the optimal path from stage ``k_start`` with continuous speed and SoC.

    Next speeds are searched on a grid ``speed_sub`` times finer than the speed nodes (which it
    contains, so the final ``v_min`` is reachable exactly); the stored value functions are
    interpolated bilinearly in speed and SoC. Ratios stay on their nodes (``state`` mode). At the
    penultimate stage the final stage's cost-to-go is evaluated exactly (:func:`_last_stage_value`,
    with the backward pass's controls ``ib_grid``) instead of interpolated.

    Parameters
    ----------
    V : ndarray (K+1, n_e * n_r, n_w, n_soc)
        Stored value functions; ``n_e = 2`` with engine start/stop (block 0 engine on, block 1 off). At
        boundary ``k`` they hold the speed nodes ``v_off[k] ... v_off[k] + n_w - 1`` and the ratio nodes
        ``r_off[k] ... r_off[k] + n_r - 1`` of the lattice (a band, :mod:`dp_hev.dp.band`; all of them,
        offsets 0, on a full grid); next speeds outside the window are not candidates.
    mus : ndarray (K,)
        Time multiplier of each stage's cost, kg/s.
    k_start : int
        First stage to roll out; the start state is read from ``v_path[k_start]``,
        ``ir_path[k_start]``, ``soc_path[k_start]``, ``e_path[k_start]``. With ``k_start = 0`` and
        ``mode = 2`` the initial ratio node is chosen optimally.
    mode : int
        0 fixed, 1 free, 2 state.
    speeds : (n_v,) speed nodes of the lattice (uniform); ``speed_sub`` : int, search refinement.
    ds, vlim, grade : (K,)
        Stage length (m), speed limit (m/s), mean sin(grade) of every stage.
    curv : (K, P)
        The stages' curvature points, 1/m (:func:`dp_hev.dp.stage_tables.stage_kinematics`).
    v_path, ir_path, soc_path : (K+1,)
        Speed (m/s), global ratio node index, SoC (input at ``k_start``, output after).
    ib_path, ratio_op, p_lo, p_hi, dt, pw : (K,)
        Output per-stage battery current (A), operating ratio, DC-link interval (W), stage time (s),
        wheel power (W).
    e_path : (K+1,) int
        Engine block at each boundary, i.e. during the stage before it (0 running, 1 stopped); input at
        ``k_start`` (0 at the start of a mission), output after.
    stay_fuel : (K+1,)
        Idle fuel of the dwell at each boundary, kg (0 where there is no stop; used with start/stop).
    v_off, r_off : (K+1,) int64
        First lattice speed / ratio node of each boundary's window.

    Returns
    -------
    int
        ``K`` on success, else the first stage with no feasible control.
    """
    K = V.shape[0] - 1
    n_e = 2 if c.start_stop != 0.0 else 1
    n_r = V.shape[1] // n_e if mode == 2 else 1
    penalty = c.start_penalty_kg
    n_w = V.shape[2]
    n_f = ib_fine.shape[0]
    v_min = speeds[0]
    dv = (speeds[1] - speeds[0]) / speed_sub
    soc = soc_path[k_start]
    v = v_path[k_start]
    ir = ir_path[k_start]
    e_prev = e_path[k_start]
    inv_step = 1.0 / soc_step
    table = c.battery_model != 0.0
    if mode == 2 and k_start == 0:
        best = math.inf
        x0 = (soc - soc_min) * inv_step
        for a in range(n_r):
            val = interp_soc(V[0, e_prev * n_r + a, 0], x0)
            if val < best:
                best = val
                ir = r_off[0] + a
        ir_path[0] = ir
    a_lim = c.accel_long_max + (c.rolling_N + c.drag_N_s2_per_m2 * speeds[speeds.shape[0] - 1] ** 2) / c.mass_kg + 1.0
    n_to = n_r if mode == 2 else 1
    n_cand = (n_w - 1) * speed_sub + 1
    # each next-speed candidate's best control, found in parallel (prange), then the first best in candidate order:
    # the serial loop's choice exactly, whatever the number of threads
    c_val = np.empty(n_cand)
    c_b = np.empty(n_cand, np.int64)
    c_e = np.empty(n_cand, np.int64)
    c_ib = np.empty(n_cand)
    c_out = np.empty((n_cand, 5))          # rop, lo, hi, d, w of the candidate's best
    # the candidates interleaved (every 8th in turn): the feasible ones lie in a band around the speed now, and the
    # static equal blocks of prange would give one thread most of them
    order = np.argsort(np.arange(n_cand) % 8, kind="mergesort")
    for k in range(k_start, K):
        mu = mus[k]
        voc, r_dis = battery_voc_rb(1.0, soc, c)      # the battery at the stage's starting SoC
        r_chg = battery_voc_rb(-1.0, soc, c)[1]
        jf0 = v_off[k + 1] * speed_sub
        for t2 in prange(n_cand):
            t = order[t2]
            jf = jf0 + t
            c_val[t] = math.inf
            c_b[t] = -1
            v1 = v_min + jf * dv
            if abs(v1 * v1 - v * v) > 2.0 * ds[k] * a_lim:
                continue
            q = t // speed_sub
            wv = (t % speed_sub) / speed_sub
            best = math.inf
            for b in range(n_to):
                r, lo, hi, d, w, rop = _candidate(mode, v, v1, ds[k], curv[k], vlim[k], grade[k],
                                                  ratios[ir], ratios[r_off[k + 1] + b], search_ratios, c)
                if r != 0:
                    continue
                ib_ev = ev_current(lo, soc, c)
                for e in range(2):
                    extra = _engine_step(e_prev, e, n_e, penalty, stay_fuel[k])
                    if extra < 0.0:
                        continue
                    for u in range(n_f + 1):
                        if table:
                            ib, pb = _table_control(u, ib_fine, ib_ev, voc, r_dis, r_chg, c.eta_dc)
                        else:
                            # (the constant battery's small call, which LLVM inlines: a larger callee
                            # would be a real call copying the constants, 2.5x the rollout's time)
                            ib, pb = control_current(u, ib_fine, pb_fine, ib_ev, c)
                        cost = stage_cost(pb, lo, hi, d, mu, c, 1.0 - e)
                        if cost == math.inf:
                            continue
                        cost += extra
                        soc1 = soc - ib * d / c.capacity_C
                        if k == K - 2:
                            val = cost + _last_stage_value(V[K], mode, v1, v_min, ratios[r_off[k + 1] + b], ratios,
                                                           r_off[K], search_ratios,
                                                           ds[K - 1], curv[K - 1], vlim[K - 1], grade[K - 1], ib_grid,
                                                           pb_grid, soc1, soc_min, inv_step, mus[K - 1], e, n_e,
                                                           penalty, stay_fuel[K - 1], c)
                        else:
                            val = cost + interp_speed_soc(V[k + 1], e * n_r + b, q, wv, (soc1 - soc_min) * inv_step)
                        if val < best:
                            best = val
                            c_val[t] = val
                            c_b[t] = b
                            c_e[t] = e
                            c_ib[t] = ib
                            c_out[t, 0] = rop
                            c_out[t, 1] = lo
                            c_out[t, 2] = hi
                            c_out[t, 3] = d
                            c_out[t, 4] = w
        best = math.inf
        t_best = -1
        for t in range(n_cand):
            if c_b[t] >= 0 and c_val[t] < best:
                best = c_val[t]
                t_best = t
        if t_best < 0:
            return k
        b_best = c_b[t_best]
        ratio_op[k] = c_out[t_best, 0]
        p_lo[k] = c_out[t_best, 1]
        p_hi[k] = c_out[t_best, 2]
        dt[k] = c_out[t_best, 3]
        pw[k] = c_out[t_best, 4]
        ib_path[k] = c_ib[t_best]
        soc = soc - c_ib[t_best] * dt[k] / c.capacity_C
        v = v_min + (jf0 + t_best) * dv
        ir = r_off[k + 1] + b_best if mode == 2 else b_best
        e_prev = c_e[t_best]
        v_path[k + 1] = v
        ir_path[k + 1] = ir
        soc_path[k + 1] = soc
        e_path[k + 1] = e_prev
    return K


#: Columns of the :func:`stage_details` output, in order.
DETAIL_NAMES = (
    "battery_low_side_power", "battery_power", "rectifier_power", "generator_power", "dc_link_power",
    "motor_electric_power", "motor_speed", "motor_current", "motor_torque", "motor_power", "wheel_power",
    "brake_power", "fuel_mass_rate", "motor_d_current", "battery_open_circuit_voltage", "battery_resistance",
)
N_DETAILS = len(DETAIL_NAMES)


@njit(cache=True)
def stage_details(v0, v1, ratio_op, ib, soc, p_lo, pw, dt, engine_on, c, out):
    """Every power of the chain for each rolled-out stage, forward from the controls.

    Parameters
    ----------
    v0, v1, ratio_op, ib, soc, p_lo, pw, dt : (K,)
        Stage start/end speeds (m/s), operating ratio, battery current (A), SoC at the stage's start (the
        battery's voltage and resistance, docs/model.md §9), lowest DC-link power (W), wheel power (W), stage
        time (s).
    engine_on : (K,)
        1.0 where the engine runs in the stage, 0.0 where it is off (start/stop; no fuel, no generation).
    out : (K, N_DETAILS)
        Columns named by :data:`DETAIL_NAMES` (W, rad/s, A, N m, kg/s).
    """
    for k in range(v0.shape[0]):
        voc, rb = battery_voc_rb(ib[k], soc[k], c)
        pbl = ib[k] * (voc - rb * ib[k])
        pb = dcdc_link_power(pbl, c)
        pr = max(0.0, p_lo[k] - pb)
        if engine_on[k] == 0.0 and pr <= POWER_TOL_W:
            pr = 0.0    # a stopped engine: what the battery leaves is rounding (the DP's tolerance)
        pg = pr / c.eta_r
        pdc = pr + pb
        pe = inverter_ac_power(pdc, c)
        wm = ratio_op[k] * (0.5 * (v0[k] + v1[k])) / c.wheel_radius_m
        if wm > 0.0:
            lo, hi, x_lo, x_hi, _ = dc_power_interval(wm, pw[k], c)
            x = operating_current(wm, pdc, lo, hi, x_lo, x_hi, pr > 0.0, c)
            tm = motor_torque(wm, x, c)          # x: the q-axis current, or the torque of a motor map
            iq = motor_q_current(x, c)
            i_d = motor_d_current(wm, iq, c)[0] if c.field_weakening != 0.0 else 0.0
        else:  # standstill (drive cycles): the motor is idle
            iq = motor_q_current(0.0, c)
            tm = 0.0
            i_d = 0.0
        pm = wm * tm
        pt = transmission_wheel_power(pm, c)
        ph = pw[k] - pt
        if ph > 0.0:  # rounding: no brake while motoring
            ph = 0.0
        out[k, 0] = pbl
        out[k, 1] = pb
        out[k, 2] = pr
        out[k, 3] = pg
        out[k, 4] = pdc
        out[k, 5] = pe
        out[k, 6] = wm
        out[k, 7] = iq
        out[k, 8] = tm
        out[k, 9] = pm
        out[k, 10] = pt
        out[k, 11] = ph
        out[k, 12] = engine_on[k] * fuel_rate(pg, c)
        out[k, 13] = i_d
        out[k, 14] = voc
        out[k, 15] = rb
