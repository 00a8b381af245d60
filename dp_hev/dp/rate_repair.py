r"""The rate-limited CVT ratio by relaxation and repair (``state`` mode on a banded grid).

Why: a ratio *state* multiplies a pass's work by the square of its ratio window (measured: a 3-node window
costs ~7x an FT pass, a 5-node one ~16x), yet on the shipped missions the rate limit ``|dN/dt| <= rate_max``
binds only where the car launches or brakes hard. So the ``state`` problem is solved as

1. the **relaxation**: the ``free``-ratio DP (the ratio chosen per stage, no rate limit: a lower bound of the
   rate-limited problem on the same speed and SoC lattice), banded as any other mode;
2. the **repair**: along the relaxation's rolled-out path — its speeds, battery currents and engine states,
   hence its trip time and SoC path, all kept — the rate-feasible ratio path of least fuel, by an exact DP
   over the ratio lattice ``N_j = N_min + j h_N`` (``h_N`` = the finest level's ``ratio_search_step``) with
   the lattice ratio state's own model (:func:`dp_hev.dp.stage_tables.stage_table_state`): the stage operates
   at ``(N_k + N_{k+1}) / 2`` and ``|N_{k+1} - N_k| <= rate_max dt_k``. The generator covers what the changed
   operating point changes in the DC-link demand.

The result is a feasible path of the rate-limited problem; the solve then re-optimises its speeds and ratio
together at its charges (:mod:`dp_hev.dp.speed_ratio_repair`). What the decomposition may lose against the
joint optimum is at most the **repair cost** ``R = F_repaired - F_relaxed`` (the relaxation is a lower
bound), and it is added to the error estimate: the bracket ``[F - E, F]`` keeps the relaxation's lower end, so it
holds the rate-limited optimum as the relaxation's holds the free one. Where no rate-feasible
ratio path exists along the relaxation's path (:class:`RepairInfeasible`) the solver falls back to the
lattice ratio state (:mod:`dp_hev.dp.refinement`).

Kernels: :func:`operating_ratio_costs` (stage fuel of every operating ratio) and :func:`ratio_path_dp` (the
backward pass over the ratio lattice); their plain-NumPy twins are in :mod:`dp_hev.dp.rate_repair_reference`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ..base.numba_config import JIT
from ..errors import SolveFailedError
from ..model.powertrain import battery_low_side_power, dcdc_link_power
from .bellman import stage_cost
from .stage_tables import ev_current, powertrain_demand, stage_kinematics

__all__ = ["fixed_charge_fuel", "operating_ratio_costs", "ratio_path_dp", "trace_ratio_path", "repair_path", "path_from_trajectory",
           "charge_value_kg_per_As", "restore_charge", "rate_limited_stages",
           "RepairInfeasible", "RATE_SLACK"]

#: Relative slack of the rate check, as in the stage tables (a path exactly on the limit is feasible).
RATE_SLACK = 1e-9


class RepairInfeasible(SolveFailedError):
    """No rate-feasible ratio path exists along the relaxation's speed and battery-current path."""


@njit(inline="always", **JIT)
def fixed_charge_fuel(lo, hi, d, ib, soc, engine_on, charge_kg_per_As, c):
    """Stage fuel (kg, no ``mu dt``) and battery current (A) of a stage with the DC-link interval ``[lo, hi]`` (W)
    and time ``d`` (s) when the battery current is to be ``ib`` (the battery at state of charge ``soc``).

    Where the engine runs the generator covers ``lo`` minus the battery's share; where that would exceed its limit
    the battery covers the excess, and where the engine is stopped (``engine_on`` 0.0) the battery covers all of
    it: the current then differs from ``ib``, and the charge it moves is valued at ``charge_kg_per_As``.
    ``inf`` (and NaN) where infeasible.
    """
    if engine_on != 0.0:
        if ib < c.ib_min_A or ib > c.ib_max_A:
            return math.inf, math.nan
        f = stage_cost(dcdc_link_power(battery_low_side_power(ib, soc, c), c), lo, hi, d, 0.0, c, 1.0)
        i = ib
        gen_max = c.eta_r * c.pg_max_W
        if f == math.inf and lo - dcdc_link_power(battery_low_side_power(ib, soc, c), c) > gen_max:
            i = ev_current(lo - gen_max * (1.0 - 1e-9), soc, c)
            f = stage_cost(dcdc_link_power(battery_low_side_power(i, soc, c), c), lo, hi, d, 0.0, c, 1.0)
            f = f + charge_kg_per_As * (i - ib) * d
    else:
        i = ev_current(lo, soc, c)
        f = stage_cost(dcdc_link_power(battery_low_side_power(i, soc, c), c), lo, hi, d, 0.0, c, 0.0)
        f = f + charge_kg_per_As * (i - ib) * d
    if f == math.inf:
        return math.inf, math.nan
    return f, i


