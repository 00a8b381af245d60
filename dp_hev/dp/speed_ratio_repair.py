r"""The rate-limit repair in speed and ratio: the relaxation's charge path kept, speeds and ratio re-optimised.

Why: the ratio-only repair (:func:`dp_hev.dp.rate_repair.repair_path`) keeps the relaxation's speeds, and those
are shaped for a ratio that may jump (measured, straight road: the free launch holds the ratio at 12.7 up to
10 m/s, then drops it by 3.8 in one 1.5 s stage). The joint optimum tapers the launch so that the ratio can follow;
the ratio-only repair cannot, and its cost was 0.16-0.45 g (0.4-0.3 %) on the shipped CVT missions. A ratio state
in the full DP is what resolves that, at ~10x a pass's work (the SoC axis times the ratio window squared).

What: with the engine running and the paper's linear fuel map, where the battery's charge is spent barely changes
the fuel, so this step keeps the relaxation's **charge per stage** ``dq_k = i_b dt`` (hence its SoC path and its
final SoC, exactly) and its engine states, and solves the DP over **(speed, ratio)** alone, without a SoC axis:

.. math::

    J_k(v, N) = \min_{v', N'} \; f_k(v, v', (N + N')/2 \mid dq_k) + \mu\,\Delta t_k(v, v')
                + J_{k+1}(v', N'), \qquad |N' - N| \le \dot N_{max}\,\Delta t_k

on a window of speeds around the path at every boundary (``v_min`` at the start, the end and every stop) and a
window of the ratio lattice around its ratio path, with the battery current ``dq_k / dt`` and the generator
covering the rest (where it cannot — engine stopped, generator at its limit — the battery covers the demand
and the charge moved is valued and restored afterwards, as in the ratio-only repair). The multiplier ``mu`` is
searched until the trip time is the path's own. The windows move and narrow over a few rounds
(:data:`SPEED_WINDOWS`), each re-centred on the last result where it pressed on an edge, and then keep
narrowing while a round still lowers the fuel by more than :data:`FINER_GAIN_RTOL` of it: the repair's speed
lattice is converged on its own, not left at the grid's.

The result is a feasible path of the rate-limited problem (every constraint of the ratio state's model checked),
no worse than the ratio-only repair it starts from (which lies inside the first window), so the error estimate's
bound (the relaxation's lower estimate) still holds.

Kernels: :func:`speed_ratio_costs` and :func:`speed_ratio_dp`; NumPy twins in
:mod:`dp_hev.dp.speed_ratio_repair_reference`.
"""

from __future__ import annotations

import math
import time

import numpy as np
from numba import njit, prange

from ..errors import SolveFailedError
from ..model.powertrain import split_fuel
from .level import Iterate, multiplier_scale_kg_per_s, search_multiplier
from .rate_repair import (RepairInfeasible, charge_value_kg_per_As, fixed_charge_fuel, rate_limited_stages,
                          repair_path, restore_charge)
from .stage_tables import powertrain_demand, stage_kinematics

__all__ = ["rate_limited_path", "speed_ratio_repair", "speed_ratio_costs", "speed_ratio_dp", "trace_speed_ratio_path", "speed_windows",
           "SPEED_WINDOWS", "FINER_FACTOR", "FINER_GAIN_RTOL", "MAX_FINER_ROUNDS", "RATIO_HALF_WIDTH_NODES", "MAX_RECENTRES", "RATE_SLACK", "TIME_TOLERANCE"]

#: Relative slack of the rate check (as the stage tables and the ratio-only repair).
RATE_SLACK = 1e-9

#: Rounds of the speed window: (speed step as a multiple of the grid's, half-width in those steps). Coarse
#: and wide first (+-1 m/s at the shipped grid: the launch the joint optimum tapers moves by up to ~1 m/s), then
#: the grid's step, then a quarter of it (the rollout's continuous speed is finer than the grid). After the last,
#: the step keeps shrinking by :data:`FINER_FACTOR` while a round still gains (:data:`FINER_GAIN_RTOL`).
SPEED_WINDOWS = ((4.0, 8), (1.0, 6), (0.25, 6))

#: Each further round's speed step is the last one's divided by this (its half-width stays the last round's).
FINER_FACTOR = 4.0

