"""Plain-NumPy twin of :mod:`dp_hev.dp.bellman` (test oracle and the benchmark's baseline).

Vectorised the way a NumPy user would write it: per transition, all controls x all SoC nodes at once
with gathered neighbours and a ``min`` over controls.
"""

from __future__ import annotations

import numpy as np

from ..base.numba_config import POWER_TOL_W

from ..model import powertrain_reference as ref

__all__ = ["backup_speed", "backup_ratio_state", "backup_cycle"]


def _transition_values(vn, d, lo, hi, ib_all, shifts, socs, mu, c, engine=1.0):
    """Values of all controls (rows) at all SoC nodes (columns): (n_controls, n_soc).

    ``ib_all`` and ``shifts`` (each control's SoC step in nodes) are (n_controls, n_soc): a control's current may
    differ per node (the pure-electric one with a battery table).
    """
    n = vn.shape[0]
    soc = np.broadcast_to(socs[None, :], ib_all.shape)
    pb = ref.dcdc_link_power(ref.battery_low_side_power(ib_all, soc, c), c)
    pg = np.maximum(lo - pb, 0.0) / c.eta_r
    if engine:
        ok = (pb <= hi + POWER_TOL_W) & (pg <= c.pg_max_W)
        cost = np.where(ok, d * (ref.fuel_rate(np.minimum(pg, c.pg_max_W), c) + mu), np.inf)
    else:   # engine stopped: the battery alone meets the demand, no fuel
        ok = ref.battery_alone(ib_all, soc, lo, hi, c)
        cost = np.where(ok, d * mu, np.inf)
    x = np.arange(n)[None, :] + shifts
    q = np.floor(x)
    w = x - q
    roll = w >= 1.0
    q = np.where(roll, q + 1, q).astype(np.int64)
    w = np.where(roll, 0.0, w)
    inside = (q >= 0) & ((q < n - 1) | ((q == n - 1) & (w == 0.0)))
    qa = np.clip(q, 0, n - 1)
    qb = np.clip(q + 1, 0, n - 1)
    with np.errstate(invalid="ignore"):
        val = np.where(w > 0, (1 - w) * vn[qa] + w * vn[qb], vn[qa])
    return np.where(inside & ok, cost + val, np.inf)


def _controls(ib_grid, ib_ev, lo, d, socs, c):
    """Currents and SoC steps (in nodes), each (n_controls, n_soc): the grid, the pure-electric point (with a battery
    table, each node's own, from ``lo``), the node-landing currents."""
    scale = 1.0 / (c.capacity_C * (socs[1] - socs[0]))
    j = np.arange(np.ceil(-c.ib_max_A * d * scale), np.floor(-c.ib_min_A * d * scale) + 1)
    if c.battery_model != 0.0:
        ev = ref.battery_current(ref.dcdc_low_side_power(np.full(socs.size, lo), c), socs, c)
        ev = np.where(np.isnan(ev) | (ev > c.ib_max_A), c.ib_max_A, np.maximum(ev, c.ib_min_A))
    else:
        ev = np.full(socs.size, ib_ev)
    rows = np.concatenate([np.repeat(np.asarray(ib_grid, float)[:, None], socs.size, 1), ev[None, :]])
    ib = np.concatenate([rows, np.repeat((-j / (d * scale))[:, None], socs.size, 1)])
    return ib, np.concatenate([-rows * d * scale, np.repeat(j[:, None], socs.size, 1)])


def backup_speed(v_next, code, p_lo, p_hi, dt, ib_ev, ib_grid, socs, mu, c, engine=1.0):
    """Twin of :func:`dp_hev.dp.bellman.backup_speed` on SoC nodes ``socs`` (n_soc,); returns ``V_k`` (n_v, n_soc)."""
    n_v, n_s = v_next.shape
    out = np.full((n_v, n_s), np.inf)
    for i in range(n_v):
        for j in range(n_v):
            if code[i, j] != 0:
                continue
            ib_all, shifts = _controls(ib_grid, ib_ev[i, j], p_lo[i, j], dt[i, j], socs, c)
            vals = _transition_values(v_next[j], dt[i, j], p_lo[i, j], p_hi[i, j], ib_all, shifts, socs, mu, c, engine)
            out[i] = np.minimum(out[i], vals.min(axis=0))
    return out


def backup_ratio_state(v_next, code, p_lo, p_hi, dt, ib_ev, ib_grid, socs, mu, c, engine=1.0):
    """Twin of :func:`dp_hev.dp.bellman.backup_ratio_state`; returns ``V_k`` (n_N, n_v, n_soc)."""
    n_r, n_v, n_s = v_next.shape
    out = np.full((n_r, n_v, n_s), np.inf)
    for a in range(n_r):
        for i in range(n_v):
            for j in range(n_v):
                for b in range(n_r):
                    if code[a, i, j, b] != 0:
                        continue
                    ib_all, shifts = _controls(ib_grid, ib_ev[a, i, j, b], p_lo[a, i, j, b], dt[a, i, j, b], socs, c)
                    vals = _transition_values(v_next[b, j], dt[a, i, j, b], p_lo[a, i, j, b], p_hi[a, i, j, b],
                                              ib_all, shifts, socs, mu, c, engine)
                    out[a, i] = np.minimum(out[a, i], vals.min(axis=0))
    return out


def backup_cycle(v_end, p_lo, p_hi, dt, ib_ev, ib_grid, socs, start_penalty_kg, c):
    """Twin of :func:`dp_hev.dp.bellman.backup_cycle`: one :func:`backup_speed` per step on a single speed node, the
    engine states combined as there. ``v_end``: ``V[K]`` (n_e, n_soc); returns ``V`` (K + 1, n_e, n_soc)."""
    K, (n_e, n_s) = dt.size, v_end.shape
    V = np.empty((K + 1, n_e, n_s))
    V[K] = v_end
    one = np.zeros((1, 1), np.int8)
    for k in range(K - 1, -1, -1):
        args = (one, np.full((1, 1), p_lo[k]), np.full((1, 1), p_hi[k]), np.full((1, 1), dt[k]),
                np.full((1, 1), ib_ev[k]), ib_grid, socs, 0.0, c)
        on = backup_speed(V[k + 1, 0][None, :], *args, 1.0)[0]
        if n_e == 1:
            V[k, 0] = on
        else:
            off = backup_speed(V[k + 1, 1][None, :], *args, 0.0)[0]
            V[k, 1] = np.minimum(on + start_penalty_kg, off)
            V[k, 0] = np.minimum(on, off)
    return V
