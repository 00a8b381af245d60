"""The discretised problem: a scenario and a grid turned into the arrays the kernels consume.

Data flow: scenario + grid -> :class:`Discretisation` (stage geometry, node arrays, control grids)
-> stage tables (:mod:`dp_hev.dp.stage_tables`) -> backward pass (:mod:`dp_hev.dp.backward`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .band import Band
from .bellman import battery_nodes, control_link_powers
from ..errors import InputError
from .grid import Grid
from .stages import curve_speed_size
from ..model.parameters import KernelConstants
from ..mission.scenario import Scenario
# re-exported (their 0.3 home); the ratio treatment is decided in one place
from .ratio_treatment import RATIO_MODES, default_ratio_mode, ratio_treatment

__all__ = ["RATIO_MODES", "MODE_CODES", "Discretisation", "discretise", "default_ratio_mode", "stop_points", "limit_changes"]

MODE_CODES = {"fixed": 0, "free": 1, "state": 2}


@dataclass(frozen=True)
class Discretisation:
    """Everything the kernels need, as arrays (SI units).

    Attributes
    ----------
    edges_m : (K+1,) stage boundaries, m (not necessarily uniform: :meth:`dp_hev.dp.grid.Grid.stage_edges`);
        :attr:`stage_length_m` their differences.
    curvature_points_per_m : (K, P) |curvature| bounds at P equally spaced points of each stage
        (:meth:`dp_hev.mission.route.Route.curvature_profile`), where the acceleration diamond is checked;
        :attr:`curvature_per_m` (K,) their largest, the stage's largest |curvature|.
    speed_limit_m_per_s, sin_grade : (K,) per stage: lowest speed limit, mean grade.
    speeds_m_per_s : (n_v,) speed nodes, ``speeds[0] = v_min``.
    socs : (n_soc,) SoC nodes; ``soc_index0`` the node of SoC(0).
    ratios : (n_r,) ratio-state nodes (``state``), or the single ratio (``fixed``), or ``[nan]`` (``free``).
    search_ratios : (n_search,) ratios searched per transition in ``free`` mode.
    ib_grid_A, pb_grid_W : (n_u,) backward-pass battery-current controls and their DC-link powers.
    ib_fine_A, pb_fine_W : (n_f,) rollout battery-current controls and their DC-link powers.
    rollout_speed_sub : the rollout searches next speeds on a grid this many times finer.
    stop_edges : (n_stops,) int, the stage boundaries where an intermediate stop holds the speed at ``v_min``;
        ``stop_dwell_s`` (n_stops,) the dwell there, s (stops nearer than half a stage share a boundary and
        add their dwell).
    band : :class:`~dp_hev.dp.band.Band` or None
        A banded pass keeps only a window of the speed (and ratio) nodes at each boundary; None: the whole
        lattice everywhere.
    """
    ratio_mode: str
    edges_m: np.ndarray
    curvature_points_per_m: np.ndarray
    speed_limit_m_per_s: np.ndarray
    sin_grade: np.ndarray
    speeds_m_per_s: np.ndarray
    socs: np.ndarray
    soc_index0: int
    ratios: np.ndarray
    search_ratios: np.ndarray
    ib_grid_A: np.ndarray
    pb_grid_W: np.ndarray
    ib_fine_A: np.ndarray
    pb_fine_W: np.ndarray
    constants: KernelConstants
    rollout_speed_sub: int = 10
    stop_edges: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    stop_dwell_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    band: Band | None = None

    @property
    def n_stages(self) -> int:
        return self.edges_m.size - 1

    @cached_property
    def curvature_per_m(self) -> np.ndarray:
        """(K,) the largest |curvature| over each stage, 1/m."""
        return self.curvature_points_per_m.max(axis=1)

    @cached_property
    def battery_nodes(self) -> np.ndarray:
        """(3, n_soc) the battery at each SoC node (voltage V, discharge and charge resistance ohm), what the
        backups read with a battery table (:func:`dp_hev.dp.bellman.battery_nodes`)."""
        return battery_nodes(self.socs, self.constants)

    @cached_property
    def stage_length_m(self) -> np.ndarray:
        """(K,) the length of every stage, m."""
        return np.diff(self.edges_m)

    @property
    def mode_code(self) -> int:
        return MODE_CODES[self.ratio_mode]

    @property
    def n_engine(self) -> int:
        """Engine states: 1 (always running, the paper's model) or 2 (start/stop: running, stopped)."""
        return 2 if self.constants.start_stop else 1

    @property
    def value_shape(self) -> tuple[int, int, int, int]:
        """Shape of the stored value functions ``(K+1, n_e * n_r, n_v, n_soc)``: with start/stop the
        second axis holds the engine-running block of ``n_r`` ratio nodes, then the engine-stopped one."""
        return (self.n_stages + 1, self.n_engine * self.n_ratio_window, self.n_speed_window, self.socs.size)

    @property
    def n_speed_window(self) -> int:
        """Speed nodes per boundary in the value functions (the band's window, or all of them)."""
        return self.speeds_m_per_s.size if self.band is None else self.band.speed_count

    @property
    def n_ratio_window(self) -> int:
        """Ratio nodes per boundary in the value functions (1 outside ``state`` mode)."""
        if self.ratio_mode != "state":
            return 1
        return self.ratios.size if self.band is None else self.band.ratio_count

    def speed_offsets(self) -> np.ndarray:
        """(K+1,) int64: global index of each boundary's first speed node (zeros without a band)."""
        return np.zeros(self.n_stages + 1, np.int64) if self.band is None else self.band.speed_offset

    def ratio_offsets(self) -> np.ndarray:
        """(K+1,) int64: global index of each boundary's first ratio node (zeros without a band)."""
        return np.zeros(self.n_stages + 1, np.int64) if self.band is None else self.band.ratio_offset

    def stage_speeds(self, k: int) -> np.ndarray:
        """Speed nodes kept at boundary ``k``, m/s."""
        if self.band is None:
            return self.speeds_m_per_s
        o = int(self.band.speed_offset[k])
        return self.speeds_m_per_s[o:o + self.band.speed_count]

    def stage_ratios(self, k: int) -> np.ndarray:
        """Ratio nodes kept at boundary ``k`` (``state`` mode; else the mode's ratio array)."""
        if self.band is None or self.ratio_mode != "state":
            return self.ratios
        o = int(self.band.ratio_offset[k])
        return self.ratios[o:o + self.band.ratio_count]

    @property
    def ratio_half_step(self) -> float:
        """Half the ratio lattice's spacing (the operating-ratio step of ``state`` mode; 0 with one node)."""
        nr = self.ratios.size
        return 0.5 * (self.ratios[nr - 1] - self.ratios[0]) / (nr - 1) if nr > 1 else 0.0

    @property
    def stop_mask(self) -> np.ndarray:
        """(K+1,) bool: the boundaries where the speed is held at ``v_min`` by an intermediate stop."""
        m = np.zeros(self.n_stages + 1, bool)
        m[self.stop_edges] = True
        return m

    @property
    def dwell_at_edge_s(self) -> np.ndarray:
        """(K+1,) the dwell at each stage boundary, s (0 where there is no stop)."""
        out = np.zeros(self.n_stages + 1)
        out[self.stop_edges] = self.stop_dwell_s
        return out

    @property
    def soc_step(self) -> float:
        return float(self.socs[1] - self.socs[0])


def discretise(scenario: Scenario, grid: Grid, ratio_mode: str | None = None) -> Discretisation:
    """Build the :class:`Discretisation` of ``scenario`` on ``grid``.

    Raises
    ------
    InputError
        Unknown ratio mode, a mode that does not fit the transmission, or a grid that does not fit
        the SoC window.
    """
    p = scenario.parameters
    mode = ratio_treatment(scenario.transmission, ratio_mode).mode
    pinned = stop_points(scenario, grid)
    edges = grid.stage_edges(scenario.length_m, [d for d, _ in pinned], limit_changes(scenario),
                             _curve_size(scenario, grid))
    route = scenario.route
    # the diamond is checked at sub-stage points (each with the largest |curvature| next to it), so a long stage
    # is not held to its tightest curvature all along; curvature_step_m = 0: its largest at both ends
    n_sub = (1 if grid.curvature_step_m <= 0 else
             max(1, int(np.ceil(float(np.max(np.diff(edges))) / grid.curvature_step_m - 1e-9))))
    curv = route.curvature_profile(edges, n_sub)
    vlim = scenario.speed_limit.segment_min(edges)
    grade = route.segment_mean_sin_grade(edges)
    mi, b, tr = p.mission, p.battery, p.transmission
    speeds = grid.speed_nodes(mi.speed_min_m_per_s, scenario.speed_limit.max_m_per_s)
    if speeds.size < 3:
        raise InputError(f"grid {grid.name}: speed_step_m_per_s = {grid.speed_step_m_per_s:g} leaves "
                         f"{speeds.size} speed nodes below the speed limit; allowed a step giving >= 3")
    socs = grid.soc_nodes(b.soc_min, b.soc_max, mi.soc_initial)
    soc0 = int(round((mi.soc_initial - b.soc_min) / grid.soc_step))
    if mode == "fixed":
        ratios = np.array([tr.ft_ratio])
    elif mode == "free":
        ratios = np.array([np.nan])
    else:
        ratios = grid.ratio_nodes(tr.cvt_ratio_min, tr.cvt_ratio_max)
    search = grid.ratio_nodes(tr.cvt_ratio_min, tr.cvt_ratio_max, grid.ratio_search_step)
    c = p.kernel_constants(scenario.transmission)
    stop_edges, stop_dwell = _stop_edges(scenario, edges, grid, pinned)
    ib_grid = np.linspace(-b.charge_current_max_A, b.discharge_current_max_A, grid.battery_current_points)
    ib_fine = np.linspace(-b.charge_current_max_A, b.discharge_current_max_A, grid.rollout_current_points)
    return Discretisation(
        ratio_mode=mode, edges_m=edges, curvature_points_per_m=curv,
        speed_limit_m_per_s=vlim, sin_grade=grade, speeds_m_per_s=speeds, socs=socs, soc_index0=soc0,
        ratios=ratios, search_ratios=search, ib_grid_A=ib_grid, pb_grid_W=control_link_powers(ib_grid, c),
        ib_fine_A=ib_fine, pb_fine_W=control_link_powers(ib_fine, c), constants=c,
        rollout_speed_sub=grid.rollout_speed_subdivisions, stop_edges=stop_edges, stop_dwell_s=stop_dwell)


def limit_changes(scenario: Scenario) -> np.ndarray:
    """The distances inside the route where the legal speed limit changes, m (graded grids put boundaries
    there: a stage holds its lowest limit at both ends)."""
    sl = scenario.speed_limit
    x = np.unique(np.concatenate([np.asarray(sl.starts_m, float), np.asarray(sl.ends_m, float)]))
    x = x[(x > 0.0) & (x < scenario.length_m)]
    return x[np.abs(np.diff(sl.at(np.concatenate([x - 1e-6, x + 1e-6])).reshape(2, -1), axis=0)[0]) > 0]


def _curve_size(scenario: Scenario, grid: Grid):
    """``(s_m, h_m)``: the curve term of the stage-size function, or None (:mod:`dp_hev.dp.stages`)."""
    if grid.curve_speed_step_m_per_s <= 0.0:
        return None
    r = scenario.route
    return r.s_m, curve_speed_size(r.s_m, r.curvature_per_m, scenario.parameters.mission.accel_lat_max_m_per_s2,
                                   scenario.speed_limit.max_m_per_s, grid.curve_speed_step_m_per_s)


def stop_points(scenario: Scenario, grid: Grid) -> list[tuple[float, float]]:
    """The intermediate stops as ``(distance_m, dwell_s)`` boundaries of a graded grid (empty for equal stages).

    Stops closer than half a cruise stage (``distance_step_m / 2``) to the one before share its point and add
    their dwell (as on equal stages, where they share the nearest boundary): a car at ``v_min`` cannot usefully
    launch between them.

    Raises
    ------
    InputError
        A stop closer than half a cruise stage to the route's start or end.
    """
    if not grid.graded:
        return []
    half = 0.5 * grid.distance_step_m
    out: list[list[float]] = []
    for st in sorted(scenario.stops, key=lambda st: st.distance_m):
        if st.distance_m < half or st.distance_m > scenario.length_m - half:
            end = "start" if st.distance_m < half else "end"
            raise InputError(f"{scenario.name}: stop at {st.distance_m:.1f} m is within half a stage "
                             f"({half:g} m) of the route's {end}; allowed a stop at least {half:g} m inside the route")
        if out and st.distance_m - out[-1][0] < half:
            out[-1][1] += st.dwell_s
        else:
            out.append([st.distance_m, st.dwell_s])
    return [(d, w) for d, w in out]


def _stop_edges(scenario: Scenario, edges: np.ndarray, grid: Grid,
                pinned: list[tuple[float, float]]) -> tuple[np.ndarray, np.ndarray]:
    """The boundary index and dwell of every stop: on a graded grid the stops' own boundaries (``pinned``); on
    equal stages each stop on its nearest boundary, stops sharing one adding their dwell."""
    if grid.graded:
        ks = np.array([int(np.argmin(np.abs(edges - d))) for d, _ in pinned], np.int64)
        return ks, np.array([w for _, w in pinned], float)
    K = edges.size - 1
    found: dict[int, float] = {}
    for st in scenario.stops:
        k = int(np.argmin(np.abs(edges - st.distance_m)))
        if k == 0 or k == K:
            raise InputError(f"{scenario.name}: stop at {st.distance_m:.1f} m falls on the route's "
                             f"{'start' if k == 0 else 'end'} at this grid's stage length {edges[1] - edges[0]:g} m; "
                             f"allowed a stop at least one stage inside the route")
        found[k] = found.get(k, 0.0) + st.dwell_s
    ks = np.array(sorted(found), np.int64)
    return ks, np.array([found[k] for k in ks], float)
