"""Plain-NumPy twins of :func:`dp_hev.dp.cycle_solver.cycle_demand_kernel` and
:func:`~dp_hev.dp.cycle_solver.rollout_cycle_kernel` (test oracles).

Written the way a NumPy user would: the demand with every step x every searched ratio at once (the least DC-link
demand per step by ``argmin`` over the feasible ratios); the rollout step by step with all candidate currents at once
(the flat ``argmin`` over engine state x current).
"""

from __future__ import annotations

import numpy as np

from ..model import powertrain_reference as ref

__all__ = ["cycle_demand_reference", "rollout_cycle_reference"]


def cycle_demand_reference(v, time_s, sin_grade, ratios, standstill_ratio, c):
    """Same arguments and returns as :func:`~dp_hev.dp.cycle_solver.cycle_demand_kernel`."""
    v, t, g = (np.asarray(a, float) for a in (v, time_s, sin_grade))
    ratios = np.asarray(ratios, float)
    v0, v1 = v[:-1], v[1:]
    dt = np.diff(t)
    sg = 0.5 * (g[:-1] + g[1:])
    moving = v0 + v1 > 0.0
    ds = np.where(moving, 0.5 * (v0 + v1) * dt, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        pw, _, _ = ref.stage_wheel_demand(v0, v1, np.where(moving, ds, 1.0), sg, c)
        ww = 0.5 * (v0 + v1) / c.wheel_radius_m
        lo, hi, _, _, code = ref.dc_power_interval(ww[:, None] * ratios[None, :], pw[:, None], c)
    ok = (code == 0) & moving[:, None]
    lo_ok = np.where(ok, lo, np.inf)
    j = np.argmin(lo_ok, axis=1)
    rows = np.arange(v0.size)
    feasible = ok.any(axis=1) | ~moving
    fail = np.flatnonzero(~feasible)
    K = v0.size
    zero = np.zeros(K)
    p_lo = np.where(moving, lo[rows, j], 0.0)
    p_hi = np.where(moving, hi[rows, j], 0.0)
    ratio = np.where(moving, ratios[j], standstill_ratio)
    pw = np.where(moving, pw, 0.0)
    if fail.size:
        k = int(fail[0])
        keep = np.arange(K) < k
        return (np.where(keep, p_lo, 0.0), np.where(keep, p_hi, 0.0), np.where(np.arange(K) <= k, dt, 0.0),
                np.where(keep, ds, 0.0), np.where(keep, pw, 0.0),
                np.where(keep, ratio, 0.0), np.where(np.arange(K) <= k, sg, 0.0), k, int(code[k, -1]))
    return p_lo, p_hi, dt, np.where(moving, ds, zero), pw, ratio, sg, -1, 0


def _ev_current(p_lo, soc, c):
    ib = ref.battery_current(ref.dcdc_low_side_power(p_lo, c), soc, c)
    ib = float(ib)
    return c.ib_max_A if (np.isnan(ib) or ib > c.ib_max_A) else max(ib, c.ib_min_A)


def _interp_soc(vrow, socs, s):
    step = socs[1] - socs[0]
    x = (s - socs[0]) / step
    i = np.clip(np.floor(x).astype(np.int64), 0, socs.size - 2)
    w = np.clip(x - i, 0.0, 1.0)
    a, b = vrow[i], vrow[i + 1]
    with np.errstate(invalid="ignore"):
        val = np.where(w > 0, (1 - w) * a + w * b, a)
    return np.where((x >= 0) & (x <= socs.size - 1) & np.isfinite(val), val, np.inf)


def rollout_cycle_reference(V, socs, p_lo, p_hi, dt, soc0, fine, c):
    """Same arguments and returns as :func:`~dp_hev.dp.cycle_solver.rollout_cycle_kernel`: per step all candidate
    currents at once, the flat ``argmin`` over (engine state, current)."""
    K, n_e = dt.size, V.shape[1]
    ib, engine_on = np.zeros(K), np.ones(K)
    soc, e_prev = soc0, 0
    for k in range(K):
        cand = np.append(fine, _ev_current(p_lo[k], soc, c))
        fuel, _, ok = ref.split_fuel(cand, soc, p_lo[k], p_hi[k], dt[k], c)
        s1 = soc - cand * dt[k] / c.capacity_C
        totals = [np.where(ok, fuel, np.inf) + _interp_soc(V[k + 1, 0], socs, s1)
                  + (c.start_penalty_kg if e_prev == 1 else 0.0)]
        if n_e == 2:
            alone = ref.battery_alone(cand, soc, p_lo[k], p_hi[k], c)
            totals.append(np.where(alone, 0.0, np.inf) + _interp_soc(V[k + 1, 1], socs, s1))
        total = np.array(totals)
        e, j = np.unravel_index(int(np.argmin(total)), total.shape)
        if not np.isfinite(total[e, j]):
            return ib, engine_on, k
        ib[k], engine_on[k] = cand[j], 1.0 - e
        soc, e_prev = s1[j], int(e)
    return ib, engine_on, -1