#: A further, finer round follows while the last one lowered the fuel by more than this share of it. Why: the
#: repair's own speed lattice is a discretisation of its own; near launches and stops the graded stages are
#: under a metre long (centimetres on the refined grids) and the speeds a fraction of a m/s, so a step of a
#: quarter of the grid's is coarse there.
#: Measured, monaco-3.8km CVT on default-x4 (the lattice above ending at 0.002 m/s): each round a quarter finer
#: gained 0.032, 0.0064, 0.0016 g (of 138.7: 0.028 % of the fuel in all, a ninth of the baselines' 0.25 %; the repair
#: cost 0.266 -> 0.227 g), for about 10 s more of a two-minute solve.
FINER_GAIN_RTOL = 2e-5

#: At most this many further rounds (the step then 4^-4 of the last fixed round's).
MAX_FINER_ROUNDS = 4

#: Ratio nodes (of the ratio-only repair's lattice) kept on each side of the ratio path.
RATIO_HALF_WIDTH_NODES = 10

#: Re-centrings per round where the result presses on a window edge.
MAX_RECENTRES = 2


@njit(cache=True, parallel=True)
def speed_ratio_costs(v_nodes, v_ok, dq, soc, engine_on, ds, curv, vlim, sin_grade, op_base, half, n_op, c,
                      charge_kg_per_As, fuel, dt):
    """Stage fuel of every speed transition and operating ratio of the windows, at a fixed charge per stage.

    Parameters
    ----------
    v_nodes : (K+1, n_w) the speeds of each boundary's window, m/s; ``v_ok`` (K+1, n_w) bool, the nodes that exist
    dq : (K,) the battery charge of each stage, A s (current = ``dq / dt``); soc : (K,) the SoC at each stage's
        start (fixed charges: the path's own); engine_on : (K,) 1.0 running, 0.0 stopped
    ds, curv, vlim, sin_grade : the stages' length (m), curvature points (K, P) (1/m), speed limit (m/s), mean
        sin(grade)
    op_base : (K,) the lowest operating ratio of each stage (the windows' first nodes' mean); half : half the
        ratio lattice's step; n_op : ``2 n_r - 1`` operating ratios ``op_base + m half``
    charge_kg_per_As : fuel value of battery charge moved where the current cannot be kept
    fuel, dt : (K, n_w, n_w, n_op) and (K, n_w, n_w) out: fuel (kg, ``inf`` infeasible) and stage time (s, NaN
        where the speeds are infeasible)
    """
    K = dq.shape[0]
    n_w = v_nodes.shape[1]
    for flat in prange(K * n_w):
        k = flat // n_w
        i = flat % n_w
        for j in range(n_w):
            for m in range(n_op):
                fuel[k, i, j, m] = math.inf
            dt[k, i, j] = math.nan
            if not (v_ok[k, i] and v_ok[k + 1, j]):
                continue
            r0, pw, d = stage_kinematics(v_nodes[k, i], v_nodes[k + 1, j], ds[k], curv[k], vlim[k], sin_grade[k], c)
            if r0 != 0:
                continue
            dt[k, i, j] = d
            ib = dq[k] / d
            for m in range(n_op):
                r, lo, hi = powertrain_demand(pw, d, ds[k], op_base[k] + m * half, c)
                if r != 0:
                    continue
                fuel[k, i, j, m] = fixed_charge_fuel(lo, hi, d, ib, soc[k], engine_on[k], charge_kg_per_As, c)[0]


@njit(cache=True, parallel=True)
def speed_ratio_dp(fuel, dt, r_off, step, rate_max, mu, end_node, J, choice):
    """Backward DP over (speed, ratio) windows: least ``fuel + mu dt`` to the end, the ratio rate-limited.

    Parameters
    ----------
    fuel, dt : from :func:`speed_ratio_costs` ((K, n_w, n_w, 2 n_r - 1), (K, n_w, n_w))
    r_off : (K+1,) int64, each boundary's first ratio node on the lattice of spacing ``step``
    rate_max : 1/s; mu : kg/s
    end_node : the speed node of the last boundary's window that is ``v_min``
    J : (K+1, n_w, n_r) out, least cost from each state (``inf``: none feasible)
    choice : (K, n_w, n_r) out, int64, the best next state ``j' n_r + b'`` (-1: none)
    """
    K = fuel.shape[0]
    n_w = fuel.shape[1]
    n_r = J.shape[2]
    for j in range(n_w):
        for b in range(n_r):
            J[K, j, b] = 0.0 if j == end_node else math.inf
    for k in range(K - 1, -1, -1):
        for flat in prange(n_w * n_r):
            i = flat // n_r
            a = flat % n_r
            best = math.inf
            arg = -1
            g = r_off[k] + a
            for j in range(n_w):
                d = dt[k, i, j]
                if not d == d:
                    continue
                reach = int(math.floor(rate_max * d * (1.0 + RATE_SLACK) / step + 1e-9))
                lo = max(0, g - reach - r_off[k + 1])
                hi = min(n_r - 1, g + reach - r_off[k + 1])
                for b in range(lo, hi + 1):
                    # operating ratio (N_a + N_b) / 2 = op_base[k] + (a + b) half
                    val = fuel[k, i, j, a + b] + mu * d + J[k + 1, j, b]
                    if val < best:
                        best = val
                        arg = j * n_r + b
            J[k, i, a] = best
            choice[k, i, a] = arg


