"""Plain-NumPy twins of :mod:`dp_hev.dp.rate_repair`'s kernels (test oracles), vectorised."""

from __future__ import annotations

import numpy as np

from ..base.numba_config import POWER_TOL_W
from ..model import powertrain_reference as ref
from .rate_repair import RATE_SLACK
from .stage_tables_reference import transition_table

__all__ = ["operating_ratio_costs", "fixed_charge_fuel", "ratio_path_dp"]


def operating_ratio_costs(v, ib, soc, engine_on, ds, curv, vlim, sin_grade, op_ratios, c, charge_kg_per_As):
    """Twin of :func:`dp_hev.dp.rate_repair.operating_ratio_costs`; returns ``(cost, p_lo, p_hi, ib)``, (K, m)."""
    col = lambda x: np.asarray(x, float)[:, None]  # noqa: E731
    code, lo, hi, dt, _ = transition_table(col(v[:-1]), col(v[1:]), col(np.broadcast_to(ds, np.shape(ib))),
                                               np.asarray(curv, float)[:, None, :], col(vlim), col(sin_grade),
                                               np.asarray(op_ratios, float)[None, :], c)
    cost, i = fixed_charge_fuel(lo, hi, dt, np.broadcast_to(col(ib), lo.shape), np.broadcast_to(col(soc), lo.shape),
                                col(engine_on) != 0.0, charge_kg_per_As, c, code == 0)
    ok = np.isfinite(cost)
    nan = np.nan
    return cost, np.where(ok, lo, nan), np.where(ok, hi, nan), np.where(ok, i, nan)


def fixed_charge_fuel(lo, hi, dt, ib_path, soc, on, charge_kg_per_As, c, feasible):
    """Twin of :func:`dp_hev.dp.rate_repair.fixed_charge_fuel`, broadcasting; ``feasible`` where the demand exists.

    Returns ``(cost, ib)``: ``inf`` / NaN where infeasible.
    """
    gen_max = c.eta_r * c.pg_max_W
    pb_path = ref.dcdc_link_power(ref.battery_low_side_power(ib_path, soc, c), c)
    # the generator at its limit: the battery covers the excess (as the kernel, via the pure-electric current)
    over = on & (lo - pb_path > gen_max)
    ib_excess = _ev_current(lo - gen_max * (1.0 - 1e-9), soc, c)
    i = np.where(on, np.where(over, ib_excess, ib_path), _ev_current(lo, soc, c))
    pb = ref.dcdc_link_power(ref.battery_low_side_power(i, soc, c), c)
    pr = np.maximum(lo - pb, 0.0)
    pg = pr / c.eta_r
    running = dt * ref.fuel_rate(np.minimum(pg, c.pg_max_W), c)
    in_rate = (ib_path >= c.ib_min_A) & (ib_path <= c.ib_max_A)
    ok = feasible & (pb <= hi + POWER_TOL_W) & np.where(on, (pg <= c.pg_max_W) & in_rate, pr <= POWER_TOL_W)
    cost = np.where(on, running, 0.0) + charge_kg_per_As * (i - ib_path) * dt
    return np.where(ok, cost, np.inf), np.where(ok, i, np.nan)


def _ev_current(p, soc, c):
    """Twin of :func:`dp_hev.dp.stage_tables.ev_current`: the current supplying DC-link power ``p`` alone."""
    ib = ref.battery_current(ref.dcdc_low_side_power(p, c), soc, c)
    return np.where(np.isnan(ib) | (ib > c.ib_max_A), c.ib_max_A, np.maximum(ib, c.ib_min_A))


def ratio_path_dp(cost, dt, nodes, rate_max):
    """Twin of :func:`dp_hev.dp.rate_repair.ratio_path_dp`; returns ``(J, choice)``."""
    n = nodes.size
    K = cost.shape[0]
    a = np.arange(n)[:, None]
    b = np.arange(n)[None, :]
    nxt = np.zeros(n)
    choice = np.empty((K, n), np.int64)
    for k in range(K - 1, -1, -1):
        allowed = np.abs(nodes[b] - nodes[a]) <= rate_max * dt[k] * (1.0 + RATE_SLACK) + 1e-12
        total = np.where(allowed, cost[k][a + b] + nxt[b], np.inf)
        choice[k] = np.argmin(total, axis=1)
        nxt = total[np.arange(n), choice[k]]
        choice[k] = np.where(np.isfinite(nxt), choice[k], -1)
    return nxt, choice
