"""The settings of one solve and its result type (:func:`dp_hev.dp.solver.solve`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import xarray as xr

from .backward import BackwardStats
from .discretisation import Discretisation
from .grid import Grid
from ..base.records import check_range
from ..mission.scenario import Scenario

__all__ = ["SolverSettings", "Solution"]


@dataclass(frozen=True)
class SolverSettings:
    """Settings of one solve.

    Attributes
    ----------
    ratio_mode : {"fixed", "free", "state"} or None (the transmission's default); with the scenario's transmission
        and the grid's ``rate_limit_method`` it is checked and decided in one place,
        :func:`dp_hev.dp.ratio_treatment.ratio_treatment`
    time_tolerance : relative trip-time tolerance of the multiplier search
    soc_tolerance : allowed ``|SoC(T) - SoC(0)|``
    terminal_penalty_kg : terminal SoC-deficit slope, kg per unit SoC
    max_multiplier_iterations : backward passes allowed in the multiplier search
    table_cache_bytes : stage tables are kept across backward passes when they fit in this many bytes
    warm_start : start the multiplier search from a cheaper solve of the same mission: in ``state`` mode
        the ``free``-ratio solve on the same grid (itself started from the coarse level), otherwise the
        error estimate's coarse level
    initial_multiplier_kg_per_s : the time multiplier (kg/s) the first multiplier search starts from, e.g. a
        neighbouring mission's (``dp-hev front`` solves its points in order of trip time, each from the last one's);
        None: the solver's own start (twice the idle fuel rate on a banded grid, 0 on a plain one). It only moves
        where the search starts; the result meets the same trip-time tolerance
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
    initial_multiplier_kg_per_s: float | None = None

    def __post_init__(self):
        check_range("time_tolerance", self.time_tolerance, 1e-6, 0.1)
        check_range("soc_tolerance", self.soc_tolerance, 1e-6, 0.1)
        check_range("terminal_penalty_kg", self.terminal_penalty_kg, 0.5, 1e4)
        check_range("max_multiplier_iterations", self.max_multiplier_iterations, 1, 200)
        if self.initial_multiplier_kg_per_s is not None:
            check_range("initial_multiplier_kg_per_s", self.initial_multiplier_kg_per_s, -0.05, 2.0)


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