def trace_speed_ratio_path(J: np.ndarray, choice: np.ndarray, start_node: int) -> tuple[np.ndarray, np.ndarray]:
    """(K+1,) speed-window and ratio-window indices of the least-cost path from the start's ``start_node``
    (the best start ratio; ties: the lowest)."""
    K = choice.shape[0]
    n_r = J.shape[2]
    js = np.empty(K + 1, np.int64)
    bs = np.empty(K + 1, np.int64)
    js[0], bs[0] = start_node, int(np.argmin(J[0, start_node]))
    for k in range(K):
        nxt = int(choice[k, js[k], bs[k]])
        if nxt < 0:
            raise SolveFailedError(f"speed-ratio repair: no successor at stage {k}")
        js[k + 1], bs[k + 1] = divmod(nxt, n_r)
    return js, bs


def speed_windows(v_centre: np.ndarray, pinned: np.ndarray, dv: float, half: int, v_min: float
                  ) -> tuple[np.ndarray, np.ndarray, int]:
    """The speed window of each boundary: ``v_centre + (j - half) dv``, ``j = 0 .. 2 half``; nodes below ``v_min``
    do not exist, and a pinned boundary (start, end, stops) has only its centre, ``v_min``.

    Returns ``(v_nodes (K+1, n_w), v_ok (K+1, n_w) bool, centre index)``.
    """
    j = np.arange(2 * half + 1)
    v = np.asarray(v_centre, float)[:, None] + (j[None, :] - half) * dv
    ok = v >= v_min - 1e-12
    pinned = np.asarray(pinned, bool)
    v[pinned] = v_min
    ok[pinned] = j[None, :] == half
    return v, ok, half


#: The repair's multiplier search meets the path's own trip time within this share of it (the solve's last level
#: aims at 0.05 %: a quarter of its 0.2 % tolerance; this step is cheap, so it aims at a fifth of that).
TIME_TOLERANCE = 5e-4
TIME_AIM = 0.2


def _stage_path(disc, v, ir, nodes, dq, soc, engine_on, lam) -> dict:
    """Controls and powers of a (speed, ratio-node) path at the fixed charges (the kernels' own model)."""
    c = disc.constants
    K = disc.n_stages
    half = 0.5 * (nodes[-1] - nodes[0]) / max(nodes.size - 1, 1)
    rop = nodes[0] + half * (ir[:-1] + ir[1:])
    out = {n: np.empty(K) for n in ("ib", "p_lo", "p_hi", "dt", "pw")}
    for k in range(K):
        r0, pw, d = stage_kinematics(v[k], v[k + 1], disc.stage_length_m[k], disc.curvature_points_per_m[k],
                                     disc.speed_limit_m_per_s[k], disc.sin_grade[k], c)
        r, lo, hi = powertrain_demand(pw, d, disc.stage_length_m[k], rop[k], c)
        f, i = fixed_charge_fuel(lo, hi, d, dq[k] / d, soc[k], engine_on[k], lam, c)
        if r0 != 0 or r != 0 or not np.isfinite(f):
            raise SolveFailedError(f"speed-ratio repair: stage {k} of the traced path is infeasible")
        out["ib"][k], out["p_lo"][k], out["p_hi"][k], out["dt"][k], out["pw"][k] = i, lo, hi, d, pw
    out["ratio_op"] = rop
    return out


def _fuel_g(disc, p, soc: np.ndarray, engine_on: np.ndarray) -> float:
    """The path's fuel, g: the running stages' (generator and idle fuel); a stopped stage burns none (the engine
    states, hence the start penalties, are the path's own and the same for every candidate)."""
    return 1e3 * float(sum(split_fuel(ib, s, lo, hi, d, disc.constants)[0]
                           for ib, s, lo, hi, d, on in zip(p["ib"], soc, p["p_lo"], p["p_hi"], p["dt"], engine_on) if on))


