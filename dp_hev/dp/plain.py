"""Plain (unbanded) grids: the grid's whole lattice, warm-started from and checked against its coarse level.

With ``settings.error_estimate`` (the default) the mission is first solved on the grid with every step doubled
(measured: 8-40 % of the fine solve's time, ``dp-hev bench``); its multiplier starts the fine search, and the two
fuels give ``fuel_error_estimate_g`` (:mod:`dp_hev.dp.error_estimate`). When that coarse level cannot be solved
(a grid too coarse for the mission) the fine solve goes on and the summary says why there is no estimate
(``error_estimate_note``).
"""

from __future__ import annotations

import dataclasses
import time

from .error_estimate import coarse_grid, two_grid_estimate, unavailable
from ..errors import FieldError, InfeasibleMissionError, InputError, SolveFailedError
from .grid import Grid
from .level import slope_from, solve_level
from ..mission.scenario import Scenario
from .settings import Solution, SolverSettings

__all__ = ["solve_plain", "with_estimate", "coarse_level"]


def solve_plain(scenario: Scenario, grid: Grid, settings: SolverSettings, progress: bool = False,
                checkpoint=None) -> Solution:
    """Solve on a plain grid: its coarse level (for the estimate and the warm start), then the grid itself."""
    t_start = time.perf_counter()
    coarse, note = None, "disabled (SolverSettings.error_estimate = False)"
    if settings.error_estimate:
        coarse, note = coarse_level(scenario, grid, settings, progress)
    return with_estimate(scenario, grid, settings, progress, checkpoint, coarse, note, t_start)


def with_estimate(scenario, grid, settings, progress, checkpoint, coarse, note, t_start) -> Solution:
    """Solve on ``grid`` warm-started from ``coarse`` (a Solution or None) and attach the estimate."""
    warm = None
    if coarse is not None and settings.warm_start:
        warm = (coarse.mu, slope_from(coarse.iterations, scenario.driving_time_s))
    sol = solve_level(scenario, grid, settings, progress, checkpoint, warm)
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


def coarse_level(scenario: Scenario, grid: Grid, settings: SolverSettings, progress: bool):
    """The error estimate's coarse level: ``(Solution, None)``, or ``(None, why not)``."""
    try:
        g2 = coarse_grid(grid)
    except FieldError as err:
        return None, f"no coarse level: {err}"
    try:
        return solve_level(scenario, g2, dataclasses.replace(settings, error_estimate=False),
                            progress, None, None), None
    except (InfeasibleMissionError, SolveFailedError, InputError) as err:
        return None, f"the coarse level ({g2.name}) could not be solved: {err}"
