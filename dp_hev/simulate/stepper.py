"""Stage-by-stage simulation of a mission through the exact model: the engine of episodes and the Gym env.

:class:`RouteStepper` walks a scenario's distance stages (the DP's stages on the grid), :class:`CycleStepper` a
drive cycle's time steps. Each :meth:`step` takes an :class:`~dp_hev.simulate.protocol.Action`, fills in
what it leaves open, projects what is infeasible onto the feasible set (counting it), and advances the
state with the stage's exact fuel (:func:`dp_hev.model.powertrain.split_fuel`, the DP's stage cost).

Feasible set of a route stage (the DP's, docs/model.md §2-3): next speed in ``[v_min, limit]`` (exactly ``v_min``
at a stop and at the end), the acceleration diamond with the stage's curvature, the motor's current and
voltage limits at the operating ratio, a CVT ratio in its range and within the rate limit of the previous
stage's, a battery current within the C-rates that the DC link can take, ``0 <= Pg <= Pg_max`` and the SoC
window. Projection: the nearest feasible value (speed on a 0.05 m/s grid, ratio clipped, battery current on
the grid's rollout current grid plus the pure-electric point).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..dp.discretisation import discretise
from ..dp.grid import Grid
from ..dp.stage_tables import (ACCEL_DIAMOND, SPEED_LIMIT, ev_current, free_transition, kinematic_table, transition,
                               transition_codes)
from ..mission.scenario import Scenario
from ..model.powertrain import (battery_current, battery_voc_rb, dc_power_interval, dc_power_interval_codes,
                               dcdc_low_side_power, split_fuel,
                               split_fuel_currents)
from .protocol import Action, Mission, Observation, Preview, Projections

__all__ = ["StageDemandPoint", "StageModel", "RouteStepper", "CycleStepper", "SPEED_SEARCH_STEP_M_PER_S",
           "REFERENCE_SPEED_TOL_M_PER_S"]

#: Resolution of the next-speed projection, m/s.
SPEED_SEARCH_STEP_M_PER_S = 0.05
#: Resolution of the viable-speed table (the fastest speed at each boundary from which the rest of the route can
#: still be driven), m/s.
VIABLE_SPEED_STEP_M_PER_S = 0.1


def viable_speeds(disc, v_min: float, stop: np.ndarray) -> np.ndarray:
    """(K+1,) the fastest speed at each stage boundary from which the route can still be driven to its end:
    backward over the stages, on a :data:`VIABLE_SPEED_STEP_M_PER_S` grid, with the speed limits, the
    acceleration diamond and the stops (braking is always available to the mechanical brake, so only the
    kinematics bound it). A speed-planning controller's next speed is projected below it: otherwise a car
    too fast before a tight bend or a stop would have no feasible stage left."""
    top = float(np.max(disc.speed_limit_m_per_s))
    grid = np.arange(v_min, top + 1e-9, VIABLE_SPEED_STEP_M_PER_S)
    K = disc.n_stages
    out = np.empty(K + 1)
    out[K] = v_min
    c = disc.constants
    for k in range(K - 1, -1, -1):
        v1 = grid[grid <= out[k + 1] + 1e-9]
        code = kinematic_table(grid, v1, float(disc.stage_length_m[k]), disc.curvature_points_per_m[k],
                               float(disc.speed_limit_m_per_s[k]), float(disc.sin_grade[k]), c)
        ok = ((code != SPEED_LIMIT) & (code != ACCEL_DIAMOND)).any(axis=1)
        out[k] = grid[ok].max() if ok.any() else v_min
        if stop[k]:
            out[k] = v_min
    return out


@dataclass(frozen=True)
class StageDemandPoint:
    """One stage's demand: DC-link power interval (W), stage time (s), wheel power (W), operating ratio,
    and whether the motor can meet it (``feasible``; the powers are NaN otherwise)."""
    p_lo: float
    p_hi: float
    dt: float
    pw: float
    ratio: float
    feasible: bool


class StageModel:
    """The exact model of a mission's stages, for controllers (ECMS, MPC, rules) to plan with.

    Attributes
    ----------
    currents : ndarray (n,)
        Candidate battery currents (A): the grid's rollout current grid.
    constants : dp_hev.model.parameters.KernelConstants
    ratio_range : (float, float)
        The ratios the transmission allows (an FT: its ratio twice).
    v_min_m_per_s : float or None
        A route's lowest speed a controller may set (a cycle: None, its speed is prescribed).
    """

    def __init__(self, stepper):
        self._s = stepper
        self.constants = stepper.c
        self.currents = stepper.currents
        self.ratio_range = tuple(stepper.ratio_range)
        self.v_min_m_per_s = getattr(stepper, "v_min", None)

    def demand(self, obs: Observation, next_speed_m_per_s: float | None = None,
               ratio: float | None = None) -> StageDemandPoint:
        """The demand of the observed stage at ``next_speed`` (default: the reference) and ``ratio``."""
        return self._s.stage_demand(obs.stage, obs.speed_m_per_s, next_speed_m_per_s, ratio)

    def demand_at(self, stage: int, v0: float, v1: float, ratio: float | None = None) -> StageDemandPoint:
        """The demand of any stage from ``v0`` to ``v1`` (on cycles the trace's speeds are used)."""
        return self._s.stage_demand(stage, v0, v1, ratio)

    def feasible_ratios(self, obs: Observation, ratios, next_speed_m_per_s: float | None = None) -> np.ndarray:
        """Whether the motor can meet the observed stage's demand at each ratio of ``ratios`` (n,): the ``feasible``
        of :meth:`demand` at each, in one compiled call (bool (n,); the rate limit is not applied)."""
        return self._s.feasible_ratios(obs.stage, obs.speed_m_per_s, next_speed_m_per_s,
                                       np.atleast_1d(np.asarray(ratios, float)))

    def fuel_kg(self, ib, d: StageDemandPoint, soc: float | None = None) -> np.ndarray:
        """Exact fuel (kg) of the stage for each battery current ``ib`` (A) with the battery at ``soc`` (default: the
        mission's SoC now; it matters only with a battery table, docs/model.md §9); ``inf`` where infeasible."""
        ib = np.atleast_1d(np.asarray(ib, float))
        if not d.feasible:
            return np.full(ib.shape, np.inf)
        soc = self._s.soc_now if soc is None else float(soc)
        fuel, _, ok = split_fuel_currents(ib.ravel(), soc, d.p_lo, d.p_hi, d.dt, self.constants)
        return np.where(ok, fuel, np.inf).reshape(ib.shape)

    def charge_value_kg(self, ib, d: StageDemandPoint, soc: float | None = None) -> np.ndarray:
        """The battery's chemical energy ``Voc ib dt`` in kg of fuel at the engine's conversion (ECMS's term
        before its equivalence factor), ``Voc`` at ``soc`` (default: the mission's SoC now)."""
        c = self.constants
        voc = battery_voc_rb(1.0, self._s.soc_now if soc is None else float(soc), c)[0]
        return voc * np.asarray(ib, float) * d.dt / c.fuel_J_per_kg_eff

    def soc_after(self, soc: float, ib, d: StageDemandPoint):
        """SoC at the stage's end for battery current(s) ``ib``."""
        return soc - np.asarray(ib, float) * d.dt / self.constants.capacity_C


class _Stepper:
    """What both steppers share: SoC, the battery-current projection, bookkeeping."""

    def _init_common(self, params, transmission, grid: Grid):
        if params.primary_source.start_stop:
            # the Action has no engine command yet: the simulator would burn idle fuel the DP baseline does not
            raise InputError(f"parameter set {params.name!r}: the closed-loop simulator runs the engine always "
                             f"(no engine on/off in the Action yet); allowed a set with primary_source.start_stop = false")
        b = params.battery
        self.params, self.transmission = params, transmission
        self.c = params.kernel_constants(transmission)
        self.soc0, self.soc_min, self.soc_max = params.mission.soc_initial, b.soc_min, b.soc_max
        self.currents = np.linspace(-b.charge_current_max_A, b.discharge_current_max_A, grid.rollout_current_points)

    @property
    def done(self) -> bool:
        return self.k >= self.K

    @property
    def soc_now(self) -> float:
        """The SoC at the start of the current stage."""
        return float(self.soc[min(self.k, self.K)])

    def _reset_common(self, names) -> None:
        self.k = 0
        self.soc = np.zeros(self.K + 1)
        self.soc[0] = self.soc0
        self.path = {n: np.full(self.K, np.nan) for n in names}
        self.projections = Projections()

    def _split(self, act: Action, d: StageDemandPoint, soc: float) -> tuple[float, float, bool]:
        """(battery current, fuel, projected) of the requested split on demand ``d``."""
        c = self.c
        if act.battery_current_A is not None:
            ib = float(act.battery_current_A)
        else:
            pb = d.p_lo - c.eta_r * float(act.generator_power_W)
            ib = battery_current(dcdc_low_side_power(pb, c), soc, c)
            if not math.isfinite(ib):
                ib = c.ib_max_A + 1.0           # beyond the battery: projected below
        fuel, _, ok = split_fuel(ib, soc, d.p_lo, d.p_hi, d.dt, c)
        s1 = soc - ib * d.dt / c.capacity_C
        if ok and self.soc_min - 1e-12 <= s1 <= self.soc_max + 1e-12:
            return ib, fuel, False
        cand = self._feasible_currents(d, soc)
        if cand.size == 0:
            return math.nan, math.inf, True
        j = int(np.argmin(np.abs(cand - ib)))
        return float(cand[j]), split_fuel(float(cand[j]), soc, d.p_lo, d.p_hi, d.dt, c)[0], True

    def _feasible_currents(self, d: StageDemandPoint, soc: float) -> np.ndarray:
        if not d.feasible:
            return np.zeros(0)
        c = self.c
        cand = np.append(self.currents, ev_current(d.p_lo, soc, c))
        _, _, ok = split_fuel_currents(cand, soc, d.p_lo, d.p_hi, d.dt, c)
        s1 = soc - cand * d.dt / c.capacity_C
        ok &= (s1 >= self.soc_min - 1e-12) & (s1 <= self.soc_max + 1e-12)
        return cand[ok]


#: how far above the reference speed a requested speed is still taken as the reference (m/s): a float32 action
#: mapped onto the speed range (the Gymnasium environment's) rounds by about 1e-6 m/s
REFERENCE_SPEED_TOL_M_PER_S = 1e-5


class RouteStepper(_Stepper):
    """A scenario's distance stages on ``grid`` (its distance step), stage by stage.

    Parameters
    ----------
    scenario : Scenario
    grid : Grid
    reference_speed_m_per_s : (K+1,) array
        The speed a controller's ``next_speed = None`` follows (the DP baseline's profile).
    preview_stages : int
        Stages of road ahead in each observation.
    """

    kind = "route"

    def __init__(self, scenario: Scenario, grid: Grid, reference_speed_m_per_s, preview_stages: int = 50):
        self.scenario, self.grid = scenario, grid
        p = scenario.parameters
        self._init_common(p, scenario.transmission, grid)
        self.disc = discretise(scenario, grid, "fixed" if scenario.transmission == "ft" else "free")
        d = self.disc
        self.K = d.n_stages
        self.v_ref = np.asarray(reference_speed_m_per_s, float)
        if self.v_ref.shape != (self.K + 1,):
            raise ValueError(f"reference speed has {self.v_ref.size} values; the mission has {self.K + 1} stage "
                             f"boundaries")
        self.v_min = p.mission.speed_min_m_per_s
        self.stop = d.stop_mask.copy()
        self.stop[-1] = True
        self.dwell = np.zeros(self.K + 1)
        self.dwell[d.stop_edges] = d.stop_dwell_s
        self.preview_stages = preview_stages
        self._v_viable = None
        tr = p.transmission
        self.ratio_range = (tr.ft_ratio, tr.ft_ratio) if scenario.transmission == "ft" else \
            (tr.cvt_ratio_min, tr.cvt_ratio_max)
        self.trip_time_s = scenario.trip_time_s
        self.length_m = scenario.length_m
        self.reset()

    @property
    def v_viable(self) -> np.ndarray:
        """The viable-speed table (:func:`viable_speeds`), computed when a controller first sets a speed (the
        reference, a feasible DP profile, is never clipped by it: the table is conservative by up to a step)."""
        if self._v_viable is None:
            self._v_viable = viable_speeds(self.disc, self.v_min, self.stop)
        return self._v_viable

    def mission(self, name: str) -> Mission:
        return Mission(name, "route", self.transmission, self.K, self.length_m, self.trip_time_s, self.soc0,
                       self.soc_min, self.soc_max, self.v_ref.copy(), self.params, StageModel(self))

    def reset(self) -> None:
        self._reset_common(("ib", "ratio_op", "p_lo", "p_hi", "dt", "pw", "fuel"))
        self.v = np.zeros(self.K + 1)
        self.v[0] = self.v_min
        self.time = 0.0

    def observation(self) -> Observation:
        d, k = self.disc, self.k
        H = min(self.preview_stages, self.K - k)
        sl = slice(k, k + H)
        prev = Preview(d.edges_m[sl].copy(), d.speed_limit_m_per_s[sl].copy(), d.curvature_per_m[sl].copy(),
                       d.sin_grade[sl].copy(), self.v_ref[k + 1:k + 1 + H].copy(), self.stop[k + 1:k + 1 + H].copy(),
                       np.full(H, np.nan))
        ratio = self.path["ratio_op"][k - 1] if k > 0 else self.ratio_range[0]
        return Observation(k, self.K, float(d.edges_m[k]), float(self.v[k]), float(self.soc[k]), self.time,
                           self.trip_time_s - self.time, float(ratio), prev)

    def _ratio_window(self, k: int, dt: float) -> tuple[float, float]:
        lo, hi = self.ratio_range
        if k == 0 or self.transmission == "ft":
            return lo, hi
        prev, dt_prev = self.path["ratio_op"][k - 1], self.path["dt"][k - 1]
        step = self.c.ratio_rate_max_per_s * 0.5 * (dt_prev + dt)
        return max(lo, prev - step), min(hi, prev + step)

    def stage_demand(self, k: int, v0: float, v1: float | None = None, ratio: float | None = None) -> StageDemandPoint:
        d, c = self.disc, self.c
        v1 = float(self.v_ref[k + 1]) if v1 is None else float(v1)
        args = (float(v0), v1, float(d.stage_length_m[k]), d.curvature_points_per_m[k], float(d.speed_limit_m_per_s[k]),
                float(d.sin_grade[k]))
        if self.transmission == "ft":
            code, lo, hi, dt, pw = transition(*args, float(self.ratio_range[0]), c)
            return StageDemandPoint(lo, hi, dt, pw, float(self.ratio_range[0]), code == 0)
        if ratio is not None:
            code, lo, hi, dt, pw = transition(*args, float(ratio), c)
            return StageDemandPoint(lo, hi, dt, pw, float(ratio), code == 0)
        dt = 2.0 * args[2] / (args[0] + v1)
        rlo, rhi = self._ratio_window(k, dt) if k == self.k else self.ratio_range
        window = d.search_ratios[(d.search_ratios >= rlo - 1e-12) & (d.search_ratios <= rhi + 1e-12)]
        if window.size == 0:
            window = np.array([min(max(0.5 * (rlo + rhi), self.ratio_range[0]), self.ratio_range[1])])
        code, lo, hi, dt, pw, rat = free_transition(*args, window, c)
        return StageDemandPoint(lo, hi, dt, pw, float(rat), code == 0)

    def feasible_ratios(self, k: int, v0: float, v1: float | None, ratios: np.ndarray) -> np.ndarray:
        d = self.disc
        v1 = float(self.v_ref[k + 1]) if v1 is None else float(v1)
        return transition_codes(float(v0), v1, float(d.stage_length_m[k]), d.curvature_points_per_m[k],
                                float(d.speed_limit_m_per_s[k]), float(d.sin_grade[k]), ratios, self.c) == 0

    def _usable(self, k, v0, v1, ratio, soc) -> StageDemandPoint | None:
        dd = self.stage_demand(k, v0, v1, ratio)
        if not dd.feasible:
            return None
        if self.transmission == "cvt":
            rlo, rhi = self._ratio_window(k, dd.dt)
            if not rlo - 1e-9 <= dd.ratio <= rhi + 1e-9:
                return None
        return dd if self._feasible_currents(dd, soc).size else None

    def step(self, act: Action) -> float:
        """Advance one stage; returns the stage's fuel (kg)."""
        k, pr = self.k, self.projections
        v0, soc = float(self.v[k]), float(self.soc[k])
        d = self.disc
        want = float(self.v_ref[k + 1]) if act.next_speed_m_per_s is None else float(act.next_speed_m_per_s)
        if self.stop[k + 1] and want != self.v_min:
            if act.next_speed_m_per_s is not None:
                pr.stop += 1
            want = self.v_min
        elif (act.next_speed_m_per_s is not None and want > self.v_viable[k + 1]
              and want > self.v_ref[k + 1] + REFERENCE_SPEED_TOL_M_PER_S):
            # the table is conservative by up to its 0.05 m/s step; the reference speed itself (a feasible DP
            # profile) is viable by construction and never clipped: a replayed baseline on a fine grid, whose
            # speeds lie between the table's, drives exactly its own profile (to within the tolerance, which a
            # float32 action, e.g. the environment's, needs)
            pr.speed += 1                    # too fast to drive the rest of the route: the fastest viable speed
            want = float(self.v_viable[k + 1])
        ratio = act.ratio
        if ratio is not None and self.transmission == "cvt":
            dt_want = 2.0 * d.stage_length_m[k] / (v0 + max(want, 1e-9))
            rlo, rhi = self._ratio_window(k, dt_want)
            clipped = min(max(float(ratio), rlo), rhi)
            if clipped != float(ratio):
                pr.ratio += 1
            ratio = clipped
        elif self.transmission == "ft":
            ratio = None
        dd = self._usable(k, v0, want, ratio, soc)
        if dd is None and ratio is not None:       # the requested ratio cannot serve the stage: choose one
            dd = self._usable(k, v0, want, None, soc)
            if dd is not None:
                pr.ratio += 1
        if dd is None:
            limit = float(d.speed_limit_m_per_s[k])
            if self.stop[k + 1]:
                # cannot stop here (too fast to brake in one stage): the slowest reachable speed, counted
                cands = np.arange(self.v_min, limit + 1e-9, SPEED_SEARCH_STEP_M_PER_S)
            else:
                top = limit if act.next_speed_m_per_s is None else min(limit, float(self.v_viable[k + 1]))
                grid = np.arange(self.v_min, top + 1e-9, SPEED_SEARCH_STEP_M_PER_S)
                cands = grid[np.argsort(np.abs(grid - want), kind="stable")]
            for v1 in cands:
                dd = self._usable(k, v0, float(v1), None, soc)
                if dd is not None:
                    want = float(v1)
                    break
            else:
                lo_r, hi_r = self._ratio_window(k, 2 * d.stage_length_m[k] / (v0 + self.v_min))
                raise RuntimeError(f"no feasible speed, ratio and split remain at stage {k} ({d.edges_m[k]:.0f} m) "
                                   f"from {v0:.2f} m/s at SoC {soc:.4f} (ratio window {lo_r:.2f}-{hi_r:.2f}, limit "
                                   f"{d.speed_limit_m_per_s[k]:.2f} m/s, viable {self.v_viable[k + 1]:.2f} m/s)")
            if self.stop[k + 1]:
                pr.stop += 1
            else:
                pr.speed += 1
        ib, fuel, projected = self._split(act, dd, soc)
        pr.battery_current += int(projected)
        P = self.path
        P["ib"][k], P["ratio_op"][k], P["p_lo"][k], P["p_hi"][k] = ib, dd.ratio, dd.p_lo, dd.p_hi
        P["dt"][k], P["pw"][k], P["fuel"][k] = dd.dt, dd.pw, fuel
        self.v[k + 1] = want
        self.soc[k + 1] = soc - ib * dd.dt / self.c.capacity_C
        self.time += dd.dt + self.dwell[k + 1]
        self.k += 1
        return fuel + self.c.idle_fuel_kg_per_s * self.dwell[k + 1]

    def trajectory_input(self) -> dict:
        """The episode as :func:`dp_hev.evaluate` takes it (per-stage split and ratio on the stage boundaries)."""
        return {"distance": self.disc.edges_m, "speed": self.v.copy(), "battery_current": self.path["ib"].copy(),
                "ratio": self.path["ratio_op"].copy()}


class CycleStepper(_Stepper):
    """A drive cycle's time steps; the speed is the trace's, the split (and the CVT ratio) the controller's.

    Without a ratio action the CVT runs at the ratio needing the least DC-link power (the DP's ``free``
    cycle mode); a requested ratio is used where the motor can meet the step's demand with it.
    """

    kind = "cycle"

    def __init__(self, cycle, parameters, transmission: str, grid: Grid, preview_stages: int = 50):
        from ..dp.cycle_solver import cycle_demand
        self._init_common(parameters, transmission, grid)
        self.cycle, self.grid = cycle, grid
        tr = parameters.transmission
        self.search = grid.ratio_nodes(tr.cvt_ratio_min, tr.cvt_ratio_max, grid.ratio_search_step)
        self.d = cycle_demand(cycle, parameters, transmission, self.search)
        self.K = self.d.dt.size
        self.preview_stages = preview_stages
        self.trip_time_s = float(cycle.duration_s)
        self.dist = np.concatenate([[0.0], np.cumsum(self.d.ds)])
        self.length_m = float(self.dist[-1])
        self.ratio_range = (tr.ft_ratio, tr.ft_ratio) if transmission == "ft" else (tr.cvt_ratio_min, tr.cvt_ratio_max)
        self.reset()

    def mission(self, name: str) -> Mission:
        return Mission(name, "cycle", self.transmission, self.K, self.length_m, self.trip_time_s, self.soc0,
                       self.soc_min, self.soc_max, np.asarray(self.d.v, float).copy(), self.params, StageModel(self))

    def reset(self) -> None:
        self._reset_common(("ib", "ratio_op", "p_lo", "p_hi", "fuel"))

    def observation(self) -> Observation:
        k, d = self.k, self.d
        H = min(self.preview_stages, self.K - k)
        sl = slice(k, k + H)
        prev = Preview(self.dist[sl].copy(), np.full(H, np.inf), np.zeros(H), d.sin_grade[sl].copy(),
                       np.asarray(d.v[k + 1:k + 1 + H], float).copy(), np.zeros(H, bool), d.dt[sl].copy())
        t = float(self.cycle.time_s[k] - self.cycle.time_s[0])
        ratio = self.path["ratio_op"][k - 1] if k > 0 else float(d.ratio[0])
        return Observation(k, self.K, float(self.dist[k]), float(d.v[k]), float(self.soc[k]), t,
                           self.trip_time_s - t, float(ratio), prev)

    def stage_demand(self, k: int, v0=None, v1=None, ratio: float | None = None) -> StageDemandPoint:
        d = self.d
        if ratio is None or self.transmission == "ft" or d.v[k] + d.v[k + 1] <= 0.0:
            return StageDemandPoint(float(d.p_lo[k]), float(d.p_hi[k]), float(d.dt[k]), float(d.pw[k]),
                                    float(d.ratio[k]), True)
        ww = 0.5 * (d.v[k] + d.v[k + 1]) / self.c.wheel_radius_m
        lo, hi, _, _, code = dc_power_interval(float(ratio) * ww, float(d.pw[k]), self.c)
        return StageDemandPoint(lo, hi, float(d.dt[k]), float(d.pw[k]), float(ratio), code == 0)

    def feasible_ratios(self, k: int, v0, v1, ratios: np.ndarray) -> np.ndarray:
        d = self.d
        if d.v[k] + d.v[k + 1] <= 0.0:         # standstill: the motor is idle at any ratio
            return np.ones(ratios.shape, bool)
        ww = 0.5 * (d.v[k] + d.v[k + 1]) / self.c.wheel_radius_m
        return dc_power_interval_codes(float(ww), ratios, float(d.pw[k]), self.c) == 0

    def step(self, act: Action) -> float:
        k, pr = self.k, self.projections
        soc = float(self.soc[k])
        ratio = act.ratio
        if ratio is not None and self.transmission == "cvt":
            clipped = min(max(float(ratio), self.ratio_range[0]), self.ratio_range[1])
            pr.ratio += int(clipped != float(ratio))
            dd = self.stage_demand(k, ratio=clipped)
            if not dd.feasible or self._feasible_currents(dd, soc).size == 0:
                pr.ratio += 1
                dd = self.stage_demand(k)
        else:
            dd = self.stage_demand(k)
        ib, fuel, projected = self._split(act, dd, soc)
        if not math.isfinite(ib):
            raise RuntimeError(f"no feasible split remains at step {k} (t = {self.cycle.time_s[k]:g} s) at SoC {soc:.4f}")
        pr.battery_current += int(projected)
        P = self.path
        P["ib"][k], P["ratio_op"][k], P["p_lo"][k], P["p_hi"][k], P["fuel"][k] = ib, dd.ratio, dd.p_lo, dd.p_hi, fuel
        self.soc[k + 1] = soc - ib * dd.dt / self.c.capacity_C
        self.k += 1
        return fuel
