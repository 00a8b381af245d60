"""A rule-based SoC thermostat: electric driving while the SoC is high, charging while it is low.

The battery absorbs all the regeneration it can; otherwise, with hysteresis between ``soc_low`` and
``soc_high``, it discharges at ``i_discharge`` (limited to the stage's demand) or charges at
``i_charge``; in between it holds the last mode.
"""

from __future__ import annotations

import numpy as np

from ..dp.discretisation import Discretisation
from ..model.powertrain import battery_current, dcdc_low_side_power, split_fuel
from ..simulate.stage_demand import StageDemand

__all__ = ["thermostat", "SocThermostat"]


def thermostat(disc: Discretisation, demand: StageDemand, soc0: float, soc_low: float = 0.63,
               soc_high: float = 0.67, i_discharge: float = 40.0, i_charge: float = -20.0) -> np.ndarray:
    """Battery currents (K,) of the thermostat rule on the prescribed stages."""
    c = disc.constants
    K = disc.n_stages
    ib = np.zeros(K)
    soc, discharging = soc0, False
    for k in range(K):
        p_lo, p_hi, dt = demand.p_lo[k], demand.p_hi[k], demand.dt[k]
        if p_lo < 0:    # regeneration available: absorb what the motor gives (C-rate limited)
            want = max(c.ib_min_A, battery_current(dcdc_low_side_power(p_lo, c), soc, c))
        else:
            if soc >= soc_high:
                discharging = True
            elif soc <= soc_low:
                discharging = False
            want = i_discharge if discharging else i_charge
            if want > 0:    # no more than the stage can use
                want = min(want, battery_current(dcdc_low_side_power(p_lo, c), soc, c))
        if not split_fuel(want, soc, p_lo, p_hi, dt, c)[2]:
            want = 0.0 if split_fuel(0.0, soc, p_lo, p_hi, dt, c)[2] else want
        ib[k] = want
        soc -= want * dt / c.capacity_C
    return ib


class SocThermostat:
    """The thermostat rule as a closed-loop controller (:mod:`dp_hev.closed_loop`): the same thresholds and
    currents as :func:`thermostat`, decided stage by stage on the observed SoC; the speed follows the
    reference, a CVT runs at the ratio of least DC-link demand."""

    def __init__(self, soc_low: float = 0.63, soc_high: float = 0.67, i_discharge: float = 40.0,
                 i_charge: float = -20.0):
        self.soc_low, self.soc_high = soc_low, soc_high
        self.i_discharge, self.i_charge = i_discharge, i_charge

    def reset(self, mission):
        self.model = mission.model
        self.discharging = False

    def act(self, obs):
        from ..simulate.protocol import Action
        c = self.model.constants
        d = self.model.demand(obs)
        if d.p_lo < 0:
            want = max(c.ib_min_A, battery_current(dcdc_low_side_power(d.p_lo, c), obs.soc, c))
        else:
            if obs.soc >= self.soc_high:
                self.discharging = True
            elif obs.soc <= self.soc_low:
                self.discharging = False
            want = self.i_discharge if self.discharging else self.i_charge
            if want > 0:
                want = min(want, battery_current(dcdc_low_side_power(d.p_lo, c), obs.soc, c))
        return Action(battery_current_A=float(want))