def _speed_rounds():
    """The speed windows' rounds: :data:`SPEED_WINDOWS`, then up to :data:`MAX_FINER_ROUNDS` finer ones
    (the caller stops them once a round gains too little)."""
    yield from SPEED_WINDOWS
    factor, h = SPEED_WINDOWS[-1]
    for _ in range(MAX_FINER_ROUNDS):
        factor /= FINER_FACTOR
        yield factor, h


def speed_ratio_repair(disc, path: dict, nodes: np.ndarray, mu0: float) -> tuple[dict, dict]:
    """Re-optimise speeds and ratios along a rate-feasible path at its charges per stage (module docstring).

    Parameters
    ----------
    disc : Discretisation of the relaxation (stages, road, SoC window, constants; its speed step sets the windows')
    path : dict, a rate-feasible path on ``nodes`` (the ratio-only repair's: ``v``, ``ir``, ``soc``, ``ib``, ``dt``,
        ``e``, ...)
    nodes : (n,) the uniform ratio lattice of ``path["ir"]``
    mu0 : kg/s, the multiplier to start the search from (the relaxation's)

    Returns
    -------
    (path, info) : the best path found (``path`` itself where no round improved on it; its trip time within
        :data:`TIME_TOLERANCE` of ``path``'s) and ``{"rounds": [...], "fuel_before_g", "fuel_g"}``.
    """
    c = disc.constants
    K = disc.n_stages
    n = nodes.size
    step = (nodes[-1] - nodes[0]) / max(n - 1, 1)
    half = 0.5 * step
    engine_on = (1.0 - np.asarray(path["e"][1:], float)) if "e" in path else np.ones(K)
    dq = np.asarray(path["ib"], float) * np.asarray(path["dt"], float)
    # the charges per stage are kept, so is the SoC at every boundary: the battery is evaluated on the path's SoC
    soc = np.ascontiguousarray(np.asarray(path["soc"], float)[:K])
    lam = charge_value_kg_per_As(disc, path["ib"], soc, engine_on, path["dt"])
    target = float(np.sum(path["dt"]))
    tol = TIME_TOLERANCE * target
    pinned = disc.stop_mask.copy()
    pinned[[0, -1]] = True
    v_min = float(disc.speeds_m_per_s[0])
    dv_grid = float(disc.speeds_m_per_s[1] - disc.speeds_m_per_s[0])
    n_r = min(n, 2 * RATIO_HALF_WIDTH_NODES + 1)
    best, best_fuel = path, _fuel_g(disc, path, soc, engine_on)
    info = {"fuel_before_g": best_fuel, "rounds": []}
    centre = path
    mu = float(mu0)
    level_gain = 0.0
    for level, (factor, h) in enumerate(_speed_rounds()):
        if level >= len(SPEED_WINDOWS) and level_gain <= FINER_GAIN_RTOL * best_fuel:
            break
        fuel_before_level = best_fuel
        for attempt in range(MAX_RECENTRES + 1):
            t0 = time.perf_counter()
            v_nodes, v_ok, mid = speed_windows(centre["v"], pinned, factor * dv_grid, h, v_min)
            r_off = np.clip(np.asarray(centre["ir"], np.int64) - RATIO_HALF_WIDTH_NODES, 0, n - n_r).astype(np.int64)
            op_base = nodes[0] + (r_off[:-1] + r_off[1:]) * half
            n_w = v_nodes.shape[1]
            fuel = np.empty((K, n_w, n_w, 2 * n_r - 1))
            dt = np.empty((K, n_w, n_w))
            speed_ratio_costs(v_nodes, v_ok, dq, soc, engine_on, disc.stage_length_m, disc.curvature_points_per_m,
                              disc.speed_limit_m_per_s, disc.sin_grade, op_base, half, 2 * n_r - 1, c, lam, fuel, dt)
            J = np.empty((K + 1, n_w, n_r))
            choice = np.empty((K, n_w, n_r), np.int64)

            passes = []

            def f(m, v_nodes=v_nodes, r_off=r_off, fuel=fuel, dt=dt, J=J, choice=choice, passes=passes):
                passes.append(m)
                speed_ratio_dp(fuel, dt, r_off, step, c.ratio_rate_max_per_s, m, mid, J, choice)
                if not np.isfinite(J[0, mid]).any():
                    raise SolveFailedError("speed-ratio repair: no feasible path in the windows")
                js, bs = trace_speed_ratio_path(J, choice, mid)
                rows = np.arange(K + 1)
                p = {"v": v_nodes[rows, js], "ir": r_off + bs, "js": js, "bs": bs}
                t = float(np.sum(dt[np.arange(K), js[:-1], js[1:]]))
                return Iterate(m, t - target, p, float(J[0, mid, bs[0]]))

            try:
                res = search_multiplier(f, tol, target, None, mu, None, multiplier_scale_kg_per_s(c), aim=TIME_AIM)
            except SolveFailedError as exc:
                info["rounds"].append({"speed_step_m_per_s": factor * dv_grid, "failed": str(exc)})
                break
            if not isinstance(res, Iterate):
                res = res[1]          # the faster side of a jump across the band: it arrives early
            mu = res.mu
            p = res.path
            cand = dict(path, v=p["v"], ir=p["ir"], **_stage_path(disc, p["v"], p["ir"], nodes, dq, soc, engine_on, lam))
            if np.any(cand["ib"] * cand["dt"] != dq):
                try:
                    cand["ib"] = restore_charge(disc, cand["ib"], engine_on, cand, cand["p_lo"], cand["p_hi"],
                                                float(np.sum(dq)))
                except RepairInfeasible as exc:
                    # this window's path cannot keep the trip's charge (with start/stop: the stages it moved are
                    # engine-off, the running ones at their limits); the best path so far stands
                    info["rounds"].append({"speed_step_m_per_s": factor * dv_grid, "failed": str(exc),
                                           "passes": len(passes), "wall_time_s": time.perf_counter() - t0})
                    break
            cand["soc"] = path["soc"][0] - np.concatenate([[0.0], np.cumsum(cand["ib"] * cand["dt"])]) / c.capacity_C
            t_c = float(np.sum(cand["dt"]))
            fuel_c = _fuel_g(disc, cand, cand["soc"], engine_on)
            in_window = cand["soc"].min() >= disc.socs[0] - 1e-9 and cand["soc"].max() <= disc.socs[-1] + 1e-9
            # where the windows pressed on an edge that is not the lattice's (or v_min's)
            js, bs = p["js"], p["bs"]
            edge_v = ((js == 0) & v_ok[np.arange(K + 1), 0] & (v_nodes[:, 0] > v_min + 1e-12)) | (js == n_w - 1)
            edge_r = ((bs == 0) & (r_off > 0)) | ((bs == n_r - 1) & (r_off + n_r < n))
            rec = {"speed_step_m_per_s": factor * dv_grid, "speed_nodes": n_w, "ratio_nodes": n_r, "mu_kg_per_s": mu,
                   "fuel_g": fuel_c, "trip_time_s": t_c, "speed_bound_at": int(edge_v.sum()),
                   "ratio_bound_at": int(edge_r.sum()), "passes": len(passes), "wall_time_s": time.perf_counter() - t0}
            info["rounds"].append(rec)
            # candidates are compared at the path's trip time (dF/dT = -mu): a slower one is not better for that
            if abs(t_c - target) <= tol and in_window and fuel_c + 1e3 * mu0 * (t_c - target) < best_fuel:
                best, best_fuel = cand, fuel_c + 1e3 * mu0 * (t_c - target)
            centre = cand
            if not (edge_v.any() or edge_r.any()):
                break
        level_gain = fuel_before_level - best_fuel
    info["fuel_g"] = _fuel_g(disc, best, best["soc"], engine_on)
    return best, info