@njit(cache=True, parallel=True)
def operating_ratio_costs(v, ib, soc, engine_on, ds, curv, vlim, sin_grade, op_ratios, c, charge_kg_per_As, cost,
                          p_lo, p_hi, ib_out):
    """Stage cost of every operating ratio along a fixed path of speeds and battery currents.

    Where the engine runs, the battery current is kept and the generator covers the demand the ratio
    changes: the cost is the stage fuel (where that would exceed the generator's limit, the battery covers the
    excess, and its extra charge is valued as below). Where it is stopped, the battery covers the whole demand: the
    current is the pure-electric one of the ratio's demand, and the cost is the charge it draws beyond the
    path's current, valued at ``charge_kg_per_As`` (what the running stages' generator pays per A s, since
    that is where :func:`repair_path` restores it).

    Parameters
    ----------
    v : (K+1,) speeds at the stage boundaries, m/s; ib, soc, engine_on : (K,) battery current (A), the SoC at
        the stage's start and 1.0 where the engine runs (0.0: stopped); ds : (K,) stage lengths, m; curv : (K, P) the stages' curvature points
        (1/m, :func:`dp_hev.dp.stage_tables.stage_kinematics`); vlim, sin_grade : (K,) speed limit (m/s), mean sin(grade); op_ratios : (m,) operating ratios;
        c : KernelConstants; charge_kg_per_As : fuel value of battery charge, kg per A s.
    cost, p_lo, p_hi, ib_out : (K, m) out
        Stage cost, kg (``inf`` where the ratio is infeasible), the DC-link power interval, W, and the
        battery current, A (NaN where infeasible).
    """
    K = ib.shape[0]
    m = op_ratios.shape[0]
    for k in prange(K):
        r0, pw, d = stage_kinematics(v[k], v[k + 1], ds[k], curv[k], vlim[k], sin_grade[k], c)
        for j in range(m):
            cost[k, j] = math.inf
            p_lo[k, j] = math.nan
            p_hi[k, j] = math.nan
            ib_out[k, j] = math.nan
            if r0 != 0:
                continue
            r, lo, hi = powertrain_demand(pw, d, ds[k], op_ratios[j], c)
            if r != 0:
                continue
            f, i = fixed_charge_fuel(lo, hi, d, ib[k], soc[k], engine_on[k], charge_kg_per_As, c)
            if f < math.inf:
                cost[k, j] = f
                p_lo[k, j] = lo
                p_hi[k, j] = hi
                ib_out[k, j] = i


@njit(**JIT)
def ratio_path_dp(cost, dt, nodes, rate_max, J, choice):
    """Backward DP over the ratio lattice: least fuel from each start node, rate-limited.

    Parameters
    ----------
    cost : (K, 2n-1) stage fuel of operating ratio ``(nodes[a] + nodes[b]) / 2`` at index ``a + b``, kg
    dt : (K,) stage times, s; nodes : (n,) uniform ratio lattice; rate_max : 1/s
    J : (n,) out, least fuel from node ``a`` at the start (``inf``: none feasible)
    choice : (K, n) out, int64, the best next node of node ``a`` at boundary ``k`` (-1: none)
    """
    K = cost.shape[0]
    n = nodes.shape[0]
    nxt = np.zeros(n)
    cur = np.empty(n)
    step = (nodes[n - 1] - nodes[0]) / (n - 1) if n > 1 else 1.0
    for k in range(K - 1, -1, -1):
        reach = int(math.floor(rate_max * dt[k] * (1.0 + RATE_SLACK) / step + 1e-9))
        for a in range(n):
            best = math.inf
            arg = -1
            lo = max(0, a - reach)
            hi = min(n - 1, a + reach)
            for b in range(lo, hi + 1):
                val = cost[k, a + b] + nxt[b]
                if val < best:
                    best = val
                    arg = b
            cur[a] = best
            choice[k, a] = arg
        for a in range(n):
            nxt[a] = cur[a]
    for a in range(n):
        J[a] = nxt[a]


