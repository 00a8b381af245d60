"""The fastest profile the road allows: how high an average speed a mission can ask for.

The kinematics alone bound it (docs/model.md §1): the speed limits, the bends' lateral-acceleration limit, the
acceleration diamond and the stops, on the grid's stages. The powertrain (motor torque and voltage, generator
and battery power) can only make the true fastest profile slower, so the average speed found here is an upper
bound of what any solve can meet: a mission above it is infeasible for certain, one below it usually is not (a
solve that finds the motor limiting says so in its own message).
"""

from __future__ import annotations

import numpy as np

from ..dp.discretisation import discretise
from ..dp.stage_tables import ACCEL_DIAMOND, SPEED_LIMIT, kinematic_table
from ..dp.grid import Grid
from ..mission.scenario import Scenario
from .stepper import VIABLE_SPEED_STEP_M_PER_S, viable_speeds

__all__ = ["fastest_profile", "fastest_average_speed_km_per_h"]


def fastest_profile(scenario: Scenario, grid: Grid) -> tuple[np.ndarray, np.ndarray]:
    """The fastest kinematically feasible speed profile of ``scenario`` on ``grid``'s stages.

    Forward from the start speed, each boundary takes the highest speed (on a
    :data:`~dp_hev.simulate.stepper.VIABLE_SPEED_STEP_M_PER_S` grid) that the stage's limits allow and from which
    the rest of the route can still be driven (:func:`~dp_hev.simulate.stepper.viable_speeds`).

    Returns
    -------
    distance_m, speed_m_per_s : (K+1,) arrays, m and m/s
    """
    disc = discretise(scenario, grid)
    v_min = scenario.parameters.mission.speed_min_m_per_s
    stop = disc.stop_mask
    viable = viable_speeds(disc, v_min, stop)
    top = float(np.max(disc.speed_limit_m_per_s))
    speeds = np.arange(v_min, top + 1e-9, VIABLE_SPEED_STEP_M_PER_S)
    c = disc.constants
    v = np.empty(disc.n_stages + 1)
    v[0] = v_min
    for k in range(disc.n_stages):
        to = speeds[speeds <= viable[k + 1] + 1e-9]
        code = kinematic_table(np.array([v[k]]), to, float(disc.stage_length_m[k]), disc.curvature_points_per_m[k],
                               float(disc.speed_limit_m_per_s[k]), float(disc.sin_grade[k]), c)[0]
        ok = (code != SPEED_LIMIT) & (code != ACCEL_DIAMOND)    # the kinematics' codes; not the powertrain's
        # the viable table guarantees a way on; v_min (braking to a stop is always there) if rounding left none
        v[k + 1] = to[ok].max() if ok.any() else v_min
    return np.concatenate([[0.0], np.cumsum(disc.stage_length_m)]), v


def fastest_average_speed_km_per_h(scenario: Scenario, grid: Grid) -> float:
    """The average speed of :func:`fastest_profile`, km/h, the dwell at stops included (its trip time: the
    stages' times at constant acceleration, ``2 ds / (v0 + v1)``, plus the dwells)."""
    x, v = fastest_profile(scenario, grid)
    ds = np.diff(x)
    drive_s = float(np.sum(2.0 * ds / (v[:-1] + v[1:])))
    return scenario.length_m / (drive_s + scenario.dwell_time_s) * 3.6
