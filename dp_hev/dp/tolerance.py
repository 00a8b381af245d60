"""Solve to a tolerance: refine the grid until the discretisation-error estimate meets ``rtol`` x fuel."""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from .discretisation import discretise
from ..errors import FieldError, InfeasibleMissionError, SolveFailedError
from .grid import Grid
from .level import available_memory_bytes, memory_estimate_bytes
from .plain import solve_plain, with_estimate
from .refinement import finest_level_disc, solve_banded
from ..base.records import check_range
from ..mission.scenario import Scenario
from .settings import Solution, SolverSettings

__all__ = ["solve_to_tolerance", "ToleranceNotReached", "LEVEL_COST_FACTOR", "BANDED_LEVEL_COST_FACTOR"]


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
        available), the finest grid (a step would leave its allowed range), the feasibility (the next level finds
        the mission infeasible: one at the edge of what the car can do, resolved more finely; a banded level tries
        again with its windows widened first, :meth:`~dp_hev.dp.grid.Grid.widened`, and the levels after it keep
        them), or (``state`` mode by
        relaxation and repair) the repair cost, which is part of the estimate and does not shrink with the grid. The
        message names the limit and the estimate reached; ``.solution`` is the finest level solved.
    """
    check_range("rtol", rtol, 1e-6, 0.5)
    t_start = time.perf_counter()
    settings = dataclasses.replace(settings, error_estimate=True)
    banded = grid.band_levels > 0
    sol = (solve_banded if banded else solve_plain)(scenario, grid, settings, progress)
    levels = ([level_record(sol.coarse)] if sol.coarse is not None else []) + [level_record(sol)]
    factor, wide = 1, False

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
        if wide:
            nxt = nxt.widened()
        if banded:
            # a banded solve holds its windows, not the finest lattice (widened windows need up to 4x more)
            need = memory_estimate_bytes(finest_level_disc(scenario, nxt, settings.ratio_mode), settings)
        else:
            need = memory_estimate_bytes(discretise(scenario, nxt, settings.ratio_mode), settings)
        avail = available_memory_bytes()
        if avail is not None and need > avail:
            raise stop("memory", f"grid {nxt.name} needs about {need / 2 ** 30:.1f} GiB, "
                                 f"{avail / 2 ** 30:.1f} GiB are available") from None
        elapsed = time.perf_counter() - t_start
        predicted = levels[-1]["wall_time_s"] * (BANDED_LEVEL_COST_FACTOR if banded
                                                 else LEVEL_COST_FACTOR[sol.disc.ratio_mode])
        if elapsed + predicted > max_time_s:
            raise stop("time", f"grid {nxt.name} would take about {predicted:.0f} s more, "
                               f"{max(max_time_s - elapsed, 0.0):.0f} s of max_time_s = {max_time_s:g} s are left") from None
        try:
            if banded:
                nxt_sol = solve_banded(scenario, nxt, settings, progress)
            else:
                nxt_sol = with_estimate(scenario, nxt, settings, progress, None, sol, None, time.perf_counter())
        except InfeasibleMissionError as err:
            if not banded or wide:
                # a mission at the edge of what the car can do: the finer level resolves a bend or a limit more
                # closely, and the trip no longer fits; the levels before it stand, this one is the limit
                raise stop("feasibility", f"on grid {nxt.name} {err}") from None
            # a banded level's windows may hold it away from the profile the trip needs (nested windows of a
            # few steps each): the same level again with windows twice as wide (Grid.widened), and the levels after
            # it too, before the mission is called infeasible at this resolution
            wider = nxt.widened()
            need = memory_estimate_bytes(finest_level_disc(scenario, wider, settings.ratio_mode), settings)
            if avail is not None and need > avail:
                raise stop("feasibility", f"on grid {nxt.name} {err}; its windows widened would need about "
                                          f"{need / 2 ** 30:.1f} GiB, {avail / 2 ** 30:.1f} GiB are available") from None
            elapsed = time.perf_counter() - t_start
            if elapsed + 2.0 * predicted > max_time_s:       # (twice the windows: about twice the level's time)
                raise stop("time", f"grid {nxt.name} found the mission infeasible ({err}); its windows widened would "
                                   f"take about {2.0 * predicted:.0f} s more, {max(max_time_s - elapsed, 0.0):.0f} s "
                                   f"of max_time_s = {max_time_s:g} s are left") from None
            try:
                nxt_sol = solve_banded(scenario, wider, settings, progress)
            except InfeasibleMissionError as err_wide:
                raise stop("feasibility", f"on grid {wider.name} (the windows of {nxt.name} widened) "
                                          f"{err_wide}") from None
            wide = True
        sol = nxt_sol
        levels.append(level_record(sol))
    sol.summary.update(rtol=rtol, rtol_reached=True, refinement_levels=levels,
                       wall_time_s=time.perf_counter() - t_start)
    sol.wall_time_s = sol.summary["wall_time_s"]
    return sol


def level_record(sol: Solution) -> dict:
    s = sol.summary
    return {"grid": sol.grid.name, "speed_step_m_per_s": sol.grid.speed_step_m_per_s, "soc_step": sol.grid.soc_step,
            "fuel_g": s["fuel_g"], "fuel_error_estimate_g": s.get("fuel_error_estimate_g"),
            "wall_time_s": s["wall_time_s"], "backward_passes": s["backward_passes"]}
