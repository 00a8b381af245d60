"""The DP solver: backward passes under a searched time multiplier, then the forward rollout.

Constraint handling (MODEL.md §3):

* **Trip time** — the stage cost is ``fuel + mu * dt``; ``mu`` (kg/s) is searched (bracketing, then
  Illinois false position) until the rolled-out trip time is within ``time_tolerance`` (relative) of
  ``T = L / v_ave``. Each iterate is a full backward pass and rollout.
* **Final SoC** — terminal cost ``penalty * max(0, SoC(0) - SoC)``: piecewise linear with its kink on
  the SoC(0) node, so the linear interpolation of the value function represents it *exactly* (there
  is no infinite wall whose interpolation leaks into feasible states, the artefact DPM's boundary-line
  method exists to fix). The slope (default 5 kg per unit SoC) is ~10x the fuel value of charge, so
  the optimum ends at SoC(0); the rollout, with continuous SoC and a fine current grid, lands on it.
  ``|SoC(T) - SoC(0)| <= soc_tolerance`` is then checked, not assumed.
* **End speeds** — the rollout starts at ``v_min`` and the terminal value admits only ``v_min``.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np
import xarray as xr

from .backward import BackwardStats, backward_pass, stage_table, table_bytes
from .discretisation import Discretisation, discretise
from ..errors import FieldError, InfeasibleMissionError, InputError, SolveFailedError
from .grid import Grid
from ..model.powertrain import dissipation_torque, split_fuel
from ..base.progress import progress_bar
from ..base.records import check_range
from .rollout_kernels import rollout_path
from ..mission.scenario import Scenario
from .stage_tables import REASONS
from .error_estimate import coarse_grid, two_grid_estimate, unavailable
from .trajectory import build_trajectory, summarise

__all__ = ["SolverSettings", "Solution", "solve", "solve_to_tolerance", "ToleranceNotReached", "rollout_path_arrays", "trajectory_from_path",
           "diagnose_infeasibility", "grade_cause", "memory_estimate_bytes"]


@dataclass(frozen=True)
class SolverSettings:
    """Settings of one solve.

    Attributes
    ----------
    ratio_mode : {"fixed", "free", "state"} or None (the transmission's default)
    time_tolerance : relative trip-time tolerance of the multiplier search
    soc_tolerance : allowed ``|SoC(T) - SoC(0)|``
    terminal_penalty_kg : terminal SoC-deficit slope, kg per unit SoC
    max_multiplier_iterations : backward passes allowed in the multiplier search
    table_cache_bytes : stage tables are kept across backward passes when they fit in this many bytes
    warm_start : start the multiplier search from a cheaper solve of the same mission: in ``state`` mode
        the ``free``-ratio solve on the same grid (itself started from the coarse level), otherwise the
        error estimate's coarse level
    error_estimate : also solve on the grid with every step doubled (speed, SoC, ratio; not the stage
        length) and report the discretisation-error estimate (:mod:`dp_hev.dp.error_estimate`)
    """
    ratio_mode: str | None = None
    time_tolerance: float = 0.002
    soc_tolerance: float = 1e-3
    terminal_penalty_kg: float = 5.0
    max_multiplier_iterations: int = 40
    table_cache_bytes: int = 1 << 30
    warm_start: bool = True
    error_estimate: bool = True

    def __post_init__(self):
        check_range("time_tolerance", self.time_tolerance, 1e-6, 0.1)
        check_range("soc_tolerance", self.soc_tolerance, 1e-6, 0.1)
        check_range("terminal_penalty_kg", self.terminal_penalty_kg, 0.5, 1e4)
        check_range("max_multiplier_iterations", self.max_multiplier_iterations, 1, 200)


@dataclass
class Solution:
    """Result of :func:`solve`.

    Attributes
    ----------
    values : ndarray (K+1, n_r, n_v, n_soc)
        The value functions the rollout uses: ``values[k+1]`` with multiplier ``stage_mu[k]``. For a banded
        solve ``n_r`` and ``n_v`` are the band's window sizes (``disc.band`` holds the offsets).
    stage_mu : ndarray (K,)
        Time multiplier of each stage's cost (all equal to ``mu`` from :func:`solve`; the rollout
        kernels accept per-stage values).
    mu : float
        The time multiplier, kg/s.
    summary : dict
        Fuel, economy, trip time, SoC, ... and the discretisation-error estimate
        (``fuel_error_estimate_g``, ``fuel_lower_estimate_g``; :mod:`dp_hev.dp.error_estimate`).
    coarse : Solution or None
        The error estimate's coarse level (its value functions dropped); None for a banded grid, whose
        levels are listed in ``summary["banded_levels"]`` (:mod:`dp_hev.dp.refinement`).
    """
    scenario: Scenario
    grid: Grid
    settings: SolverSettings
    disc: Discretisation
    mu: float
    stage_mu: np.ndarray
    values: np.ndarray
    trajectory: xr.Dataset
    summary: dict
    iterations: list = field(default_factory=list)
    stats: BackwardStats = field(default_factory=BackwardStats)
    wall_time_s: float = 0.0
    coarse: "Solution | None" = None


def _empty_path(K):
    return {"v": np.zeros(K + 1), "ir": np.zeros(K + 1, np.int64), "soc": np.zeros(K + 1), "e": np.zeros(K + 1, np.int64),
            **{n: np.full(K, np.nan) for n in ("ib", "ratio_op", "p_lo", "p_hi", "dt", "pw")}}


def rollout_path_arrays(disc: Discretisation, values: np.ndarray, stage_mu: np.ndarray, k_start: int = 0,
                        prefix: dict | None = None) -> tuple[dict, int]:
    """Raw rollout: node indices, SoC and controls. Returns ``(path, stages_done)``.

    With ``prefix`` (a path) and ``k_start > 0`` the stages before ``k_start`` are copied from
    ``prefix`` and the rollout continues from its state at ``k_start``.
    """
    K = disc.n_stages
    path = _empty_path(K)
    if prefix is not None and k_start > 0:
        for name, arr in path.items():
            n = k_start + 1 if arr.size == K + 1 else k_start
            arr[:n] = prefix[name][:n]
    else:
        k_start = 0
        path["soc"][0] = disc.socs[disc.soc_index0]
        path["v"][0] = disc.speeds_m_per_s[0]
    done = rollout_path(values, np.asarray(stage_mu, float), k_start, disc.mode_code, disc.speeds_m_per_s,
                        disc.rollout_speed_sub, disc.ratios,
                        disc.search_ratios, disc.stage_length_m, disc.curvature_points_per_m, disc.speed_limit_m_per_s, disc.sin_grade,
                        disc.ib_fine_A, disc.pb_fine_W, disc.ib_grid_A, disc.pb_grid_W, float(disc.socs[0]),
                        disc.soc_step, disc.constants,
                        path["v"], path["ir"], path["soc"], path["ib"], path["ratio_op"], path["p_lo"], path["p_hi"],
                        path["dt"], path["pw"], path["e"],
                        disc.constants.idle_fuel_kg_per_s * disc.dwell_at_edge_s,
                        disc.speed_offsets(), disc.ratio_offsets())
    return path, done


def trajectory_from_path(disc: Discretisation, path: dict, scenario: Scenario) -> xr.Dataset:
    """The trajectory Dataset of a raw rollout path."""
    return build_trajectory(disc, path, scenario.route.s_m, scenario.route.curvature_per_m,
                            scenario.parameters.primary_source.fuel_heating_value_J_per_kg)


def diagnose_infeasibility(disc: Discretisation, scenario: Scenario) -> InfeasibleMissionError:
    """Find the first distance where no feasible transition remains, and the binding constraint.

    Forward reachability of the (ratio, speed) nodes from ``v_min``, and backward reachability of
    ``v_min`` at the end, over the feasible transitions of each stage (SoC ignored). The first stage
    whose reachable states cannot continue is reported with the reason most of its blocked
    transitions fail on; if speeds can connect everywhere, the battery window is binding.
    """
    K = disc.n_stages
    # an impassable grade is the cause wherever the reachable sets empty (they may empty earlier: a
    # speed too high to brake for it in time)
    for k in range(K):
        cause = grade_cause(disc, k)
        if cause is not None:
            return InfeasibleMissionError(f"{scenario.name}: mission infeasible at {disc.edges_m[k]:.0f} m: {cause}")
    n_r, n_v = disc.ratios.size, disc.speeds_m_per_s.size
    tables = [stage_table(disc, k) for k in range(K)]

    def adjacency(k):
        code = tables[k].code
        if code.ndim == 2:
            return code == 0, code          # (v, v')
        # (N, v, v', N') -> flattened (N*v, N'*v')
        ok = np.transpose(code == 0, (0, 1, 3, 2)).reshape(n_r * n_v, n_r * n_v)
        return ok, np.transpose(code, (0, 1, 3, 2)).reshape(n_r * n_v, n_r * n_v)

    n = n_r * n_v if disc.ratio_mode == "state" else n_v
    at_v_min = np.arange(n) % n_v == 0          # node order (ratio, speed): speed index = i % n_v
    stops = disc.stop_mask
    start = np.zeros(n, bool)
    if disc.ratio_mode == "state":
        start[np.arange(n_r) * n_v] = True
    else:
        start[0] = True

    def report(k, blocked):
        reasons = blocked[blocked != 0]
        worst = int(np.bincount(reasons).argmax()) if reasons.size else 0
        return InfeasibleMissionError(
            f"{scenario.name}: mission infeasible: no feasible transition remains at distance {disc.edges_m[k]:.0f} m "
            f"(stage {k}, curvature {disc.curvature_per_m[k]:.4f} 1/m, limit {disc.speed_limit_m_per_s[k] * 3.6:.0f} km/h); "
            f"binding constraint: {REASONS.get(worst, 'no feasible transition')}")

    # forward: the nodes reachable from v_min
    reach = [start]
    for k in range(K):
        ok, code = adjacency(k)
        nxt = ok[reach[k]].any(axis=0)
        if stops[k + 1]:
            nxt &= at_v_min
        if not nxt.any():
            return report(k, code[reach[k]])
        reach.append(nxt)
    # backward: the nodes from which v_min at the end is reachable
    back = [None] * (K + 1)
    back[K] = start.copy()
    for k in range(K - 1, -1, -1):
        ok, _ = adjacency(k)
        back[k] = (ok & back[k + 1][None, :]).any(axis=1)
        if stops[k]:
            back[k] &= at_v_min
    # the last stage whose reachable nodes cannot continue to the goal is where the feasible set empties
    for k in range(K - 1, -1, -1):
        if not (reach[k] & back[k]).any():
            _, code = adjacency(k)
            return report(k, code[reach[k]][:, back[k + 1]])
    return InfeasibleMissionError(
        f"{scenario.name}: mission infeasible: speeds connect along the whole route but no battery current keeps "
        f"SoC within [{disc.socs[0]:g}, {disc.socs[-1]:g}] with the generator limit; binding constraint: "
        f"battery energy window / generator power")


def grade_cause(disc: Discretisation, k: int) -> str | None:
    """Why stage ``k`` is impassable if its grade is the cause: the force to hold ``v_min`` there exceeds
    what the acceleration diamond (and, climbing, the motor at its current limit) allows; else None.

    In the distance domain every stage must be driven at ``v >= v_min``: a grade needing more than
    ``m ax_max`` of traction (or braking), or more than the motor's peak force through the highest ratio,
    cannot be passed at any speed, whatever the grid.
    """
    c = disc.constants
    sg = float(disc.sin_grade[k])
    if abs(sg) < 0.02:
        return None
    v = float(disc.speeds_m_per_s[0])
    f_hold = c.rolling_N + c.drag_N_s2_per_m2 * v * v + c.mass_kg * c.gravity_m_per_s2 * sg   # N, < 0: braking
    limits = {"acceleration diamond m ax_max": c.mass_kg * c.accel_long_max}
    if f_hold > 0:
        ratios = disc.search_ratios if disc.ratio_mode == "free" else disc.ratios
        n_top = float(np.nanmax(ratios))
        wm = n_top * v / c.wheel_radius_m
        t_peak = 1.5 * c.pole_pairs * c.flux_Wb * c.imax_A + float(dissipation_torque(wm, c))
        limits[f"motor peak torque {t_peak:.0f} N m at ratio {n_top:.2f}"] = t_peak * n_top / c.wheel_radius_m * c.eta_t
    which = min(limits, key=limits.get)
    if abs(f_hold) <= limits[which]:
        return None
    tan = sg / np.sqrt(1.0 - sg * sg)
    a, b = disc.edges_m[k], disc.edges_m[k + 1]
    return (f"the road grade {tan:+.1%} over {a:.0f}-{b:.0f} m cannot be {'climbed' if f_hold > 0 else 'descended'}: "
            f"holding even v_min = {v:g} m/s there needs {abs(f_hold) / 1e3:.2f} kN of "
            f"{'traction' if f_hold > 0 else 'braking'}, at most {limits[which] / 1e3:.2f} kN is allowed ({which}); "
            f"if the elevation comes from a GPS receiver, smooth it more ([route] elevation_smoothing_m) or drop it")


#: The multiplier search aims at this share of the trip-time tolerance: the reported fuel is at the rolled-out trip
#: time, and on the rural route the 0.2 % tolerance alone is worth up to 0.28 % of fuel (``mu dT``); where the trip
#: time jumps across the aim, the nearer side within the whole tolerance is accepted (:func:`_search`).
TIME_AIM_FRACTION = 0.25


@dataclass
class _Eval:
    mu: float
    gap_s: float          # rolled-out trip time minus target
    path: dict
    value_kg: float       # V_0 at the start state: the backward pass's estimate of fuel + mu T


def solve(scenario: Scenario, grid: Grid, settings: SolverSettings = SolverSettings(),
          progress: bool = False, checkpoint=None) -> Solution:
    """Solve the mission by DP: search ``mu`` until the trip time is met, return the optimal trajectory
    with its discretisation-error estimate.

    A banded grid (``grid.band_levels > 0``, the shipped default) is solved by multi-level refinement
    (:func:`dp_hev.dp.refinement.solve_banded`: a global pass on a coarse lattice, then finer passes inside
    bands around the optimum, widened where they bind); its last two levels give the error estimate, and
    ``checkpoint`` is not used. On a plain grid:

    With ``settings.error_estimate`` (the default) the mission is first solved on the grid with every step
    doubled (measured: 8-40 % of the fine solve's time, ``dp-hev bench``); its multiplier starts the fine
    search, and the two fuels give ``fuel_error_estimate_g`` (:mod:`dp_hev.dp.error_estimate`). When that coarse level
    cannot be solved (a grid too coarse for the mission) the fine solve goes on and the summary says why
    there is no estimate (``error_estimate_note``).

    The rolled-out trip time ``T(mu)`` is non-increasing. With the rollout's continuous speed it
    moves in small steps; where one step jumps across the tolerance band (a coarse grid, or engine start/stop
    switching between two engine patterns), the faster side is returned: it arrives early, so its fuel bounds the
    target's optimum from above, and ``summary["trip_time_jump_s"]`` names both neighbouring trip times.

    Parameters
    ----------
    scenario, grid, settings
    progress : bool
        Report progress (stages and multiplier iterations) on stderr: a bar on a terminal, plain
        timestamped lines otherwise (:func:`dp_hev.base.progress.progress_bar`).
    checkpoint : dp_hev.dp.checkpoint.Checkpoint, optional
        Record progress there after every stage; if it holds the progress of an interrupted solve of the
        same problem, replay and resume it (bit-identical to an uninterrupted solve).

    Raises
    ------
    InfeasibleMissionError
        With the first distance where no feasible transition remains and why, or the fastest feasible
        trip time when the average speed cannot be reached.
    """
    if grid.band_levels > 0:
        # multi-level refinement: its levels give the error estimate; a checkpoint covers plain-DP grids only
        from .refinement import solve_banded
        return solve_banded(scenario, grid, settings, progress)
    t_start = time.perf_counter()
    coarse, note = None, "disabled (SolverSettings.error_estimate = False)"
    if settings.error_estimate:
        coarse, note = _coarse_level(scenario, grid, settings, progress)
    return _with_estimate(scenario, grid, settings, progress, checkpoint, coarse, note, t_start)


def _with_estimate(scenario, grid, settings, progress, checkpoint, coarse, note, t_start) -> Solution:
    """Solve on ``grid`` warm-started from ``coarse`` (a Solution or None) and attach the estimate."""
    warm = None
    if coarse is not None and settings.warm_start:
        warm = (coarse.mu, _slope_from(coarse.iterations, scenario.driving_time_s))
    sol = _solve_level(scenario, grid, settings, progress, checkpoint, warm)
    if coarse is not None:
        sol.summary.update(two_grid_estimate(sol.summary, coarse.summary, scenario.trip_time_s, coarse.grid.name))
        sol.summary["coarse_level_wall_time_s"] = coarse.summary["wall_time_s"]
        coarse.values = None          # the estimate needs its summary, not its value functions
        sol.coarse = coarse
    else:
        sol.summary.update(unavailable(note))
    sol.wall_time_s = time.perf_counter() - t_start
    sol.summary["wall_time_s"] = sol.wall_time_s
    return sol


class ToleranceNotReached(SolveFailedError):
    """``solve_to_tolerance`` stopped at a limit; ``solution`` is the finest level it reached."""

    def __init__(self, message: str, solution: "Solution"):
        super().__init__(message)
        self.solution = solution


#: Work of the next refinement level relative to the last one (speed x2: transitions x4, SoC x2; a CVT
#: ratio state x4 more): a lower estimate, used to refuse a level that cannot finish in the time left.
LEVEL_COST_FACTOR = {"fixed": 8.0, "free": 8.0, "state": 32.0}
#: A banded grid refines by one more level, re-solving the chain: the next solve costs at least about twice
#: the last (the new level's windows have the same node counts, at twice the SoC nodes).
BANDED_LEVEL_COST_FACTOR = 2.0


def solve_to_tolerance(scenario: Scenario, grid: Grid, rtol: float, settings: SolverSettings = SolverSettings(),
                       max_time_s: float = 3600.0, progress: bool = False) -> Solution:
    """Solve, then refine the grid (all steps halved) until the error estimate is at most ``rtol`` x fuel.

    Each level is warm-started from the one before, which is also its coarse level: a refinement costs one
    solve. ``summary["refinement_levels"]`` lists every level (grid, fuel, estimate, wall time).

    Raises
    ------
    ToleranceNotReached
        A limit stopped the refinement first: the time (``max_time_s``, with the next level's cost
        predicted from the last one's), the memory (the next level's estimate exceeds what is
        available), the finest grid (a step would leave its allowed range), or (``state`` mode by relaxation
        and repair) the repair cost, which is part of the estimate and does not shrink with the grid. The message names the
        limit and the estimate reached; ``.solution`` is the finest level solved.
    """
    check_range("rtol", rtol, 1e-6, 0.5)
    t_start = time.perf_counter()
    settings = dataclasses.replace(settings, error_estimate=True)
    sol = solve(scenario, grid, settings, progress=progress)
    levels = ([_level_record(sol.coarse)] if sol.coarse is not None else []) + [_level_record(sol)]
    factor = 1

    def reached(s):
        return s.summary["fuel_error_estimate_g"] is not None and s.summary["fuel_error_estimate_g"] <= rtol * s.summary["fuel_g"]

    def stop(limit: str, detail: str):
        est = sol.summary["fuel_error_estimate_g"]
        where = (f"estimate {est:.3f} g ({est / sol.summary['fuel_g']:.3%} of the fuel)" if est is not None
                 else f"no estimate ({sol.summary.get('error_estimate_note')})")
        sol.summary.update(rtol=rtol, rtol_reached=False, refinement_levels=levels, refinement_stopped_by=limit,
                           wall_time_s=time.perf_counter() - t_start)
        return ToleranceNotReached(
            f"{scenario.name}: --rtol {rtol:g} not reached: {where} on grid {sol.grid.name} after {len(levels)} "
            f"levels; stopped by the {limit} limit: {detail}", sol)

    banded = grid.band_levels > 0
    while not reached(sol):
        rl = sol.summary.get("rate_limit") or {}
        if rl.get("method") == "repair" and rl["repair_cost_g"] > rtol * sol.summary["fuel_g"]:
            # the estimate includes the repair cost, which refining the grid does not remove
            raise stop("repair-cost", f"the rate-limit repair cost {rl['repair_cost_g']:.3f} g alone exceeds "
                                      f"rtol x fuel and does not shrink with the grid; use a grid with "
                                      f"rate_limit_method = \"lattice\" (the ratio as a DP state)")
        factor *= 2
        try:
            # a banded grid gains a level (its global pass stays); a plain grid has every step halved
            nxt = (grid.deepened(int(np.log2(factor)), name=f"{grid.name}-x{factor}")
                   if banded else grid.refined(factor, name=f"{grid.name}-x{factor}", ratio_steps=True))
        except FieldError as err:
            raise stop("finest-grid", str(err)) from None
        if banded:
            # a banded solve holds its windows, not the finest lattice (widened windows need up to 4x more)
            from .refinement import finest_level_disc
            need = memory_estimate_bytes(finest_level_disc(scenario, nxt, settings.ratio_mode), settings)
        else:
            need = memory_estimate_bytes(discretise(scenario, nxt, settings.ratio_mode), settings)
        avail = _available_memory_bytes()
        if avail is not None and need > avail:
            raise stop("memory", f"grid {nxt.name} needs about {need / 2 ** 30:.1f} GiB, "
                                 f"{avail / 2 ** 30:.1f} GiB are available") from None
        elapsed = time.perf_counter() - t_start
        predicted = levels[-1]["wall_time_s"] * (BANDED_LEVEL_COST_FACTOR if banded
                                                 else LEVEL_COST_FACTOR[sol.disc.ratio_mode])
        if elapsed + predicted > max_time_s:
            raise stop("time", f"grid {nxt.name} would take about {predicted:.0f} s more, "
                               f"{max_time_s - elapsed:.0f} s of max_time_s = {max_time_s:g} s are left") from None
        if banded:
            sol = solve(scenario, nxt, settings, progress=progress)
        else:
            sol = _with_estimate(scenario, nxt, settings, progress, None, sol, None, time.perf_counter())
        levels.append(_level_record(sol))
    sol.summary.update(rtol=rtol, rtol_reached=True, refinement_levels=levels,
                       wall_time_s=time.perf_counter() - t_start)
    sol.wall_time_s = sol.summary["wall_time_s"]
    return sol


def _level_record(sol: Solution) -> dict:
    s = sol.summary
    return {"grid": sol.grid.name, "speed_step_m_per_s": sol.grid.speed_step_m_per_s, "soc_step": sol.grid.soc_step,
            "fuel_g": s["fuel_g"], "fuel_error_estimate_g": s.get("fuel_error_estimate_g"),
            "wall_time_s": s["wall_time_s"], "backward_passes": s["backward_passes"]}


def _coarse_level(scenario: Scenario, grid: Grid, settings: SolverSettings, progress: bool):
    """The error estimate's coarse level: ``(Solution, None)``, or ``(None, why not)``."""
    try:
        g2 = coarse_grid(grid)
    except FieldError as err:
        return None, f"no coarse level: {err}"
    try:
        return _solve_level(scenario, g2, dataclasses.replace(settings, error_estimate=False),
                            progress, None, None), None
    except (InfeasibleMissionError, SolveFailedError, InputError) as err:
        return None, f"the coarse level ({g2.name}) could not be solved: {err}"


def _solve_level(scenario: Scenario, grid: Grid, settings: SolverSettings, progress: bool, checkpoint,
                 warm: tuple[float, float | None] | None, disc: Discretisation | None = None,
                 aim: float = TIME_AIM_FRACTION) -> Solution:
    """One grid level of :func:`solve`: the multiplier search and the rollout (no error estimate).

    ``aim``: the share of the trip-time tolerance the search aims at (:func:`_search`; 1 for the banded levels below
    the result, whose fuels enter the error estimate moved to the target trip time).
    ``warm``: ``(mu0, dT/dmu)`` to start the search from (the coarse level's), or None. ``disc``: the
    discretisation to solve (a banded pass's), instead of ``grid``'s whole lattice.
    """
    t_start = time.perf_counter()
    ck = checkpoint
    banded = disc is not None and disc.band is not None
    if disc is None:
        disc = discretise(scenario, grid, settings.ratio_mode)
    K = disc.n_stages
    mu0, slope = 0.0, None
    if ck is not None and ck.progress.get("warm_start"):
        mu0, slope = ck.progress["warm_start"]["mu0"], ck.progress["warm_start"]["slope"]
    elif disc.ratio_mode == "state" and settings.warm_start and not banded:
        # The free-ratio problem on the same grid is a cheap relaxation with nearly the same multiplier
        # (measured: a much closer start than the coarse level's state solve, whose ratio grid is coarser;
        # each state pass costs ~1 min on the rural route): start there, and start it from ``warm``.
        pre = _solve_level(scenario, grid, dataclasses.replace(settings, ratio_mode="free"), progress, None, warm)
        mu0, slope = pre.mu, _slope_from(pre.iterations, scenario.driving_time_s)
        del pre
        if ck is not None:
            ck.set_warm_start(mu0, slope)
    elif warm is not None:
        mu0, slope = warm
        if ck is not None:
            ck.set_warm_start(mu0, slope)
    need = memory_estimate_bytes(disc, settings)
    avail = _available_memory_bytes()
    if avail is not None and need > avail:
        raise InputError(f"grid {grid.name}: the solve needs about {need / 2 ** 30:.1f} GiB "
                         f"(value functions {disc.value_shape}) but {avail / 2 ** 30:.1f} GiB are available; "
                         f"use a coarser grid")
    # One buffer: only the accepted iterate's value functions are kept (each pass overwrites them).
    V = np.empty(disc.value_shape)
    # the search meets the driving time (trip time less the dwell at stops); the iterations record it
    target = scenario.driving_time_s
    tol = settings.time_tolerance * scenario.trip_time_s
    stats = BackwardStats()
    iterations = []
    bars = progress_bar if progress else None
    # no total: the search usually needs a few of its max_multiplier_iterations passes
    outer = bars(total=None, desc=f"{scenario.name} [{grid.name}] time multiplier", unit="pass") if bars else None
    # Stage tables do not depend on mu: keep them across passes when they fit the cache budget.
    tables = [None] * K if table_bytes(disc) * K <= settings.table_cache_bytes else None

    latest: list[_Eval] = []        # the last iterate evaluated: V holds its values

    def f(mu) -> _Eval:
        e = _evaluate(mu)
        latest[:] = [e]
        return e

    def _evaluate(mu) -> _Eval:
        if len(iterations) >= settings.max_multiplier_iterations:
            raise SolveFailedError(f"{scenario.name}: time multiplier search did not meet the trip time within "
                             f"{settings.time_tolerance:.2%} in {settings.max_multiplier_iterations} backward passes; "
                             f"refine the grid's speed step or raise time_tolerance")
        n = len(iterations)
        if ck is not None and n < len(ck.progress["iterations"]):
            # replay a pass the interrupted solve finished: the search is deterministic
            rec = ck.progress["iterations"][n]
            if rec["mu"] != mu:
                raise InputError(f"{ck.path}: checkpoint does not match this solve (multiplier {mu!r} vs "
                                 f"{rec['mu']!r}); start over with --overwrite")
            iterations.append(rec)
            if outer is not None:
                outer.update(1)
            return _Eval(mu, rec["trip_time_s"] - target, None, rec["value_g"] * 1e-3)
        start = ck.resumable_stage(n, mu) if ck is not None else None
        if start is not None:
            ck.load_values(V, start)
        elif ck is not None:
            ck.begin_pass(n, mu)
        bar = bars(total=K, initial=K - (start if start is not None else K), desc=f"backward pass {n + 1} mu={mu:.3e}",
                   leave=False, unit="stage") if bars else None
        try:
            _, st = backward_pass(disc, mu, settings.terminal_penalty_kg, out=V, progress=bar, tables=tables,
                                  on_stage=ck.stage_done if ck is not None else None, start_stage=start)
        finally:
            if bar is not None:
                bar.close()
        stats.evaluations += st.evaluations
        stats.table_seconds += st.table_seconds
        stats.backup_seconds += st.backup_seconds
        start_vals = V[0, :, 0, disc.soc_index0]
        if not np.isfinite(start_vals).any():
            raise _infeasible(disc, scenario)
        path, done = rollout_path_arrays(disc, V, np.full(K, mu))
        if done < K:
            raise _infeasible(disc, scenario)
        t = float(np.sum(path["dt"]))
        e = _Eval(mu, t - target, path, float(start_vals.min()))
        record = {"mu": mu, "trip_time_s": t, "fuel_g": _fuel_kg(disc, path) * 1e3, "value_g": e.value_kg * 1e3}
        iterations.append(record)
        if ck is not None:
            ck.end_pass(record)
        if outer is not None:
            outer.update(1)
            outer.set_postfix(mu=f"{mu:.3e}", T=f"{t:.2f}/{target:.2f}s")
        return e

    try:
        result = _search(f, tol, target, scenario, mu0, slope,
                         scenario.parameters.primary_source.idle_fuel_rate_kg_per_s, aim=aim,
                         describe=lambda path: _binding_summary(disc, path) if path is not None else None)
        jump = None
        if not isinstance(result, _Eval):
            # T jumps across the whole tolerance band (two rolled-out profile shapes): the faster side arrives early,
            # and F*(T) does not increase with T, so its fuel still bounds the target's optimum from above (the
            # error estimate moves it to the target with dF/dT = -mu); evaluated again unless it was the last pass
            slow, fast = result
            jump = [target + slow.gap_s + scenario.dwell_time_s, target + fast.gap_s + scenario.dwell_time_s]
            result = fast if latest and latest[0] is fast else f(fast.mu)
        stage_mu = np.full(K, result.mu)
        values, path = V, result.path
        if path is None:
            # the accepted pass was finished before an interruption: its values are in the checkpoint
            ck.load_values(V, 0)
            path, _ = rollout_path_arrays(disc, V, stage_mu)
        # V holds the last pass's values, and the accepted iterate is always the last one evaluated
    finally:
        if outer is not None:
            outer.close()
    traj = trajectory_from_path(disc, path, scenario)
    soc_err = float(traj.soc[-1]) - float(traj.soc[0])
    if abs(soc_err) > settings.soc_tolerance:
        raise SolveFailedError(f"{scenario.name}: final SoC {float(traj.soc[-1]):.5f} misses SoC(0) = {float(traj.soc[0]):.5f} "
                         f"by {soc_err:+.2e} (allowed {settings.soc_tolerance:g}); refine the grid's soc_step or "
                         f"battery_current_points")
    wall = time.perf_counter() - t_start
    summ = summarise(traj, scenario.trip_time_s, scenario.parameters.primary_source.fuel_density_kg_per_L)
    summ.update(mu_kg_per_s=float(stage_mu[0]), ratio_mode=disc.ratio_mode, transmission=scenario.transmission,
                grid=grid.name, backward_passes=len(iterations), evaluations=stats.evaluations, wall_time_s=wall)
    if jump is not None:
        summ["trip_time_jump_s"] = jump
    traj.attrs.update({"scenario": scenario.name, "ratio_mode": disc.ratio_mode, "mu_kg_per_s": float(stage_mu[0])})
    return Solution(scenario, grid, settings, disc, float(stage_mu[0]), stage_mu, values, traj, summ,
                    iterations, stats, wall)


def _infeasible(disc: Discretisation, scenario: Scenario) -> Exception:
    """The error of a pass that found no feasible path: the mission's diagnosis, or the band's."""
    if disc.band is None:
        return diagnose_infeasibility(disc, scenario)
    return BandInfeasible(f"{scenario.name}: the banded pass ({disc.n_speed_window} speed x {disc.n_ratio_window} "
                          f"ratio nodes per boundary) found no feasible path inside its band although the level "
                          f"before it did; use a wider band (grid band_half_width_steps, band_ratio_half_width_steps) "
                          f"or band_levels = 0")


class BandInfeasible(SolveFailedError):
    """A banded pass found no feasible path inside its band (:mod:`dp_hev.dp.refinement` widens it)."""


def _binding_summary(disc: Discretisation, path: dict) -> str:
    """Which limits bind along a (fastest) rolled-out profile, as shares of the route's distance."""
    c = disc.constants
    v = path["v"]
    v0, v1 = v[:-1], v[1:]
    at_limit = np.maximum(v0, v1) >= 0.99 * disc.speed_limit_m_per_s
    a = (v1 ** 2 - v0 ** 2) / (2 * disc.stage_length_m)
    use = np.zeros_like(a)
    for vv in (v0, v1):
        fv = a + (c.rolling_N + c.drag_N_s2_per_m2 * vv ** 2) / c.mass_kg + c.gravity_m_per_s2 * disc.sin_grade
        use = np.maximum(use, np.abs(fv) / c.accel_long_max + vv ** 2 * disc.curvature_per_m / c.accel_lat_max)
    on_diamond = (use >= 0.9) & ~at_limit
    text = (f"speed limit binds over {at_limit.mean():.0%} of the route, the acceleration diamond over "
            f"{on_diamond.mean():.0%}, the motor and power limits elsewhere")
    if disc.stop_edges.size:
        text += f"; {disc.stop_edges.size} intermediate stops at v_min"
    k = int(np.argmax(disc.curvature_per_m))
    if disc.curvature_per_m[k] > 0.01:
        # the tightest curve caps the speed at sqrt(ay_max / Theta) even without longitudinal acceleration
        text += (f"; the tightest curve (radius {1 / disc.curvature_per_m[k]:.0f} m at {disc.edges_m[k]:.0f} m) "
                 f"allows at most {np.sqrt(c.accel_lat_max / disc.curvature_per_m[k]) * 3.6:.0f} km/h")
    steep = np.abs(disc.sin_grade) > 0.08
    if steep.any():
        k = int(np.argmax(np.abs(disc.sin_grade)))
        text += (f"; grades above 8 % over {disc.stage_length_m[steep].sum():.0f} m (steepest {disc.sin_grade[k]:+.1%} at "
                 f"{disc.edges_m[k]:.0f}-{disc.edges_m[k + 1]:.0f} m)")
    return text


def memory_estimate_bytes(disc: Discretisation, settings: SolverSettings) -> int:
    """Memory a solve needs: the value functions, the stage-table cache (or one table), and slack."""
    values = int(np.prod(disc.value_shape)) * 8
    tb = table_bytes(disc)
    tables = tb * disc.n_stages if tb * disc.n_stages <= settings.table_cache_bytes else tb
    return values + tables + (200 << 20)


def _available_memory_bytes() -> int | None:
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


def _fuel_kg(disc, path):
    """Fuel of a raw rollout path (the same stage fuel the kernels use)."""
    return float(sum(split_fuel(ib, lo, hi, d, disc.constants)[0]
                     for ib, lo, hi, d in zip(path["ib"], path["p_lo"], path["p_hi"], path["dt"])))


def _slope_from(iterations, target):
    """Secant slope dT/dmu (s per kg/s) from the two iterations closest to the target, or None."""
    pts = sorted(iterations, key=lambda it: abs(it["trip_time_s"] - target))[:2]
    if len(pts) < 2 or pts[0]["mu"] == pts[1]["mu"] or pts[0]["trip_time_s"] == pts[1]["trip_time_s"]:
        return None
    return (pts[0]["trip_time_s"] - pts[1]["trip_time_s"]) / (pts[0]["mu"] - pts[1]["mu"])


def _search(f, tol, target, scenario, mu0=0.0, slope=None, idle_rate=2.3e-4, describe=None, aim=TIME_AIM_FRACTION):
    """Find ``mu`` with ``|T(mu) - T| <= aim tol``; ``T(mu)`` is non-increasing.

    Secant steps from ``mu0`` (with ``slope`` dT/dmu, or a scale estimate ``-0.1 T / qf0``), widened
    until the target is bracketed, then Illinois false position. Where ``T`` jumps across the aim (the rolled-out
    profile switches between two shapes), the nearer side of the jump is accepted if it is within ``tol``
    (evaluated once more unless it was the last one evaluated, so that the accepted iterate is the last one
    evaluated). Returns that ``_Eval``, or the
    bracketing pair (slow, fast) when ``T`` jumps across the whole tolerance band.
    """
    aim = aim * tol
    what = "trip time" if scenario.dwell_time_s == 0 else "driving time (the trip time less the dwell at stops)"
    if slope is None or not slope < 0:
        slope = -0.1 * target / idle_rate
    last = f(mu0)
    if abs(last.gap_s) <= aim:
        return last
    slow = last if last.gap_s > 0 else None
    fast = last if last.gap_s < 0 else None
    widen = 1.2
    while slow is None or fast is None:
        mu = last.mu - widen * last.gap_s / slope
        if mu > 2.0:
            raise InfeasibleMissionError(
                f"{scenario.name}: mission infeasible: average speed {scenario.average_speed_m_per_s * 3.6:.1f} km/h "
                f"needs a {what} of {target:.1f} s but the fastest feasible profile takes {target + last.gap_s:.1f} s "
                f"(at most {scenario.length_m / (target + last.gap_s + scenario.dwell_time_s) * 3.6:.1f} km/h average; "
                f"{(describe(last.path) if describe else None) or 'speed limit, acceleration and motor limits bind'}); "
                f"lower the average speed")
        if mu < -0.05:
            raise InfeasibleMissionError(
                f"{scenario.name}: {what} {target:.1f} s is longer than the slowest feasible profile on this "
                f"grid ({target + last.gap_s:.1f} s); raise the average speed")
        e = f(mu)
        if abs(e.gap_s) <= aim:
            return e
        if e.gap_s != last.gap_s and e.mu != last.mu:
            new_slope = (e.gap_s - last.gap_s) / (e.mu - last.mu)
            slope = new_slope if new_slope < 0 else slope
        if (e.gap_s > 0) == (last.gap_s > 0):
            widen *= 2.0            # still on the same side: step further
        if e.gap_s > 0:
            slow = e
        else:
            fast = e
        last = e
    # Illinois false position on g(mu) = T(mu) - target, slow.g > 0 > fast.g
    ga, gb = slow.gap_s, fast.gap_s
    side = 0
    while True:
        a, b = slow.mu, fast.mu
        if abs(b - a) <= 1e-4 * max(abs(a), abs(b)) + 1e-10:
            near = min((slow, fast), key=lambda x: abs(x.gap_s))
            if abs(near.gap_s) <= tol:
                return near if near is last else f(near.mu)
            return slow, fast
        mu = b - gb * (b - a) / (gb - ga)
        if not (min(a, b) < mu < max(a, b)):
            mu = 0.5 * (a + b)
        e = last = f(mu)
        if abs(e.gap_s) <= aim:
            return e
        if e.gap_s > 0:
            slow, ga = e, e.gap_s
            if side == 1:
                gb *= 0.5
            side = 1
        else:
            fast, gb = e, e.gap_s
            if side == -1:
                ga *= 0.5
            side = -1
