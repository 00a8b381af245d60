"""Plain-NumPy twins of :mod:`dp_hev.dp.speed_ratio_repair`'s kernels (test oracles), vectorised."""

from __future__ import annotations

import numpy as np

from .rate_repair_reference import fixed_charge_fuel
from .speed_ratio_repair import RATE_SLACK
from .stage_tables import ACCEL_DIAMOND, SPEED_LIMIT
from .stage_tables_reference import transition_table

__all__ = ["speed_ratio_costs", "speed_ratio_dp"]


def speed_ratio_costs(v_nodes, v_ok, dq, soc, engine_on, ds, curv, vlim, sin_grade, op_base, half, n_op, c,
                      charge_kg_per_As):
    """Twin of :func:`dp_hev.dp.speed_ratio_repair.speed_ratio_costs`; returns ``(fuel, dt)``."""
    K = dq.shape[0]
    fuel = np.full((K, v_nodes.shape[1], v_nodes.shape[1], n_op), np.inf)
    dt = np.full((K, v_nodes.shape[1], v_nodes.shape[1]), np.nan)
    for k in range(K):
        v0 = v_nodes[k][:, None, None]
        v1 = v_nodes[k + 1][None, :, None]
        op = (op_base[k] + half * np.arange(n_op))[None, None, :]
        code, lo, hi, d, _ = transition_table(v0, v1, ds[k], np.asarray(curv[k], float), vlim[k], sin_grade[k], op, c)
        exists = v_ok[k][:, None, None] & v_ok[k + 1][None, :, None]
        # the stage time wherever the kinematics allow the transition, whatever the powertrain can do
        kin_ok = exists[..., 0] & (code[..., 0] != SPEED_LIMIT) & (code[..., 0] != ACCEL_DIAMOND)
        dt[k] = np.where(kin_ok, 2.0 * ds[k] / (v_nodes[k][:, None] + v_nodes[k + 1][None, :]), np.nan)
        f, _ = fixed_charge_fuel(lo, hi, d, dq[k] / d, soc[k], engine_on[k] != 0.0, charge_kg_per_As, c,
                                 (code == 0) & exists)
        fuel[k] = f
    return fuel, dt


def speed_ratio_dp(fuel, dt, r_off, step, rate_max, mu, end_node, n_r):
    """Twin of :func:`dp_hev.dp.speed_ratio_repair.speed_ratio_dp`; returns ``(J, choice)``."""
    K, n_w = fuel.shape[0], fuel.shape[1]
    J = np.full((K + 1, n_w, n_r), np.inf)
    J[K, end_node] = 0.0
    choice = np.full((K, n_w, n_r), -1, np.int64)
    a = np.arange(n_r)[:, None]
    b = np.arange(n_r)[None, :]
    for k in range(K - 1, -1, -1):
        ga, gb = r_off[k] + a, r_off[k + 1] + b
        # total[i, a, j, b]
        d = dt[k][:, None, :, None]
        allowed = np.abs(gb - ga)[None, :, None, :] * step <= rate_max * d * (1.0 + RATE_SLACK) + 1e-9 * step
        f = fuel[k][:, :, (a + b)]                                       # (i, j, a, b)
        total = np.transpose(f, (0, 2, 1, 3)) + mu * d + J[k + 1][None, None, :, :]
        total = np.where(allowed & np.isfinite(d), total, np.inf)
        flat = total.reshape(n_w, n_r, n_w * n_r)
        arg = np.argmin(flat, axis=2)
        J[k] = np.take_along_axis(flat, arg[..., None], axis=2)[..., 0]
        choice[k] = np.where(np.isfinite(J[k]), arg, -1)
    return J, choice
