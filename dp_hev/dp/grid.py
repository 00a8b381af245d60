"""DP discretisations as data: distance step, SoC, speed and ratio grids, split-control resolution.

A grid is a TOML file in ``grids/`` (``coarse``, ``default``, ``fine`` are shipped). Grid *values*
depend on the vehicle and mission (SoC window, minimum speed, speed limit, CVT range), so a
:class:`Grid` holds steps and counts, and :meth:`Grid.soc_nodes` etc. build the node arrays.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import FieldError
from ..base.records import check_range, read_toml, record_from_table
from ..base.resources import resolve_named_file
from .ratio_treatment import RATE_LIMIT_METHODS
from .stages import graded_edges

__all__ = ["Grid", "load_grid", "GRID_NAMES"]

GRID_NAMES = ("coarse", "default", "legacy", "fine")

#: Coarsest CVT ratio-state step of a refinement level: at a ratio rate of 1 /s and ~1 s per 20 m stage, a
#: step of 1 would leave the rate-limited ratio nearly frozen.
LEVEL_RATIO_STEP_MAX = 0.5

#: Refinement levels of a banded grid on graded stages: the last level has the grid's stages, the one before twice as
#: long ones, the levels before that four times (:meth:`Grid.level_stage_factor`). Two, so that the error estimate's
#: three levels (the last two and its guard) each refine the stages by two.
STAGE_COARSENING_LEVELS = 2



@dataclass(frozen=True)
class Grid:
    """Discretisation of the distance-domain DP (docs/model.md §3).

    Attributes
    ----------
    distance_step_m : float
        Stage length ``ds`` where the car cruises (the longest stage). With ``min_distance_step_m = 0`` the route
        is split into ``ceil(L/ds)`` equal stages.
    min_distance_step_m : float
        Graded stages (:meth:`stage_edges`): the stage length at every point where the speed is pinned to
        ``v_min`` (start, end, intermediate stops), growing by ``distance_step_growth`` per stage away from it
        up to ``distance_step_m``. 0 (the default): equal stages. Why: a stage is driven at one acceleration, so
        a long stage at standstill forces one acceleration over a whole launch or stop, an error that does not
        vanish with the speed step (docs/method.md).
    distance_step_growth : float
        Largest ratio of neighbouring stage lengths where the stages are graded.
    curve_speed_step_m_per_s : float
        Graded stages in curves: the largest change of the curve speed ``sqrt(ay_max / |Theta|)`` (capped at the
        highest speed limit) within one stage, m/s (:func:`dp_hev.dp.stages.curve_speed_size`); 0 (the default):
        curves do not shorten the stages. Why: a stage's one acceleration is held to the acceleration diamond at
        its tightest point, which over-constrains a long stage where the curve tightens or opens (docs/method.md).
    soc_step : float
        SoC node spacing; the initial SoC must fall on a node.
    speed_step_m_per_s : float
        Speed node spacing from ``v_min`` up to the highest speed limit.
    ratio_step : float
        CVT ratio node spacing for ``state`` mode (ratio as a DP state).
    ratio_search_step : float
        Ratio spacing of the per-stage search in ``free`` mode.
    battery_current_points : int
        Battery-current control values per transition in the backward pass (plus the pure-electric
        point of each transition).
    rollout_current_points : int
        Battery-current values per transition in the forward rollout (re-optimised controls).
    rollout_speed_subdivisions : int
        The rollout searches next speeds on a grid this many times finer than the speed nodes, with
        the value functions interpolated in speed (continuous speed state).
    band_levels : int
        Multi-level refinement (:mod:`dp_hev.dp.band`): 0 solves the whole lattice at once (the plain DP);
        ``L > 0`` first solves a global pass with the speed and ratio steps ``2**L`` times this grid's,
        then ``L`` banded passes, each halving the steps inside a band around the previous optimum, the
        last at this grid's steps.
    band_half_width_steps : float
        Half-width of a level's speed band, in steps of the level before it.
    band_ratio_half_width_steps : float
        Half-width of a level's CVT ratio band (``state`` mode), in ratio steps of the level's own lattice
        (see :meth:`level_grid`).
    band_max_widenings : int
        A level whose optimum presses against a band edge is solved again re-centred on its new optimum
        (a window that binds again also doubled), at most this many times.
    curvature_step_m : float
        The acceleration diamond is checked at points this far apart (at most) inside every stage, each with the
        largest curvature next to it, m; 0 (the default): at the stage's two ends with its largest curvature. Why:
        the tightest curvature of a 20 m stage held over all of it over-constrains every curve (measured on the
        rural route: the continuous optimum 0.7 % above its limit; docs/method.md).
    rate_limit_method : {"lattice", "repair"}
        How ``state`` mode meets the CVT ratio-rate limit: ``lattice``, the ratio a DP state on the
        ``ratio_step`` lattice; ``repair`` (banded grids only), the free-ratio relaxation, then the
        least-fuel rate-feasible ratio path along its optimum on the ``ratio_search_step`` lattice, the
        repair cost added to the error estimate (:mod:`dp_hev.dp.rate_repair`).
        The treatment as a whole: :mod:`dp_hev.dp.ratio_treatment`.
    """
    name: str
    distance_step_m: float
    soc_step: float
    speed_step_m_per_s: float
    ratio_step: float
    ratio_search_step: float
    battery_current_points: int
    rollout_current_points: int
    rollout_speed_subdivisions: int = 10
    band_levels: int = 0
    band_half_width_steps: float = 2.0
    band_ratio_half_width_steps: float = 2.0
    band_max_widenings: int = 3
    rate_limit_method: str = "lattice"
    min_distance_step_m: float = 0.0
    distance_step_growth: float = 1.5
    curve_speed_step_m_per_s: float = 0.0
    curvature_step_m: float = 0.0
    description: str = ""

    def __post_init__(self):
        check_range("distance_step_m", self.distance_step_m, 0.5, 200)
        if self.min_distance_step_m != 0.0:
            check_range("min_distance_step_m (0: equal stages)", self.min_distance_step_m, 0.01,
                        self.distance_step_m)
        check_range("distance_step_growth", self.distance_step_growth, 1.05, 4.0)
        if self.curvature_step_m != 0.0:
            check_range("curvature_step_m (0: the stage's largest curvature at its ends)", self.curvature_step_m,
                        0.01, self.distance_step_m)
        if self.curve_speed_step_m_per_s != 0.0:
            check_range("curve_speed_step_m_per_s (0: curves do not shorten stages)", self.curve_speed_step_m_per_s,
                        0.01, 10)
        check_range("soc_step", self.soc_step, 1e-5, 0.1)
        check_range("speed_step_m_per_s", self.speed_step_m_per_s, 0.001, 5)
        check_range("ratio_step", self.ratio_step, 0.01, 5)
        check_range("ratio_search_step", self.ratio_search_step, 0.001, 5)
        check_range("battery_current_points", self.battery_current_points, 2, 1000)
        check_range("rollout_current_points", self.rollout_current_points, 2, 100000)
        check_range("rollout_speed_subdivisions", self.rollout_speed_subdivisions, 1, 100)
        check_range("band_levels", self.band_levels, 0, 10)
        check_range("band_half_width_steps", self.band_half_width_steps, 0.5, 50)
        check_range("band_ratio_half_width_steps", self.band_ratio_half_width_steps, 0.5, 50)
        check_range("band_max_widenings", self.band_max_widenings, 0, 10)
        if self.rate_limit_method not in RATE_LIMIT_METHODS:
            raise FieldError(f"grid {self.name}: rate_limit_method", self.rate_limit_method,
                             " or ".join(repr(m) for m in RATE_LIMIT_METHODS))
        if self.rate_limit_method == "repair" and self.band_levels < 1:
            raise FieldError(f"grid {self.name}: rate_limit_method", self.rate_limit_method,
                             "'lattice' on a plain grid (band_levels = 0); 'repair' needs band_levels >= 1")
        if self.band_levels:
            # the global pass's steps must stay in range too
            f = 2 ** self.band_levels
            check_range(f"speed_step_m_per_s x 2**band_levels ({f})", self.speed_step_m_per_s * f, 0.001, 5)
            check_range(f"ratio_search_step x 2**band_levels ({f})", self.ratio_search_step * f, 0.001, 5)

    def level_grid(self, level: int, soc_factor: int | None = None) -> "Grid":
        """The unbanded grid of refinement level ``level`` (0 = the global pass, ``band_levels`` = this grid's
        steps): speed and ratio-search steps ``2**(band_levels - level)`` times this grid's, the SoC step
        ``soc_factor`` times (default the same power of two: every step halves from level to level, as in
        the two-grid error estimate), the ratio-state step the same but at most :data:`LEVEL_RATIO_STEP_MAX`
        (or this grid's, if larger: a coarser lattice would freeze the rate-limited ratio, ``|dN| <= rate dt``
        being below one step at speed), the rollout's speed subdivisions ``ceil(sub / 2**level)`` (at least 2)
        and, below the last two levels, a quarter of its current points; the backward pass's controls are
        this grid's at every level. On graded stages the stages are :meth:`level_stage_factor` times longer, so
        that the last levels (and the error estimate from them) refine the stage length with the other steps."""
        f = 2 ** (self.band_levels - level)
        ratio_step = min(self.ratio_step * f, max(self.ratio_step, LEVEL_RATIO_STEP_MAX))
        # the rollout's next-speed search keeps about the global pass's absolute resolution (dv_0 / sub): on
        # the fine lattices sub would search far finer than the value functions resolve
        sub = max(2, math.ceil(self.rollout_speed_subdivisions / 2 ** level))
        # levels below the last two only centre the next band: a 4x coarser current grid is enough there
        currents = (self.rollout_current_points if level >= self.band_levels - 1
                    else max(61, (self.rollout_current_points - 1) // 4 + 1))
        return dataclasses.replace(self.stages_scaled(self.level_stage_factor(level)), name=f"{self.name}-L{level}",
                                   speed_step_m_per_s=self.speed_step_m_per_s * f,
                                   ratio_search_step=self.ratio_search_step * f, ratio_step=ratio_step,
                                   rollout_speed_subdivisions=sub, rollout_current_points=currents,
                                   soc_step=self.soc_step * (f if soc_factor is None else soc_factor), band_levels=0,
                                   rate_limit_method="lattice")

    def level_stage_factor(self, level: int) -> int:
        """How much longer the stages of refinement level ``level`` are than this grid's (:meth:`stages_scaled`):
        ``2**(band_levels - level)``, at most ``2**STAGE_COARSENING_LEVELS``; 1 for equal stages (not
        :attr:`graded`), whose length every level keeps."""
        if not self.graded:
            return 1
        return 2 ** min(self.band_levels - level, STAGE_COARSENING_LEVELS)

    def stages_scaled(self, factor: float) -> "Grid":
        """This grid with the graded part of its stages times ``factor``: the first stage at standstill, the
        curvature points' spacing and the curve speed step. The cruise stage ``distance_step_m`` and the growth ratio
        are kept: in cruise the DP's error is set by the acceleration step ``v dv/ds`` between neighbouring speed
        nodes, which stage lengths refined with the speed step would hold constant (measured on the coarse grid's
        straight at the target trip time: 41.33, 41.06, 40.93 g with the speed step and every stage halved twice,
        differences 0.26 and 0.13 g, i.e. converging towards ~40.8 g, 0.6 g above the optimum). Equal stages (not :attr:`graded`) are returned unchanged."""
        if not self.graded or factor == 1:
            return self
        return dataclasses.replace(self, min_distance_step_m=min(self.min_distance_step_m * factor, self.distance_step_m),
                                   curvature_step_m=self.curvature_step_m * factor,
                                   curve_speed_step_m_per_s=self.curve_speed_step_m_per_s * factor)

    def deepened(self, levels: int = 1, name: str | None = None) -> "Grid":
        """This banded grid with ``levels`` more refinement levels: speed, SoC and ratio-search steps (and graded
        stages) divided by ``2**levels``, the global pass's steps unchanged (raises :class:`~dp_hev.errors.FieldError`
        off range)."""
        f = 2 ** levels
        return dataclasses.replace(self.stages_scaled(1.0 / f), name=name or f"{self.name}+{levels}",
                                   band_levels=self.band_levels + levels,
                                   speed_step_m_per_s=self.speed_step_m_per_s / f, soc_step=self.soc_step / f,
                                   ratio_search_step=self.ratio_search_step / f)

    def widened(self, name: str | None = None) -> "Grid":
        """This banded grid with its refinement windows twice as wide (``band_half_width_steps``) and twice as many
        widenings allowed (``band_max_widenings``), each within its range.

        Why: nested windows of a few steps each can hold a deep refinement away from a profile the mission needs
        (measured: ``rural-6.8km`` CVT at 65 km/h on ``default-x4``, seven levels of +-2.5 steps, found infeasible
        although the continuous optimum meets the trip time; with +-5 steps it solves, 246.197 +- 0.476 g).
        """
        return dataclasses.replace(self, name=name or f"{self.name}-wide",
                                   band_half_width_steps=min(2.0 * self.band_half_width_steps, 50.0),
                                   band_max_widenings=min(max(2 * self.band_max_widenings, 1), 10))

    def refined(self, factor: float, name: str | None = None, ratio_steps: bool = False) -> "Grid":
        """This grid with its speed and SoC steps (and, with ``ratio_steps``, the CVT ratio steps) divided
        by ``factor`` (``factor < 1`` coarsens).

        Graded stages (:attr:`graded`) are divided by ``factor`` too (:meth:`stages_scaled`): their length is
        part of the discretisation error at launches, stops and curves. Equal stages keep their length (the
        layout before graded stages, whose error estimate varied the other steps only). When refining, the
        battery-current controls grow in proportion. Raises :class:`~dp_hev.errors.FieldError` when a step
        leaves its range.
        """
        ratio = {"ratio_step": self.ratio_step / factor,
                 "ratio_search_step": self.ratio_search_step / factor} if ratio_steps else {}
        return dataclasses.replace(
            self.stages_scaled(1.0 / factor), name=name or f"{self.name}-x{factor:g}",
            speed_step_m_per_s=self.speed_step_m_per_s / factor, soc_step=self.soc_step / factor,
            battery_current_points=int(round((self.battery_current_points - 1) * max(factor, 1))) + 1, **ratio)

    @property
    def graded(self) -> bool:
        """Whether the stages are graded (:mod:`dp_hev.dp.stages`) rather than equal."""
        return self.min_distance_step_m > 0.0 or self.curve_speed_step_m_per_s > 0.0

    def stage_edges(self, length_m: float, pinned_m=(), breaks_m=(), curve_size=None) -> np.ndarray:
        """Stage boundaries ``s_k``, shape (K+1,): :func:`dp_hev.dp.stages.graded_edges` with this grid's stage
        keys (equal stages of about ``distance_step_m`` unless :attr:`graded`).

        ``pinned_m``: the intermediate stops (standstill points), m; ``breaks_m``: other points that must be
        boundaries (speed-limit changes), m; ``curve_size``: ``(s_m, h_m)``, the curve term of the size function
        (:func:`dp_hev.dp.stages.curve_speed_size`), or None. All three are ignored on equal stages.
        """
        if not self.graded:
            return graded_edges(length_m, self.distance_step_m, 0.0, self.distance_step_growth)
        s_h = (None, None) if curve_size is None else curve_size
        return graded_edges(length_m, self.distance_step_m, self.min_distance_step_m, self.distance_step_growth,
                            pinned_m, breaks_m, *s_h)

    def soc_nodes(self, soc_min: float, soc_max: float, soc_initial: float) -> np.ndarray:
        """SoC nodes spanning ``[soc_min, soc_max]`` with ``soc_initial`` on a node.

        Raises
        ------
        InputError
            If the window is not a whole number of steps or the initial SoC is not on a node.
        """
        n = (soc_max - soc_min) / self.soc_step
        j = (soc_initial - soc_min) / self.soc_step
        if abs(n - round(n)) > 1e-6 or abs(j - round(j)) > 1e-6:
            raise FieldError(f"grid {self.name}: soc_step", self.soc_step,
                             f"a divisor of the SoC window [{soc_min:g}, {soc_max:g}] with SoC(0) = {soc_initial:g} on a node")
        return soc_min + self.soc_step * np.arange(int(round(n)) + 1)

    def speed_nodes(self, v_min: float, v_max: float) -> np.ndarray:
        """Speed nodes ``v_min + j*step`` up to ``v_max`` (inclusive within 1e-9)."""
        n = int(math.floor((v_max - v_min) / self.speed_step_m_per_s + 1e-9))
        return v_min + self.speed_step_m_per_s * np.arange(n + 1)

    def ratio_nodes(self, lo: float, hi: float, step: float | None = None) -> np.ndarray:
        """Ratio nodes from ``lo`` to ``hi`` (both included) at about ``step`` spacing."""
        step = self.ratio_step if step is None else step
        n = max(1, int(math.ceil((hi - lo) / step - 1e-9)))
        return np.linspace(lo, hi, n + 1)

    def to_dict(self) -> dict:
        import dataclasses
        return dataclasses.asdict(self)


def load_grid(name_or_path: str | Path = "default") -> Grid:
    """Load and validate a grid by shipped name or path."""
    path = resolve_named_file(name_or_path, "grids")
    d = read_toml(path, "grid")
    d.setdefault("name", path.stem)
    return record_from_table(Grid, d, str(path), defaults_ok=True)


def grid_from_dict(d: dict) -> Grid:
    return record_from_table(Grid, d, "grid", defaults_ok=True)
