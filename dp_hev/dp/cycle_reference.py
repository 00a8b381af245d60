"""Plain-NumPy twin of :func:`dp_hev.dp.cycle_solver.cycle_demand_kernel` (test oracle).

Vectorised the way a NumPy user would write it: every step x every searched ratio at once, the least DC-link
demand per step by ``argmin`` over the feasible ratios.
"""

from __future__ import annotations

import numpy as np

from ..model import powertrain_reference as ref

__all__ = ["cycle_demand_reference"]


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
