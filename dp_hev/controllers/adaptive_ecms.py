"""Adaptive ECMS: the equivalence factor follows the SoC (proportional feedback), decided stage by stage.

At each stage the battery current minimises ``m_f(ib) + s(SoC) Voc ib dt / (QHV alpha_f)`` over the model's
current grid (the exact stage fuel; infeasible currents excluded), with
``s(SoC) = s0 + kp (SoC_target - SoC) / (SoC_max - SoC_min)``: a low SoC makes battery energy dearer (charge), a
high one cheaper (discharge) — the field's standard charge-sustaining ECMS (Onori, Serrao, Rizzoni 2016, ch. 6).
The speed follows the mission's reference; a CVT runs at the ratio of least DC-link demand.
"""

from __future__ import annotations

import numpy as np

from ..simulate.protocol import Action, ControllerBase

__all__ = ["AdaptiveEcms", "MistunedEcms"]


class AdaptiveEcms(ControllerBase):
    """Charge-sustaining ECMS with SoC feedback on the equivalence factor.

    Parameters
    ----------
    s0 : float
        Equivalence factor at the target SoC (1 values battery energy like fuel burnt at the engine's
        conversion efficiency).
    kp : float
        Feedback gain per unit of the SoC window's width.
    """

    def __init__(self, s0: float = 1.0, kp: float = 8.0):
        self.s0, self.kp = float(s0), float(kp)

    def reset(self, mission):
        super().reset(mission)
        self.width = mission.soc_max - mission.soc_min

    def act(self, obs):
        return Action(battery_current_A=self.act_on(obs, self.model.demand(obs)))

    def act_on(self, obs, d) -> float:
        """The ECMS battery current (A) for the stage demand ``d`` (a :class:`StageDemandPoint`)."""
        m = self.model
        ib = m.currents
        s = self.s0 + self.kp * (self.mission.soc_initial - obs.soc) / self.width
        cost = m.fuel_kg(ib, d) + s * m.charge_value_kg(ib, d)
        soc1 = m.soc_after(obs.soc, ib, d)
        cost = np.where((soc1 >= self.mission.soc_min) & (soc1 <= self.mission.soc_max), cost, np.inf)
        if not np.isfinite(cost).any():
            return 0.0                                # the simulator projects it onto what is feasible
        return float(ib[int(np.argmin(cost))])


class MistunedEcms(AdaptiveEcms):
    """ECMS with a far too low equivalence factor and no SoC feedback: it drains the battery (a bad example)."""

    def __init__(self):
        super().__init__(s0=0.3, kp=0.0)
