r"""Bellman backup of the distance-domain DP (docs/model.md §3).

For stage ``k`` and state ``(N,) v, SoC_i`` (SoC nodes ``SoC_i = SoC_min + i h``):

.. math::

    V_k(N, v, SoC_i) = \min_{v', N', i_b} \; q_f(i_b \mid v, v', N, N')\,\Delta t + \mu\,\Delta t
                       + \tilde V_{k+1}\!\left(N', v', SoC_i - i_b \Delta t / Q_{max}\right)

where ``q_f dt`` is the stage fuel of :func:`dp_hev.model.powertrain.split_fuel` from the stage table's
DC-link interval, ``mu`` the Lagrange multiplier on trip time, and :math:`\tilde V` the linear
interpolation of ``V_{k+1}`` in SoC. Speeds and ratios move between nodes exactly (no interpolation).

A control (a battery current) moves every SoC node by the same fractional offset ``q + w`` (``q`` integer,
``0 <= w < 1``) on the uniform SoC grid, so the innermost loop over SoC is a shifted two-point blend,
contiguous in memory, which LLVM vectorises (packed FMAs; unsigned offsets, see :func:`_relax`). With the paper's constant-voltage battery the stage cost of a
current does not depend on SoC either: one cost per control. With a battery table (docs/model.md §9) the
voltage and resistance differ per node (``bat``, :func:`battery_nodes`): the loop computes each node's link
power and cost in place, exact on the nodes, and only the pure-electric current (which then differs per
node) takes a per-node shift. Infeasibility is
``inf``: the blend weights are strictly positive (``w = 0`` takes a one-point branch), so ``inf``
propagates exactly and never becomes NaN; the compile flags exclude ``nnan``/``ninf``.

Controls per transition: ``n_u`` battery currents spaced evenly over the C-rate window, the
transition's pure-electric current (the kink of the piecewise-linear fuel cost), and every current
whose SoC step is a whole number of nodes (``i_b = -j h Q_max / dt``): those successors are nodes,
looked up without interpolation, which removes most of the numerical diffusion linear
interpolation causes when a stage moves SoC by less than one node.

An *evaluation* (as counted by the kernels and ``dp-hev bench``) is one (state, control) pair whose
successor lies inside the SoC window: one blend, one add, one compare.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ..base.numba_config import FASTMATH, JIT, POWER_TOL_W
from ..model.powertrain import dcdc_low_side_power, line_fuel_rate

__all__ = ["backup_speed", "backup_ratio_state", "backup_cycle", "terminal_value", "control_link_powers", "control_current",
           "stage_cost",
           "battery_nodes"]


@njit(**JIT)
def control_link_powers(ib_grid, c):
    """DC-link power of each battery current of the control grid, W, with the constant battery's ``voc_V`` and
    ``rb_ohm`` (a battery table's are evaluated per SoC node in the backups and per stage in the rollout)."""
    out = np.empty_like(ib_grid)
    for u in range(ib_grid.shape[0]):
        pbl = ib_grid[u] * (c.voc_V - c.rb_ohm * ib_grid[u])
        out[u] = pbl * c.eta_dc if pbl > 0.0 else pbl / c.eta_dc
    return out


@njit(cache=True, fastmath=FASTMATH)
def _relax(out, vn, cost, shift, s0, s1):
    """``out[i] = min(out[i], cost + V~(i + shift))`` for every SoC node ``i`` in ``[s0, s1)`` whose successor is in
    the window (a span: the drive cycle's backup splits the SoC nodes between threads; the route's passes the whole
    window).

    Returns the number of nodes evaluated.
    """
    n = out.shape[0]
    q = math.floor(shift)
    w = shift - q
    if w >= 1.0:  # shift just below an integer: rounding made w == 1
        q += 1
        w = 0.0
    q = int(q)
    i0 = max(s0, -q)
    i1 = min(s1, n - 1 - q) if w > 0.0 else min(s1, n - q)
    if i1 <= i0:
        return 0
    # Unsigned offsets and np.fmin make LLVM vectorise the loop (checked in the assembly: packed FMAs and blends;
    # 5x a signed-index loop on one core). A signed index i + q carries Numba's negative-index wrap-around, which
    # keeps the loop scalar; the builtin min becomes a masked store (vmaskmovpd), slow on AMD cores. No operand is
    # NaN here (infeasible is inf), so fmin is min.
    m = np.uint64(i1 - i0)
    bo = np.uint64(i0)
    bv = np.uint64(i0 + q)
    one = np.uint64(1)
    if w > 0.0:
        a = 1.0 - w
        for t in range(m):
            val = cost + a * vn[bv + t] + w * vn[bv + t + one]
            out[bo + t] = np.fmin(out[bo + t], val)
    else:
        for t in range(m):
            val = cost + vn[bv + t]
            out[bo + t] = np.fmin(out[bo + t], val)
    return i1 - i0


@njit(cache=True, fastmath=FASTMATH)
def stage_cost(pb, p_lo, p_hi, d, mu, c, engine):
    """Fuel + mu dt of one control (``pb`` DC-link battery power); ``inf`` if infeasible.

    ``engine`` 1.0: the engine runs (idle fuel + generation); 0.0: it is stopped (start/stop), so the
    battery must supply the whole DC-link demand and the stage burns no fuel.
    """
    if pb > p_hi + POWER_TOL_W:
        return math.inf
    pr = p_lo - pb
    if pr < 0.0:
        pr = 0.0
    if engine == 0.0:
        return d * mu if pr <= POWER_TOL_W else math.inf
    pg = pr / c.eta_r
    if pg > c.pg_max_W:
        return math.inf
    if c.fuel_model == 0.0:
        return d * (c.idle_fuel_kg_per_s + pg / c.fuel_J_per_kg_eff + mu)
    return d * (line_fuel_rate(pg, c) + mu)


@njit(cache=True, fastmath=FASTMATH)
def control_current(u, ib_grid, pb_grid, ib_ev, c):
    """Battery current (A) and DC-link power (W) of control ``u`` with the constant battery: the grid entries, then
    (``u = n_u``) the transition's pure-electric current ``ib_ev``."""
    if u < ib_grid.shape[0]:
        return ib_grid[u], pb_grid[u]
    pbl = ib_ev * (c.voc_V - c.rb_ohm * ib_ev)
    return ib_ev, (pbl * c.eta_dc if pbl > 0.0 else pbl / c.eta_dc)


def battery_nodes(socs: np.ndarray, c) -> np.ndarray:
    """(3, n_soc + 2) the battery at each SoC node: open-circuit voltage V, discharge and charge resistance ohm
    (as :func:`dp_hev.model.powertrain.battery_voc_rb` gives them), then each row's least and largest value over the nodes (the
    backups skip a current infeasible at every node); what the backups read with a battery table."""
    socs = np.asarray(socs, float)
    n = socs.size
    out = np.empty((3, n + 2))
    if c.battery_model == 0.0:
        out[0, :n], out[1:, :n] = c.voc_V, c.rb_ohm
    else:
        # the packed table read at once (battery_voc_rb's interpolation, the end values beyond the table); one
        # kernel call per node would unbox the whole constants each time
        o, m = c.bat_off, c.bat_n
        t = c.tables
        for row in range(3):
            out[row, :n] = np.interp(socs, t[o:o + m], t[o + (row + 1) * m:o + (row + 2) * m])
    out[:, n] = out[:, :n].min(axis=1)
    out[:, n + 1] = out[:, :n].max(axis=1)
    return out


@njit(cache=True, fastmath=FASTMATH)
def _relax_transition(out, vn, lo, hi, d, ib_ev, ib_grid, pb_grid, mu, scale, c, engine, s0, s1):
    """Relax ``out[s0:s1]`` with every control of one transition (the constant battery); returns the evaluations
    made."""
    cnt = 0
    for u in range(ib_grid.shape[0] + 1):
        ib, pb = control_current(u, ib_grid, pb_grid, ib_ev, c)
        cost = stage_cost(pb, lo, hi, d, mu, c, engine)
        if cost == math.inf:
            continue
        cnt += _relax(out, vn, cost, -ib * d * scale, s0, s1)
    return cnt + _relax_node_landing(out, vn, lo, hi, d, mu, scale, c, engine, s0, s1)


@njit(cache=True, fastmath=FASTMATH)
def _relax_node_landing(out, vn, lo, hi, d, mu, scale, c, engine, s0, s1):
    """Relax with the currents whose SoC step is a whole number of nodes (exact, no interpolation)."""
    cnt = 0
    j0 = int(math.ceil(-c.ib_max_A * d * scale))
    j1 = int(math.floor(-c.ib_min_A * d * scale))
    for j in range(j0, j1 + 1):
        ib = -j / (d * scale)
        pbl = ib * (c.voc_V - c.rb_ohm * ib)
        pb = pbl * c.eta_dc if pbl > 0.0 else pbl / c.eta_dc
        cost = stage_cost(pb, lo, hi, d, mu, c, engine)
        if cost == math.inf:
            continue
        cnt += _relax(out, vn, cost, float(j), s0, s1)
    return cnt


@njit(cache=True, fastmath=FASTMATH)
def _relax_current_soc(out, vn, ib, lo, hi, d, mu, bat, c, engine, shift, s0, s1):
    """``out[i] = min(out[i], cost_i + V~(i + shift))`` for battery current ``ib`` with the battery of each node
    (``bat``: voltage, discharge and charge resistance per node); returns the nodes evaluated.

    With the linear fuel line the cost is branch-free per node (selects, no division); with a fuel table each node
    calls :func:`stage_cost`.
    """
    n = out.shape[0]
    q = math.floor(shift)
    w = shift - q
    if w >= 1.0:
        q += 1
        w = 0.0
    q = int(q)
    i0 = max(s0, -q)
    i1 = min(s1, n - 1 - q) if w > 0.0 else min(s1, n - q)
    r = 1 if ib > 0.0 else 2
    # the DC/DC's direction is the current's: Voc - Rb ib > 0 within the current limits (checked on load)
    g = c.eta_dc if ib > 0.0 else 1.0 / c.eta_dc
    ga, gb = ib * g, ib * ib * g
    # a current infeasible at every node is skipped, as the constant battery's path skips it: the link power's
    # range over the nodes from the extremes of the voltage and resistance (bat's last two columns)
    v_lo, v_hi = (bat[0, n], bat[0, n + 1]) if ga >= 0.0 else (bat[0, n + 1], bat[0, n])
    pb_lo = ga * v_lo - gb * bat[r, n + 1]
    pb_hi = ga * v_hi - gb * bat[r, n]
    p_top = hi + POWER_TOL_W
    pr_cap = (c.eta_r * c.pg_max_W if engine != 0.0 else POWER_TOL_W)
    if pb_lo > p_top * (1.0 + 1e-12) + 1e-9 or lo - pb_hi > pr_cap * (1.0 + 1e-12) + 1e-9:
        return 0
    if i1 <= i0:
        return 0
    a = 1.0 - w
    inf = math.inf
    if c.fuel_model != 0.0:
        for i in range(i0, i1):
            cost = stage_cost(ib * (bat[0, i] - bat[r, i] * ib) * g, lo, hi, d, mu, c, engine)
            if cost == inf:
                continue
            out[i] = min(out[i], cost + (a * vn[i + q] + w * vn[i + q + 1] if w > 0.0 else vn[i + q]))
        return i1 - i0
    # unsigned offsets and np.fmin so that LLVM vectorises the loops (see _relax)
    m = np.uint64(i1 - i0)
    bo = np.uint64(i0)
    bv = np.uint64(i0 + q)
    one = np.uint64(1)
    if engine == 0.0:
        base = d * mu
        for t in range(m):
            pb = ib * (bat[0, bo + t] - bat[r, bo + t] * ib) * g
            ok = (pb <= p_top) and (lo - pb <= POWER_TOL_W)
            val = base + (a * vn[bv + t] + w * vn[bv + t + one] if w > 0.0 else vn[bv + t])
            out[bo + t] = np.fmin(out[bo + t], val if ok else inf)
        return i1 - i0
    # pb = ib (Voc_i - R_i ib) g; cost = d (qf0 + mu) + d Pr / (eta_r F) with Pr = max(lo - pb, 0) <= eta_r Pg_max:
    # no division and no branch per node (the divisions of stage_cost taken out as reciprocals)
    k0 = d * (c.idle_fuel_kg_per_s + mu)
    k1 = d / (c.eta_r * c.fuel_J_per_kg_eff)
    pr_max = c.eta_r * c.pg_max_W
    if w > 0.0:
        for t in range(m):
            pb = ga * bat[0, bo + t] - gb * bat[r, bo + t]
            pr = max(lo - pb, 0.0)
            val = k0 + k1 * pr + (a * vn[bv + t] + w * vn[bv + t + one])
            out[bo + t] = np.fmin(out[bo + t], val if (pb <= p_top) and (pr <= pr_max) else inf)
    else:
        for t in range(m):
            pb = ga * bat[0, bo + t] - gb * bat[r, bo + t]
            pr = max(lo - pb, 0.0)
            val = k0 + k1 * pr + vn[bv + t]
            out[bo + t] = np.fmin(out[bo + t], val if (pb <= p_top) and (pr <= pr_max) else inf)
    return i1 - i0


@njit(cache=True, fastmath=FASTMATH)
def _relax_transition_soc(out, vn, lo, hi, d, ib_grid, bat, mu, scale, c, engine, s0, s1, scratch):
    """:func:`_relax_transition` with a battery table: the grid and node-landing currents with each node's cost,
    then each node's own pure-electric current (its SoC step differs per node)."""
    cnt = 0
    for u in range(ib_grid.shape[0]):
        ib = ib_grid[u]
        cnt += _relax_current_soc(out, vn, ib, lo, hi, d, mu, bat, c, engine, -ib * d * scale, s0, s1)
    j0 = int(math.ceil(-c.ib_max_A * d * scale))
    j1 = int(math.floor(-c.ib_min_A * d * scale))
    for j in range(j0, j1 + 1):
        cnt += _relax_current_soc(out, vn, -j / (d * scale), lo, hi, d, mu, bat, c, engine, float(j), s0, s1)
    return cnt + _relax_ev_soc(out, vn, lo, hi, d, mu, bat, scale, c, engine, s0, s1, scratch)


@njit(inline="always")
def _node_ev_current(v, rb, pl, ib_min, ib_max):
    """Battery current that delivers low-side power ``pl`` at open-circuit voltage ``v`` and resistance ``rb``
    (``2 pl / (v + sqrt(v^2 - 4 rb pl))``, exact near zero), the largest discharge beyond the transferable power,
    clamped to ``[ib_min, ib_max]``; inlined into the callers' loops (Numba IR), so that they still vectorise."""
    disc = v * v - 4.0 * rb * pl
    ib = 2.0 * pl / (v + math.sqrt(max(disc, 0.0))) if disc >= 0.0 else ib_max
    return min(max(ib, ib_min), ib_max)


@njit(inline="always")
def _successor_value(vn, x):
    """``(inside, V~(x))``: whether the fractional node index ``x`` lies in the SoC window, and the linear interpolation
    of ``vn`` there (a node's value when ``x`` is one; the nearest node's beyond the window, unused)."""
    n = vn.shape[0]
    qf = math.floor(x)
    w = x - qf
    if w >= 1.0:            # x just below an integer: rounding made w == 1
        qf += 1.0
        w = 0.0
    inside = (qf >= 0.0) and ((qf <= n - 2.0) or (qf == n - 1.0 and w == 0.0))
    q = int(min(max(qf, 0.0), n - 1.0))
    return inside, (vn[q] if w == 0.0 else (1.0 - w) * vn[q] + w * vn[min(q + 1, n - 1)])


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def _relax_ev_soc(out, vn, lo, hi, d, mu, bat, scale, c, engine, s0, s1, scratch):
    """Relax with each node's pure-electric current (the one that supplies ``lo`` alone at the node's voltage, clamped
    to the C-rate limits as :func:`dp_hev.dp.stage_tables.ev_current`); its SoC step differs per node, so the
    successor is gathered. Branch-free per node with the linear fuel line; returns the evaluations made."""
    pl = dcdc_low_side_power(lo, c)
    r = 1 if pl > 0.0 else 2                   # the current has the sign of the power
    g = c.eta_dc if pl > 0.0 else 1.0 / c.eta_dc
    ib_min, ib_max = c.ib_min_A, c.ib_max_A
    step = d * scale
    p_top = hi + POWER_TOL_W
    inf = math.inf
    cnt = 0
    if c.fuel_model != 0.0:
        for i in range(s0, s1):
            v = bat[0, i]
            rb = bat[r, i]
            ib = _node_ev_current(v, rb, pl, ib_min, ib_max)
            pb = ib * (v - rb * ib) * g
            cost = stage_cost(pb, lo, hi, d, mu, c, engine)
            inside, succ = _successor_value(vn, i - ib * step)
            good = cost < inf and inside
            out[i] = min(out[i], cost + succ if good else inf)
            cnt += 1 if good else 0
        return cnt
    k0 = d * (c.idle_fuel_kg_per_s + mu) if engine != 0.0 else d * mu
    k1 = d / (c.eta_r * c.fuel_J_per_kg_eff) if engine != 0.0 else 0.0
    pr_max = c.eta_r * c.pg_max_W if engine != 0.0 else POWER_TOL_W
    if s1 <= s0:
        return 0
    # the linear fuel line in two passes: each node's current, cost and successor position first, with no call, branch
    # or gather, the node index as a float counted up (no packed 64-bit integer-to-float conversion before AVX-512)
    # and NumPy's error model (Python's checks every division for zero), so that LLVM vectorises it (square roots and
    # divisions four nodes at a time); then the gathered successors and the minimum, scalar. ``scratch`` (2, >= n)
    # holds the first pass's results (the caller's, one per row: no allocation per transition)
    xi = float(s0) - 1.0
    for t in range(np.uint64(s1 - s0)):
        iu = np.uint64(s0) + t
        xi += 1.0
        v = bat[0, iu]
        rb = bat[r, iu]
        ib = _node_ev_current(v, rb, pl, ib_min, ib_max)
        pb = ib * (v - rb * ib) * g
        pr = max(lo - pb, 0.0)
        ok = (pb <= p_top) and (pr <= pr_max)
        scratch[0, iu] = k0 + k1 * pr if ok else inf
        scratch[1, iu] = xi - ib * step
    for i in range(s0, s1):
        cost = scratch[0, i]
        if cost == inf:
            continue
        inside, succ = _successor_value(vn, scratch[1, i])
        if not inside:
            continue
        out[i] = min(out[i], cost + succ)
        cnt += 1
    return cnt


@njit(cache=True, parallel=True, fastmath=FASTMATH)
def backup_speed(v_next, code, p_lo, p_hi, dt, ib_ev, ib_grid, pb_grid, bat, soc_step, mu, c, v_out, counts, engine=1.0):
    """One backup over (speed, SoC) for the ``fixed`` and ``free`` ratio modes.

    Parameters
    ----------
    v_next : ndarray (n_v, n_soc)
        ``V_{k+1}``, kg (``inf`` infeasible).
    code, p_lo, p_hi, dt, ib_ev : ndarray (n_v, n_v')
        Stage table of stage k (:func:`dp_hev.dp.stage_tables.stage_table_fixed`/``_free``).
    ib_grid, pb_grid : ndarray (n_u,)
        Battery-current controls (A) and their DC-link powers (W, the constant battery's).
    bat : ndarray (3, n_soc + 2)
        With a battery table (``c.battery_model``): voltage V, discharge and charge resistance ohm at each SoC node
        and their extremes (:func:`battery_nodes`); not read with the constant battery.
    soc_step : float
        SoC node spacing.
    mu : float
        Time multiplier, kg/s.
    v_out : ndarray (n_v, n_soc)
        Output ``V_k``.
    counts : ndarray (n_v,) int64
        Output: evaluations per speed row.
    engine : float
        1.0 engine running in the stage (the paper's model), 0.0 stopped (see :func:`stage_cost`).
    """
    n_v = v_next.shape[0]
    n_soc = v_next.shape[1]
    scale = 1.0 / (c.capacity_C * soc_step)
    table = c.battery_model != 0.0
    # rows interleaved (every 8th in turn): the feasible transitions crowd into a band of speeds, and prange's static
    # equal blocks would give one thread most of the work; each row's result is the same whatever the order
    order = np.argsort(np.arange(n_v) % 8, kind="mergesort")
    for t in prange(n_v):
        i = order[t]
        out = v_out[i]
        scratch = np.empty((2, n_soc if table else 1))     # the battery table's per-node pass (_relax_ev_soc)
        out[:] = math.inf
        cnt = 0
        for j in range(n_v):
            if code[i, j] != 0:
                continue
            if table:
                # (the battery table's path takes bat; the constant path's calls pass no extra array: each array
                # argument costs every call two reference counts, contended between the threads)
                cnt += _relax_transition_soc(out, v_next[j], p_lo[i, j], p_hi[i, j], dt[i, j], ib_grid, bat, mu,
                                             scale, c, engine, 0, n_soc, scratch)
            else:
                cnt += _relax_transition(out, v_next[j], p_lo[i, j], p_hi[i, j], dt[i, j], ib_ev[i, j], ib_grid,
                                         pb_grid, mu, scale, c, engine, 0, n_soc)
        counts[i] = cnt


@njit(cache=True, parallel=True, fastmath=FASTMATH)
def backup_ratio_state(v_next, code, p_lo, p_hi, dt, ib_ev, ib_grid, pb_grid, bat, soc_step, mu, c, v_out, counts,
                       engine=1.0):
    """One backup over (ratio, speed, SoC) for the ``state`` ratio mode.

    ``v_next``, ``v_out``: (n_N, n_v, n_soc); tables: (n_N, n_v, n_v', n_N'); ``counts``: (n_N * n_v,).
    Otherwise as :func:`backup_speed`.
    """
    n_r = v_next.shape[0]
    n_v = v_next.shape[1]
    n_soc = v_next.shape[2]
    scale = 1.0 / (c.capacity_C * soc_step)
    table = c.battery_model != 0.0
    order = np.argsort(np.arange(n_r * n_v) % 8, kind="mergesort")     # interleaved, as in backup_speed
    for t in prange(n_r * n_v):
        flat = order[t]
        a = flat // n_v
        i = flat % n_v
        out = v_out[a, i]
        scratch = np.empty((2, n_soc if table else 1))
        out[:] = math.inf
        cnt = 0
        for j in range(n_v):
            for b in range(n_r):
                if code[a, i, j, b] != 0:
                    continue
                if table:
                    cnt += _relax_transition_soc(out, v_next[b, j], p_lo[a, i, j, b], p_hi[a, i, j, b],
                                                 dt[a, i, j, b], ib_grid, bat, mu, scale, c, engine, 0, n_soc, scratch)
                else:
                    cnt += _relax_transition(out, v_next[b, j], p_lo[a, i, j, b], p_hi[a, i, j, b], dt[a, i, j, b],
                                             ib_ev[a, i, j, b], ib_grid, pb_grid, mu, scale, c, engine, 0, n_soc)
        counts[flat] = cnt


@njit(cache=True, parallel=True, fastmath=FASTMATH)
def backup_cycle(V, p_lo, p_hi, dt, ib_ev, ib_grid, pb_grid, bat, soc_step, start_penalty_kg, c, n_spans):
    """The whole backward pass of a drive cycle, in one compiled loop: ``V[k]`` for ``k = K-1 ... 0`` from ``V[K]``.

    A cycle's stage has one transition (the trace fixes both speeds), so :func:`backup_speed`'s parallel loop over
    speed nodes would have one iteration: here the SoC nodes are split into ``n_spans`` spans, relaxed in parallel
    (with start/stop, each engine state's too). Each node's minimum runs over the same controls in the same order
    whatever the spans, so ``V`` is identical at any ``n_spans`` and thread count, and equal to one
    :func:`backup_speed` per stage (tested). The time multiplier is zero: a cycle's trip time is the trace's.

    Parameters
    ----------
    V : ndarray (K + 1, n_e, n_soc)
        In: ``V[K]`` (the terminal cost; with start/stop, ``n_e = 2``, row 1 the engine stopped). Out: every row, kg.
    p_lo, p_hi, dt, ib_ev : ndarray (K,)
        Each step's DC-link power interval (W), duration (s) and pure-electric current (A, at the reference SoC).
    ib_grid, pb_grid, bat, soc_step, c
        As for :func:`backup_speed`.
    start_penalty_kg : float
        Fuel-equivalent of an engine start (start/stop only): ``V(running) = min(W_on, W_off)``,
        ``V(stopped) = min(W_on + penalty, W_off)``.
    n_spans : int
        Spans of SoC nodes per engine state (e.g. the thread count).
    """
    K = dt.shape[0]
    n_e = V.shape[1]
    n = V.shape[2]
    scale = 1.0 / (c.capacity_C * soc_step)
    table = c.battery_model != 0.0
    width = (n + n_spans - 1) // n_spans
    scratch = np.empty((n_e * n_spans, 2, n if table else 1))      # each span's (_relax_ev_soc)
    for k in range(K - 1, -1, -1):
        lo = p_lo[k]
        hi = p_hi[k]
        d = dt[k]
        iev = ib_ev[k]
        for t in prange(n_e * n_spans):
            e = t // n_spans
            s0 = (t % n_spans) * width
            s1 = min(n, s0 + width)
            out = V[k, e]
            for i in range(s0, s1):
                out[i] = math.inf
            engine = 1.0 if e == 0 else 0.0
            if table:
                _relax_transition_soc(out, V[k + 1, e], lo, hi, d, ib_grid, bat, 0.0, scale, c, engine, s0, s1,
                                      scratch[t])
            else:
                _relax_transition(out, V[k + 1, e], lo, hi, d, iev, ib_grid, pb_grid, 0.0, scale, c, engine, s0, s1)
        if n_e == 2:
            for i in range(n):
                on = V[k, 0, i]
                off = V[k, 1, i]
                V[k, 1, i] = min(on + start_penalty_kg, off)
                V[k, 0, i] = min(on, off)


#: Slope of the terminal cost above the target SoC, relative to the deficit slope: it only breaks ties
#: (ending higher is free when the final braking could be mechanical) in favour of the target.
SURPLUS_SLOPE_FRACTION = 1e-4


def terminal_value(n_ratio: int, n_speed: int, socs: np.ndarray, soc_target: float, penalty_kg: float) -> np.ndarray:
    """Terminal cost ``V_K``, shape (n_ratio, n_speed, n_soc).

    Only the lowest speed node (``v_min``) is allowed at the end. Over SoC the cost is
    ``penalty * max(0, SoC_target - SoC) + eps * max(0, SoC - SoC_target)``: piecewise linear with its
    kink on a node, so linear interpolation represents it exactly (no big-penalty interpolation
    artefact). With a deficit slope far above the fuel value of charge the optimum does not end below
    the target; the tiny surplus slope ``eps`` (:data:`SURPLUS_SLOPE_FRACTION` of it, ~0.1 mg per 1e-3
    SoC) makes it end on the target rather than anywhere above it.
    """
    out = np.full((n_ratio, n_speed, socs.size), np.inf)
    j0 = int(np.argmin(np.abs(socs - soc_target)))
    dev = (np.arange(socs.size) - j0) * (socs[1] - socs[0])   # exact zero at the target node
    out[:, 0, :] = np.where(dev < 0, -penalty_kg * dev, SURPLUS_SLOPE_FRACTION * penalty_kg * dev)
    return out
