"""A controller that replays a recorded trajectory's actions (a DP baseline's, to check the closed loop)."""

from __future__ import annotations

import numpy as np

from ..simulate.protocol import Action, ControllerBase

__all__ = ["Replay"]


class Replay(ControllerBase):
    """Replays ``trajectory``: its battery current, next speed (routes) and ratio (CVT) stage by stage.

    Parameters
    ----------
    trajectory : xarray.Dataset
        A route trajectory (``speed`` on ``distance``, ``battery_current``/``ratio`` on ``segment``) or a cycle
        trajectory (``battery_current``/``ratio`` on ``step``) with as many stages as the mission.
    """

    def __init__(self, trajectory):
        self.ib = np.asarray(trajectory.battery_current.values, float)
        self.ratio = np.asarray(trajectory.ratio.values, float)
        self.speed = np.asarray(trajectory.speed.values, float) if "distance" in trajectory.dims else None

    def reset(self, mission):
        super().reset(mission)
        if self.ib.size != mission.n_stages:
            raise ValueError(f"the replayed trajectory has {self.ib.size} stages, the mission {mission.n_stages}")

    def act(self, obs):
        k = obs.stage
        return Action(battery_current_A=float(self.ib[k]),
                      next_speed_m_per_s=None if self.speed is None else float(self.speed[k + 1]),
                      ratio=float(self.ratio[k]) if self.mission.transmission == "cvt" else None)