def rate_limited_path(disc, path: dict, nodes: np.ndarray, mu: float) -> tuple[dict, dict]:
    """The rate-limit repair of a ``free``-ratio path: the least-fuel rate-feasible ratio path along it
    (:func:`dp_hev.dp.rate_repair.repair_path`), then its speeds and ratios re-optimised together at its charges
    (:func:`speed_ratio_repair`). One function for the solve and a store's rollout, so both give the same path.

    Parameters
    ----------
    disc : the relaxation's Discretisation; path : its rolled-out raw path; nodes : (n,) the repair's ratio lattice
        (the relaxation's search ratios); mu : the relaxation's multiplier, kg/s

    Returns
    -------
    (path, info) : the repaired path and ``{"speed_ratio_gain_g", "speed_ratio_rounds", "rate_limited_stages"}``
        (the gain: the ratio-only repair's fuel less the returned path's, g)

    Raises
    ------
    RepairInfeasible
        If no rate-feasible ratio path exists along ``path``.
    """
    ratio_only, _ = repair_path(disc, path, nodes)
    out, sr = speed_ratio_repair(disc, ratio_only, nodes, mu)
    return out, {"speed_ratio_gain_g": sr["fuel_before_g"] - sr["fuel_g"], "speed_ratio_rounds": sr["rounds"],
                 "rate_limited_stages": rate_limited_stages(nodes, out["ir"], out["dt"],
                                                            disc.constants.ratio_rate_max_per_s)}
