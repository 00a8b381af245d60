"""The closed-loop controller protocol: ``reset(mission)``, then ``act(observation) -> action`` stage by stage.

A controller is any object with these two methods (:class:`Controller` is the typing protocol, with a
base class to inherit from for convenience)::

    class MyEcms(dp_hev.Controller):
        def reset(self, mission):
            self.model = mission.model
        def act(self, obs):
            d = self.model.demand(obs)                      # this stage's DC-link power interval at the reference
            ib = self.model.currents                        # candidate battery currents (A)
            fuel = self.model.fuel_kg(ib, d)                # exact-model fuel of each (inf where infeasible)
            return dp_hev.Action(battery_current_A=ib[np.argmin(fuel + 2.5 * self.model.charge_value_kg(ib, d))])

A stage is a route stage (distance domain, ``ds`` long) or a drive-cycle step (time domain). The
:class:`Action` fields left ``None`` are chosen for the controller: the next speed follows the
mission's reference (the DP baseline's speed profile on a route, the trace on a cycle), the CVT ratio
is the one of the allowed window needing the least DC-link power, the split is required. Everything is
simulated through the exact model (the kernels the DP and :func:`dp_hev.evaluate` use); an infeasible
request is projected onto the feasible set and counted (:class:`Projections`), never silently accepted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["Action", "Observation", "Preview", "Mission", "Controller", "ControllerBase", "Projections",
           "as_action"]


@dataclass(frozen=True)
class Preview:
    """The road (or trace) ahead over the next ``H`` stages, arrays of length ``H`` (shorter near the end).

    Attributes
    ----------
    start_m : stage start distances, m (cycles: the distance the trace will have covered)
    speed_limit_m_per_s : lowest legal limit over each stage (``inf`` on cycles)
    curvature_per_m : largest |curvature| over each stage (0 on cycles)
    sin_grade : mean sin(grade) of each stage
    reference_speed_m_per_s : the reference speed at each stage's end boundary
    stop_at_end : whether the stage ends at a stop (an intermediate stop or the route's end), bool
    dt_s : cycles only: the step durations (NaN on routes, where the time depends on the speed)
    """
    start_m: np.ndarray
    speed_limit_m_per_s: np.ndarray
    curvature_per_m: np.ndarray
    sin_grade: np.ndarray
    reference_speed_m_per_s: np.ndarray
    stop_at_end: np.ndarray
    dt_s: np.ndarray


@dataclass(frozen=True)
class Observation:
    """What a controller sees at the start of stage ``stage`` (SI units)."""
    stage: int
    n_stages: int
    distance_m: float
    speed_m_per_s: float
    soc: float
    time_s: float
    time_left_s: float
    ratio: float
    preview: Preview


@dataclass(frozen=True)
class Action:
    """A controller's decision for one stage; ``None`` fields are chosen for it (module docstring).

    Give the split as ``battery_current_A`` (discharge > 0) or ``generator_power_W``; for a speed-planning
    controller ``next_speed_m_per_s`` (routes only); for a CVT the operating ``ratio``.
    """
    battery_current_A: float | None = None
    generator_power_W: float | None = None
    next_speed_m_per_s: float | None = None
    ratio: float | None = None


def as_action(value) -> Action:
    """An :class:`Action` from what ``act`` returned: an Action, a mapping of its fields, or a number (the
    battery current). Raises ``ValueError`` naming what is wrong (a NaN, a wrong shape, an unknown field)."""
    if isinstance(value, Action):
        act = value
    elif isinstance(value, dict):
        unknown = set(value) - {"battery_current_A", "generator_power_W", "next_speed_m_per_s", "ratio"}
        if unknown:
            raise ValueError(f"unknown action field(s) {sorted(unknown)}; allowed battery_current_A, "
                             f"generator_power_W, next_speed_m_per_s, ratio")
        act = Action(**value)
    else:
        arr = np.asarray(value, dtype=float) if value is not None else np.asarray(np.nan)
        if arr.size != 1:
            raise ValueError(f"action of shape {arr.shape}: expected an Action, a dict or one number (the battery "
                             f"current)")
        act = Action(battery_current_A=float(arr.reshape(())))
    for name in ("battery_current_A", "generator_power_W", "next_speed_m_per_s", "ratio"):
        x = getattr(act, name)
        if x is None:
            continue
        arr = np.asarray(x, dtype=float)
        if arr.size != 1:
            raise ValueError(f"action {name} has shape {arr.shape}: expected one number")
        if not math.isfinite(float(arr.reshape(()))):
            raise ValueError(f"action {name} = {float(arr.reshape(()))!r}: expected a finite number")
    if (act.battery_current_A is None) == (act.generator_power_W is None):
        raise ValueError("action: give exactly one of battery_current_A or generator_power_W")
    return act


@dataclass
class Projections:
    """How many of a controller's requests were infeasible and projected onto the feasible set."""
    battery_current: int = 0
    speed: int = 0
    ratio: int = 0
    stop: int = 0

    @property
    def total(self) -> int:
        return self.battery_current + self.speed + self.ratio + self.stop


@dataclass(frozen=True)
class Mission:
    """What :meth:`Controller.reset` gets.

    Attributes
    ----------
    name, kind : case name; ``"route"`` or ``"cycle"``
    transmission : ``"ft"`` or ``"cvt"``
    n_stages : int
    length_m : route length (cycles: the trace's distance)
    trip_time_s : target trip time (routes: ``L / v_ave`` incl. dwell; cycles: the trace's duration)
    soc_initial, soc_min, soc_max : the battery window; charge sustaining means ending at ``soc_initial``
    reference_speed_m_per_s : (n_stages + 1,) the reference speed at every stage boundary
    parameters : dp_hev.ParameterSet
    model : StageModel
        The exact model of this mission's stages (:class:`dp_hev.simulate.stepper.StageModel`).
    """
    name: str
    kind: str
    transmission: str
    n_stages: int
    length_m: float
    trip_time_s: float
    soc_initial: float
    soc_min: float
    soc_max: float
    reference_speed_m_per_s: np.ndarray
    parameters: object
    model: object = field(repr=False)


@runtime_checkable
class Controller(Protocol):
    """The closed-loop controller protocol."""

    def reset(self, mission: Mission) -> None: ...

    def act(self, observation: Observation): ...


class ControllerBase:
    """A convenience base: keeps the mission in ``self.mission`` and its model in ``self.model``."""

    def reset(self, mission: Mission) -> None:
        self.mission = mission
        self.model = mission.model

    def act(self, observation: Observation):  # pragma: no cover - the subclass decides
        raise NotImplementedError
