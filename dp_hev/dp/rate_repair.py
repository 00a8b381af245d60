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

The result is a feasible path of the rate-limited problem. What the decomposition may lose against the
joint optimum is at most the **repair cost** ``R = F_repaired - F_relaxed`` (the relaxation is a lower
bound), and it is added to the error estimate: ``E = E_relaxation + R``, so the bracket
``[F - E, F]`` holds the rate-limited optimum as the relaxation's holds the free one. Where no rate-feasible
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
from .bellman import _stage_cost
from .stage_tables import powertrain_demand, stage_kinematics

__all__ = ["operating_ratio_costs", "ratio_path_dp", "trace_ratio_path", "repair_path", "path_from_trajectory",
           "RepairInfeasible", "RATE_SLACK"]

#: Relative slack of the rate check, as in the stage tables (a path exactly on the limit is feasible).
RATE_SLACK = 1e-9


class RepairInfeasible(SolveFailedError):
    """No rate-feasible ratio path exists along the relaxation's speed and battery-current path."""


@njit(cache=True, parallel=True)
def operating_ratio_costs(v, ib, engine_on, ds, curv, vlim, sin_grade, op_ratios, c, cost, p_lo, p_hi):
    """Stage fuel of every operating ratio along a fixed path of speeds and battery currents.

    Parameters
    ----------
    v : (K+1,) speeds at the stage boundaries, m/s; ib, engine_on : (K,) battery current (A) and 1.0 where
        the engine runs (0.0: stopped, the battery covers the whole demand); ds : stage length, m;
        curv, vlim, sin_grade : (K,) the stages' largest |curvature| (1/m), speed limit (m/s), mean sin(grade);
        op_ratios : (m,) operating ratios; c : KernelConstants.
    cost, p_lo, p_hi : (K, m) out
        Stage fuel, kg (``inf`` where the ratio is infeasible with this battery current), and the DC-link
        power interval, W (NaN where infeasible).
    """
    K = ib.shape[0]
    m = op_ratios.shape[0]
    for k in prange(K):
        r0, pw, d = stage_kinematics(v[k], v[k + 1], ds, curv[k], vlim[k], sin_grade[k], c)
        pb = dcdc_link_power(battery_low_side_power(ib[k], c), c)
        for j in range(m):
            cost[k, j] = math.inf
            p_lo[k, j] = math.nan
            p_hi[k, j] = math.nan
            if r0 != 0:
                continue
            r, lo, hi = powertrain_demand(pw, d, ds, op_ratios[j], c)
            if r != 0:
                continue
            f = _stage_cost(pb, lo, hi, d, 0.0, c, engine_on[k])
            if f < math.inf:
                cost[k, j] = f
                p_lo[k, j] = lo
                p_hi[k, j] = hi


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


def repair_path(disc, path: dict, nodes: np.ndarray) -> tuple[dict, dict]:
    """The least-fuel rate-feasible ratio path along ``path`` (speeds, currents, engine states kept).

    Parameters
    ----------
    disc : Discretisation of the relaxation (its stages, road and constants)
    path : dict, the relaxation's raw path (``v`` (K+1,), ``ib``, ``dt`` (K,), optionally ``e`` (K+1,))
    nodes : (n,) the uniform ratio lattice of the repair

    Returns
    -------
    (path, info) : the repaired path (``ir`` indexes ``nodes``; ``ratio_op``, ``p_lo``, ``p_hi`` replaced) and
        ``rate_limited_stages``, the stages whose ratio moves at the rate limit (within one lattice step).

    Raises
    ------
    RepairInfeasible
        If no rate-feasible ratio path exists along ``path`` (with the first stage no ratio can serve).
    """
    c = disc.constants
    K = disc.n_stages
    n = nodes.size
    step = (nodes[-1] - nodes[0]) / max(n - 1, 1)
    op = nodes[0] + 0.5 * step * np.arange(2 * n - 1)       # op[a + b] = (nodes[a] + nodes[b]) / 2
    engine_on = (1.0 - path["e"][1:]).astype(float) if "e" in path else np.ones(K)
    cost = np.empty((K, op.size))
    p_lo = np.empty_like(cost)
    p_hi = np.empty_like(cost)
    operating_ratio_costs(path["v"], path["ib"], engine_on, disc.ds_m, disc.curvature_per_m,
                          disc.speed_limit_m_per_s, disc.sin_grade, op, c, cost, p_lo, p_hi)
    dead = np.flatnonzero(~np.isfinite(cost).any(axis=1))
    if dead.size:
        k = int(dead[0])
        raise RepairInfeasible(f"no CVT ratio serves stage {k} ({disc.edges_m[k]:.0f}-{disc.edges_m[k + 1]:.0f} m) "
                               f"with the relaxation's battery current")
    J = np.empty(n)
    choice = np.empty((K, n), np.int64)
    ratio_path_dp(cost, path["dt"], nodes, c.ratio_rate_max_per_s, J, choice)
    if not np.isfinite(J).any():
        raise RepairInfeasible("no rate-feasible CVT ratio path along the relaxation's speed profile")
    ir = trace_ratio_path(J, choice)
    idx = ir[:-1] + ir[1:]
    rows = np.arange(K)
    out = dict(path, ir=ir, ratio_op=op[idx], p_lo=p_lo[rows, idx], p_hi=p_hi[rows, idx])
    moved = np.abs(np.diff(nodes[ir]))
    limited = int(np.sum(moved >= c.ratio_rate_max_per_s * path["dt"] - step))
    return out, {"rate_limited_stages": limited}
