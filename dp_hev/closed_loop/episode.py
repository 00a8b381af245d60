"""One closed-loop episode: a controller driven stage by stage through a mission, then scored by the exact model."""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np
import xarray as xr

from ..errors import InputError
from ..validate.evaluate import evaluate, soc_corrected_fuel_with
from ..simulate.protocol import Projections, as_action
from ..simulate.stepper import CycleStepper, RouteStepper

__all__ = ["Episode", "ControllerError", "run_episode", "run_on_baseline"]


class ControllerError(InputError):
    """A controller raised, or returned an action that is not one (NaN, wrong shape): named with case and stage."""


@dataclass
class Episode:
    """Result of :func:`run_episode`.

    Attributes
    ----------
    trajectory : xarray.Dataset
        The exact-model trajectory (route: on ``distance``/``segment`` like the DP's; cycle: ``time``/``step``).
    summary : dict
        ``fuel_g``, ``fuel_soc_corrected_g``, ``soc_final``, ``trip_time_s``, ``feasible``, ...
    violations : dict
        Per constraint (route: :func:`dp_hev.evaluate`'s table; cycle: SoC window and final SoC).
    projections : Projections
        Requests that were infeasible and projected.
    wall_time_s : float
        The controller's and the simulation's time.
    """
    trajectory: xr.Dataset
    summary: dict
    violations: dict
    projections: Projections = field(default_factory=Projections)
    wall_time_s: float = 0.0


def run_episode(controller, stepper: RouteStepper | CycleStepper, name: str = "mission") -> Episode:
    """Drive ``controller`` through ``stepper``'s mission, stage by stage.

    Raises
    ------
    ControllerError
        The controller raised, or returned something that is not an action, at a stage (named).
    """
    t0 = time.perf_counter()
    stepper.reset()
    try:
        controller.reset(stepper.mission(name))
    except Exception as exc:  # a user's controller: any failure is reported with where it happened
        raise ControllerError(f"{name}: the controller's reset raised {type(exc).__name__}: {exc}") from exc
    while not stepper.done:
        obs = stepper.observation()
        try:
            raw = controller.act(obs)
        except Exception as exc:
            raise ControllerError(f"{name}: the controller raised {type(exc).__name__} at stage {obs.stage} "
                                  f"({obs.distance_m:.0f} m, t = {obs.time_s:.1f} s): {exc}") from exc
        try:
            act = as_action(raw)
        except ValueError as exc:
            raise ControllerError(f"{name}: stage {obs.stage} ({obs.distance_m:.0f} m): {exc}") from None
        try:
            stepper.step(act)
        except RuntimeError as exc:
            raise ControllerError(f"{name}: {exc}") from None
    wall = time.perf_counter() - t0
    if isinstance(stepper, RouteStepper):
        ev = evaluate(stepper.scenario, stepper.trajectory_input(), stepper.grid)
        traj, summary, viol = ev.trajectory, dict(ev.summary), ev.violations
    else:
        traj, summary, viol = _cycle_result(stepper)
    summary["projections"] = dataclasses.asdict(stepper.projections)
    summary["projections_total"] = stepper.projections.total
    summary["wall_time_s"] = wall
    return Episode(traj, summary, viol, stepper.projections, wall)


def _cycle_result(st: CycleStepper):
    from ..simulate.resimulate import TOLERANCES
    from ..dp.cycle_solver import cycle_summary, cycle_trajectory
    P = st.path
    d = dataclasses.replace(st.d, ratio=P["ratio_op"], p_lo=P["p_lo"], p_hi=P["p_hi"])
    p = st.params
    traj = cycle_trajectory(st.cycle, d, P["ib"], st.soc0, p, st.transmission)
    summary = cycle_summary(traj, st.cycle, st.transmission, st.grid.name, p.primary_source.fuel_density_kg_per_L)
    soc = traj.soc.values
    worst_window = float(np.max(np.maximum(soc - st.soc_max, st.soc_min - soc)))
    final = abs(float(soc[-1]) - float(soc[0]))
    viol = {
        "soc_window": {"max": max(worst_window, 0.0), "unit": "1", "tolerance": TOLERANCES["soc_window"],
                       "ok": worst_window <= TOLERANCES["soc_window"]},
        "final_soc": {"max": final, "unit": "1", "tolerance": TOLERANCES["final_soc"],
                      "ok": final <= TOLERANCES["final_soc"]},
    }
    summary["trip_time_s"] = float(st.cycle.duration_s)
    summary["feasible"] = all(v["ok"] for v in viol.values())
    summary["fuel_soc_corrected_g"] = soc_corrected_fuel_with(p, summary["fuel_g"], summary["soc_initial"],
                                                             summary["soc_final"])
    return traj, summary, viol


def run_on_baseline(controller, baseline, preview_stages: int = 50) -> Episode:
    """Run ``controller`` in closed loop on a route baseline's mission (a :class:`dp_hev.Solution` or the pytest
    plugin's ``dp_hev_baseline``), its speed profile as the reference; the result works with
    :func:`dp_hev.testing.assert_near_baseline`."""
    stepper = RouteStepper(baseline.scenario, baseline.grid, np.asarray(baseline.trajectory.speed.values),
                           preview_stages)
    return run_episode(controller, stepper, baseline.scenario.name)
