"""Plain-NumPy twin of :mod:`dp_hev.dp.stage_tables` (test oracle), vectorised over all transitions."""

from __future__ import annotations

import numpy as np

from ..model import powertrain_reference as ref
from .stage_tables import ACCEL_DIAMOND, POWER_SUPPLY, RATIO_RATE, SPEED_LIMIT

__all__ = ["transition_table", "stage_table_state"]


def transition_table(v0, v1, ds, curv, vlim, sin_grade, ratio, c):
    """Broadcasting twin of :func:`dp_hev.dp.stage_tables.transition`: returns (code, p_lo, p_hi, dt, ib_ev).

    ``curv``: the curvature points of the stage on a last axis of length P >= 2 that broadcasts against the
    transitions' shape plus that axis (a scalar: the same curvature at both ends).
    """
    v0, v1, ratio = np.broadcast_arrays(np.asarray(v0, float), np.asarray(v1, float), np.asarray(ratio, float))
    tol = 1e-12
    pw, dt, accel = ref.stage_wheel_demand(v0, v1, ds, sin_grade, c)
    base = c.mass_kg * accel + c.rolling_N + c.mass_kg * c.gravity_m_per_s2 * sin_grade
    curv = np.asarray(curv, float)
    curv = np.full(2, float(curv)) if curv.ndim == 0 else curv
    n = curv.shape[-1] - 1
    diamond = np.zeros(v0.shape, bool)
    for i in range(n + 1):
        u = v1 ** 2 if i == n else v0 ** 2 + (v1 ** 2 - v0 ** 2) * (i / n)
        fv = base + c.drag_N_s2_per_m2 * u
        diamond |= np.abs(fv / c.mass_kg) / c.accel_long_max + u * curv[..., i] / c.accel_lat_max > 1 + tol
    wm = ratio * (ds / dt) / c.wheel_radius_m
    p_lo, p_hi, _, _, mcode = ref.dc_power_interval(wm, pw, c)
    pb_max = ref.dcdc_link_power(c.pbl_max_W, c)
    code = np.where((v0 > vlim * (1 + tol)) | (v1 > vlim * (1 + tol)), SPEED_LIMIT,
                    np.where(diamond, ACCEL_DIAMOND,
                             np.where(mcode != 0, mcode, np.where(p_lo > pb_max + c.eta_r * c.pg_max_W, POWER_SUPPLY, 0))))
    ok = code == 0
    ib = ref.battery_current(ref.dcdc_low_side_power(p_lo, c), c.soc_ref, c)
    ib = np.where(np.isnan(ib) | (ib > c.ib_max_A), c.ib_max_A, np.maximum(ib, c.ib_min_A))
    nan = np.nan
    return (code, np.where(ok, p_lo, nan), np.where(ok, p_hi, nan), np.where(ok, dt, nan), np.where(ok, ib, nan))


def stage_table_state(speeds, ds, curv, vlim, sin_grade, ratios, c, speeds_to=None, ratios_to=None):
    """Twin of :func:`dp_hev.dp.stage_tables.stage_table_state`, arrays of shape (n_N, n_v, n_v', n_N').

    ``speeds_to``, ``ratios_to``: the nodes at the stage's end (default: the same as at its start).
    """
    speeds_to = speeds if speeds_to is None else speeds_to
    ratios_to = ratios if ratios_to is None else ratios_to
    a = ratios[:, None, None, None]
    b = ratios_to[None, None, None, :]
    v0, v1 = speeds[None, :, None, None], speeds_to[None, None, :, None]
    code, p_lo, p_hi, dt, ib = transition_table(v0, v1, ds, curv, vlim, sin_grade, 0.5 * (a + b), c)
    # the rate limit is checked right after the kinematics, before the motor
    kinematic_ok = (code != SPEED_LIMIT) & (code != ACCEL_DIAMOND)
    rate = kinematic_ok & (np.abs(b - a) > c.ratio_rate_max_per_s * (2 * ds / (v0 + v1)) * (1 + 1e-9))
    code = np.where(rate, RATIO_RATE, code)
    ok = code == 0
    return code, np.where(ok, p_lo, np.nan), np.where(ok, p_hi, np.nan), np.where(ok, dt, np.nan), np.where(ok, ib, np.nan)