def trace_ratio_path(J: np.ndarray, choice: np.ndarray) -> np.ndarray:
    """(K+1,) node indices of the least-fuel path from :func:`ratio_path_dp`'s outputs (ties: lowest node)."""
    a = int(np.argmin(J))
    out = np.empty(choice.shape[0] + 1, np.int64)
    out[0] = a
    for k in range(choice.shape[0]):
        a = int(choice[k, a])
        out[k + 1] = a
    return out


def path_from_trajectory(traj, n_engine: int) -> dict:
    """The raw rollout path (:func:`dp_hev.dp.solver.rollout_path_arrays`' keys) of a trajectory Dataset."""
    K = traj.sizes["segment"]
    path = {"v": np.asarray(traj.speed.values, float), "soc": np.asarray(traj.soc.values, float),
            "ib": np.asarray(traj.battery_current.values, float), "dt": np.asarray(traj.stage_time.values, float),
            "pw": np.asarray(traj.wheel_power.values, float), "ratio_op": np.asarray(traj.ratio.values, float),
            "ir": np.zeros(K + 1, np.int64)}
    on = np.asarray(traj.engine_on.values, float) if n_engine == 2 else np.ones(K)
    path["e"] = np.concatenate([[0], (1.0 - on).astype(np.int64)])
    return path


def charge_value_kg_per_As(disc, ib: np.ndarray, soc: np.ndarray, engine_on: np.ndarray, dt: np.ndarray) -> float:
    """Fuel the running stages' generator pays per A s of battery charge (kg/(A s)), at the path's currents.

    The generator replaces a battery current cut by ``d ib`` for ``dt`` with ``d Pb dt / (eta_r F)`` of fuel
    (the paper's linear fuel map: a constant marginal fuel per generated energy; for a table or map model
    ``F`` is the operating line's mean slope, ``c.fuel_J_per_kg_eff``: the value only steers which charge the
    repair moves, the repaired path's fuel is the kernels' own); ``d Pb / d ib`` is taken at each running
    stage's current and SoC ``soc`` (K,) and averaged with the stage times as weights."""
    c = disc.constants
    on = engine_on != 0.0
    if not on.any():
        on = np.ones_like(on)
    eps = 1e-3
    slope = np.array([(dcdc_link_power(battery_low_side_power(i + eps, s, c), c)
                       - dcdc_link_power(battery_low_side_power(i - eps, s, c), c)) / (2 * eps)
                      for i, s in zip(ib[on], soc[on])])
    return float(np.average(slope, weights=dt[on]) / (c.eta_r * c.fuel_J_per_kg_eff))


def restore_charge(disc, ib: np.ndarray, engine_on: np.ndarray, path: dict, p_lo: np.ndarray, p_hi: np.ndarray,
                    target_charge_As: float) -> np.ndarray:
    """Battery currents with the running stages shifted by one current so that the trip's charge is
    ``target_charge_As`` again (the stages whose current the repair changed — engine stopped, or generator at its
    limit — drew more or less than the relaxation's); a running stage
    whose generator or C-rate limit the shift would break keeps its current and the others shift more.

    Raises
    ------
    RepairInfeasible
        If no set of running stages can take the shift.
    """
    c = disc.constants
    dt = path["dt"]
    out = ib.copy()
    free = engine_on != 0.0
    for _ in range(8):
        missing = target_charge_As - float(np.sum(out * dt))
        if abs(missing) <= 1e-12 * max(1.0, abs(target_charge_As)) or not free.any():
            break
        shift = missing / float(np.sum(dt[free]))
        trial = out.copy()
        trial[free] += shift
        bad = np.zeros_like(free)
        for k in np.flatnonzero(free):
            pb = dcdc_link_power(battery_low_side_power(trial[k], path["soc"][k], c), c)
            if not np.isfinite(stage_cost(pb, p_lo[k], p_hi[k], dt[k], 0.0, c, 1.0)) \
                    or not c.ib_min_A <= trial[k] <= c.ib_max_A:
                bad[k] = True
        if not bad.any():
            out = trial
            continue
        free &= ~bad
    if abs(target_charge_As - float(np.sum(out * dt))) > 1e-9 * max(1.0, abs(target_charge_As)):
        raise RepairInfeasible("the running stages cannot restore the charge the repaired ratio moved (engine "
                               "stopped or generator at its limit)")
    return out


