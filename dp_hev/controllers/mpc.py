"""Receding-horizon MPC with a DP over SoC on a finite preview: the field's standard DP-based MPC.

Every ``replan_every`` stages the controller solves, by backward DP over a SoC grid, the split along the
reference speed over the next ``horizon`` stages (their exact stage fuel from the mission's model), with a
terminal cost that values the SoC left at the horizon: linearly at the equivalence factor ``s_terminal``
(fuel-equivalent of the battery's chemical energy, as ECMS values it) while the horizon ends inside the
mission, and as the DP's charge-sustaining terminal condition (a steep deficit slope) once the horizon reaches
the mission's end. Between replans the stored cost-to-go tables are used at the *observed* SoC, so the
controller stays closed loop. With a horizon covering the whole mission it is the DP of the prescribed-speed
problem on the reference speed.
"""

from __future__ import annotations

import numpy as np

from ..simulate.protocol import Action, ControllerBase

__all__ = ["DpMpc"]


class DpMpc(ControllerBase):
    """DP-based MPC (module docstring).

    Parameters
    ----------
    horizon : int
        Preview, in stages (routes: stages of the grid's distance step; cycles: time steps).
    replan_every : int
        Stages between solves of the horizon problem.
    soc_step : float
        SoC grid step of the horizon DP.
    n_currents : int
        Battery-current controls of the horizon DP (the final choice uses the model's full grid).
    s_terminal : float
        Equivalence factor of the terminal SoC value.
    """

    def __init__(self, horizon: int = 50, replan_every: int = 5, soc_step: float = 0.0025, n_currents: int = 61,
                 s_terminal: float = 1.0, deficit_penalty_kg: float = 5.0):
        if horizon < 1 or replan_every < 1:
            raise ValueError("horizon and replan_every must be >= 1")
        self.horizon, self.replan_every = int(horizon), int(replan_every)
        self.soc_step, self.n_currents = float(soc_step), int(n_currents)
        self.s_terminal, self.penalty = float(s_terminal), float(deficit_penalty_kg)

    def reset(self, mission):
        super().reset(mission)
        m = mission
        n = int(round((m.soc_max - m.soc_min) / self.soc_step))
        self.socs = np.linspace(m.soc_min, m.soc_max, n + 1)
        self.ib_plan = np.linspace(self.model.currents[0], self.model.currents[-1], self.n_currents)
        self.plan_start, self.values, self.demands = -1, None, None
        c = self.model.constants
        # each stage's demand at the reference speed and its fuel row, kept across replans (a stage lies in
        # horizon / replan_every horizons): the same numbers, computed once; with a battery table the fuel depends
        # on the SoC now, so it is computed afresh at every replan
        self._rows: dict = {}
        self._rows_keep = c.battery_model == 0.0
        self.lam = self.s_terminal * c.voc_V * c.capacity_C / c.fuel_J_per_kg_eff    # kg per unit SoC

    def _terminal(self, end: int) -> np.ndarray:
        dev = self.socs - self.mission.soc_initial
        if end >= self.mission.n_stages:
            return np.where(dev < 0, -self.penalty * dev, 1e-3 * self.penalty * dev)
        return -self.lam * dev

    def _plan(self, obs) -> None:
        k = obs.stage
        m, vref = self.model, self.mission.reference_speed_m_per_s
        end = min(k + self.horizon, self.mission.n_stages)
        rows = [self._row(j, vref) for j in range(k + 1, end)]
        demands = [m.demand(obs)] + [d for d, _ in rows]
        V = self._terminal(end)
        values = [None] * len(demands)
        values[-1] = V
        for i in range(len(demands) - 1, 0, -1):
            d, fuel = rows[i - 1]                                                 # fuel (n_u,)
            nxt = self.socs[:, None] - self.ib_plan[None, :] * d.dt / m.constants.capacity_C
            vn = np.interp(nxt, self.socs, V, left=np.inf, right=np.inf)
            V = np.min(fuel[None, :] + vn, axis=1)
            values[i - 1] = V
        self.plan_start, self.values, self.demands = k, values, demands

    def _row(self, j, vref):
        """Stage ``j``'s demand at the reference speed and its fuel for each planning current (kg)."""
        row = self._rows.get(j)
        if row is None:
            d = self.model.demand_at(j, vref[j], vref[j + 1])
            row = (d, self.model.fuel_kg(self.ib_plan, d))
            if self._rows_keep:
                self._rows[j] = row
        return row

    def act(self, obs):
        k = obs.stage
        if self.values is None or k - self.plan_start >= self.replan_every or k - self.plan_start >= len(self.values):
            self._plan(obs)
        i = k - self.plan_start
        m = self.model
        d = m.demand(obs)                     # this stage's demand at the observed speed
        ib = m.currents
        soc1 = m.soc_after(obs.soc, ib, d)
        cost = m.fuel_kg(ib, d) + np.interp(soc1, self.socs, self.values[i], left=np.inf, right=np.inf)
        if not np.isfinite(cost).any():
            return Action(battery_current_A=0.0)
        return Action(battery_current_A=float(ib[int(np.argmin(cost))]))