def repair_path(disc, path: dict, nodes: np.ndarray) -> tuple[dict, dict]:
    """The least-fuel rate-feasible ratio path along ``path`` (speeds, engine states and the SoC at the end kept).

    Where the engine runs, the battery current is kept (the generator covers the demand the ratio changes, up
    to its limit, the battery the rest); where it is stopped (start/stop) the battery covers the demand of the
    repaired ratio. The charge that moves is restored by shifting the running stages' currents, so the trip
    ends at the relaxation's SoC (where no current changes, the SoC path is the relaxation's exactly).

    Parameters
    ----------
    disc : Discretisation of the relaxation (its stages, road, SoC window and constants)
    path : dict, the relaxation's raw path (``v``, ``soc`` (K+1,), ``ib``, ``dt`` (K,), optionally ``e`` (K+1,))
    nodes : (n,) the uniform ratio lattice of the repair

    Returns
    -------
    (path, info) : the repaired path (``ir`` indexes ``nodes``; ``ratio_op``, ``p_lo``, ``p_hi``, ``ib``,
        ``soc`` replaced) and ``rate_limited_stages``, the stages whose ratio moves at the rate limit (within
        one lattice step).

    Raises
    ------
    RepairInfeasible
        If no rate-feasible ratio path exists along ``path``, or its charge cannot be restored within the
        generator, C-rate and SoC limits.
    """
    c = disc.constants
    K = disc.n_stages
    n = nodes.size
    step = (nodes[-1] - nodes[0]) / max(n - 1, 1)
    op = nodes[0] + 0.5 * step * np.arange(2 * n - 1)       # op[a + b] = (nodes[a] + nodes[b]) / 2
    engine_on = (1.0 - path["e"][1:]).astype(float) if "e" in path else np.ones(K)
    dt = path["dt"]
    # the battery at the relaxation's SoC path (where the repair changes a current, the SoC moves by a little; the
    # repaired trajectory's fuel is then the kernels' own at its own SoC path)
    soc_k = np.ascontiguousarray(path["soc"][:K], dtype=float)
    lam = charge_value_kg_per_As(disc, path["ib"], soc_k, engine_on, dt)
    cost, p_lo, p_hi, ib_op = (np.empty((K, op.size)) for _ in range(4))
    operating_ratio_costs(path["v"], path["ib"], soc_k, engine_on, disc.stage_length_m, disc.curvature_points_per_m,
                          disc.speed_limit_m_per_s, disc.sin_grade, op, c, lam, cost, p_lo, p_hi, ib_op)
    dead = np.flatnonzero(~np.isfinite(cost).any(axis=1))
    if dead.size:
        k = int(dead[0])
        raise RepairInfeasible(f"no CVT ratio serves stage {k} ({disc.edges_m[k]:.0f}-{disc.edges_m[k + 1]:.0f} m) "
                               f"with the relaxation's battery current")
    J = np.empty(n)
    choice = np.empty((K, n), np.int64)
    ratio_path_dp(cost, dt, nodes, c.ratio_rate_max_per_s, J, choice)
    if not np.isfinite(J).any():
        raise RepairInfeasible("no rate-feasible CVT ratio path along the relaxation's speed profile")
    ir = trace_ratio_path(J, choice)
    idx = ir[:-1] + ir[1:]
    rows = np.arange(K)
    lo, hi = p_lo[rows, idx], p_hi[rows, idx]
    ib = ib_op[rows, idx]
    if np.any(ib != path["ib"]):
        ib = restore_charge(disc, ib, engine_on, path, lo, hi, float(np.sum(path["ib"] * dt)))
        soc = path["soc"][0] - np.concatenate([[0.0], np.cumsum(ib * dt)]) / c.capacity_C
    else:
        soc = path["soc"]                 # the currents are the relaxation's: so is its SoC path
    if soc.min() < disc.socs[0] - 1e-9 or soc.max() > disc.socs[-1] + 1e-9:
        raise RepairInfeasible(f"the repaired path leaves the SoC window [{disc.socs[0]:g}, {disc.socs[-1]:g}]")
    out = dict(path, ir=ir, ratio_op=op[idx], p_lo=lo, p_hi=hi, ib=ib, soc=soc)
    return out, {"rate_limited_stages": rate_limited_stages(nodes, ir, dt, c.ratio_rate_max_per_s)}


def rate_limited_stages(nodes: np.ndarray, ir: np.ndarray, dt: np.ndarray, rate_max_per_s: float) -> int:
    """How many stages of a ratio-node path ``ir`` (K+1,) move the ratio at the rate limit (within one lattice
    step of ``nodes``), with stage times ``dt`` (K,)."""
    step = (nodes[-1] - nodes[0]) / max(nodes.size - 1, 1)
    return int(np.sum(np.abs(np.diff(nodes[ir])) >= rate_max_per_s * np.asarray(dt) - step))
