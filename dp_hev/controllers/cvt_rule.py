"""A heuristic CVT ratio rule fitted to the DP optimum (the paper's future-work idea).

The DP's CVT keeps the motor near its efficient region; the rule condenses that into two straight
lines in the motor's speed-torque plane, one for motoring and one for generating, fitted by least
squares to the DP's operating points: ``wm = a + b |Tm|``. At a stage with wheel power ``Pw`` and mean
wheel speed ``ww`` it picks the ratio whose motor speed lies on the line — with ``|Tm| ~ |Pm| / wm`` the
line is the quadratic ``wm^2 - a wm - b |Pm| = 0`` — clipped to the ratios at which the motor's limits
allow the demand, then made to respect the ratio-rate limit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import xarray as xr

from ..dp.discretisation import Discretisation
from ..model.powertrain import dc_power_interval, stage_wheel_demand, transmission_motor_power

__all__ = ["CvtRatioRule", "fit_cvt_rule", "RURAL_FIT", "CvtRuleEcms"]


@dataclass(frozen=True)
class CvtRatioRule:
    """``wm = a + b |Tm|`` (rad/s, N m) for motoring (``*_m``) and generating (``*_g``)."""
    a_m: float
    b_m: float
    a_g: float
    b_g: float

    def ratios(self, disc: Discretisation, speed_m_per_s) -> np.ndarray:
        """Operating ratio (K,) of every stage of the prescribed speed profile.

        Per stage the target on the line, clipped to the band of ratios at which the motor meets the
        demand; then the ratio-rate limit is imposed by a forward and a backward pass (the profile is
        known in advance, as for any cycle-based strategy), staying inside the bands where possible.
        """
        c = disc.constants
        v = np.asarray(speed_m_per_s, float)
        K = disc.n_stages
        target, band_lo, band_hi, dt = (np.empty(K) for _ in range(4))
        for k in range(K):
            vbar = 0.5 * (v[k] + v[k + 1])
            dt[k] = disc.stage_length_m[k] / vbar
            pw, _, _ = stage_wheel_demand(max(v[k], 1e-9), max(v[k + 1], 1e-9), disc.stage_length_m[k], disc.sin_grade[k], c)
            ww = vbar / c.wheel_radius_m
            pm = abs(transmission_motor_power(pw, c))
            a, b = (self.a_m, self.b_m) if pw >= 0 else (self.a_g, self.b_g)
            wm = 0.5 * (a + np.sqrt(max(a * a + 4 * max(b, 0.0) * pm, 0.0)))
            ok = [r for r in disc.search_ratios if dc_power_interval(r * ww, pw, c)[4] == 0]
            band_lo[k], band_hi[k] = (min(ok), max(ok)) if ok else (disc.search_ratios[0], disc.search_ratios[-1])
            target[k] = float(np.clip(wm / ww, band_lo[k], band_hi[k]))
        n = target.copy()
        rate = c.ratio_rate_max_per_s
        # |n_k - n_{k-1}| <= rate (dt_{k-1} + dt_k)/2 between operating ratios of neighbouring stages
        step = rate * 0.5 * (dt[:-1] + dt[1:])
        for k in range(1, K):
            n[k] = np.clip(n[k], n[k - 1] - step[k - 1], n[k - 1] + step[k - 1])
        for k in range(K - 2, -1, -1):
            n[k] = np.clip(n[k], n[k + 1] - step[k], n[k + 1] + step[k])
        return n


def fit_cvt_rule(dp_trajectory: xr.Dataset, min_current_A: float = 5.0) -> CvtRatioRule:
    """Least-squares lines ``wm = a + b |Tm|`` through a DP CVT trajectory's motoring and generating
    operating points (stages with ``|iq| > min_current_A``, weighted by stage time; with a motor map, which has
    no current, ``|Tm| > min_current_A`` N m)."""
    wm = dp_trajectory.motor_speed.values
    tm = dp_trajectory.motor_torque.values
    iq = dp_trajectory.motor_current.values
    if np.all(np.isnan(iq)):
        # a motor map has no current: its torque decides motoring and generating (min_current_A read as N m)
        iq = tm
    w = dp_trajectory.stage_time.values
    coef = []
    for sel in (iq > min_current_A, iq < -min_current_A):
        if sel.sum() < 3:
            coef += [float(np.median(wm)), 0.0]
            continue
        A = np.column_stack([np.ones(sel.sum()), np.abs(tm[sel])]) * np.sqrt(w[sel])[:, None]
        sol, *_ = np.linalg.lstsq(A, wm[sel] * np.sqrt(w[sel]), rcond=None)
        coef += [float(sol[0]), float(sol[1])]
    return CvtRatioRule(*coef)


#: The rule fitted by :func:`fit_cvt_rule` to the DP optimum of ``rural-6.8km`` (CVT, ``state`` mode, default grid,
#: 251.04 g; fitted on 0.3.0.dev0): the default of :class:`CvtRuleEcms`.
RURAL_FIT = CvtRatioRule(a_m=123.52, b_m=1.5418, a_g=201.59, b_g=0.063377)


class CvtRuleEcms:
    """Closed loop: the fitted CVT ratio rule chooses the ratio (inside the motor's feasible band and the
    rate limit), the adaptive ECMS the split; the speed follows the reference. On an FT mission it is the
    adaptive ECMS alone."""

    def __init__(self, rule: CvtRatioRule = RURAL_FIT, s0: float = 1.0, kp: float = 8.0):
        from .adaptive_ecms import AdaptiveEcms
        self.rule = rule
        self.ecms = AdaptiveEcms(s0, kp)

    def reset(self, mission):
        self.mission, self.model = mission, mission.model
        self.ecms.reset(mission)
        tr = mission.parameters.transmission
        self.ratios = np.arange(tr.cvt_ratio_min, tr.cvt_ratio_max + 1e-9, 0.05)
        self.prev_dt = None

    def act(self, obs):
        from ..simulate.protocol import Action
        from ..model.powertrain import transmission_motor_power
        if self.mission.transmission == "ft":
            return self.ecms.act(obs)
        m, c = self.model, self.model.constants
        d0 = m.demand(obs)               # wheel power and stage time do not depend on the ratio
        vbar = 0.5 * (obs.speed_m_per_s + float(obs.preview.reference_speed_m_per_s[0]))
        ww = max(vbar, 1e-9) / c.wheel_radius_m
        pm = abs(transmission_motor_power(d0.pw, c))
        a, b = (self.rule.a_m, self.rule.b_m) if d0.pw >= 0 else (self.rule.a_g, self.rule.b_g)
        target = 0.5 * (a + np.sqrt(max(a * a + 4 * max(b, 0.0) * pm, 0.0))) / ww
        ok = self.ratios[m.feasible_ratios(obs, self.ratios)]
        lo, hi = (float(ok.min()), float(ok.max())) if ok.size else (self.ratios[0], self.ratios[-1])
        if obs.stage > 0 and self.prev_dt is not None:
            step = c.ratio_rate_max_per_s * 0.5 * (self.prev_dt + d0.dt) * (1 - 1e-9)
            lo, hi = max(lo, obs.ratio - step), min(hi, obs.ratio + step)
            if lo > hi:             # the band moved faster than the rate limit allows: follow it as fast as allowed
                lo = hi = obs.ratio + np.clip(0.5 * (lo + hi) - obs.ratio, -step, step)
        r = float(np.clip(target, lo, hi)) if np.isfinite(target) else float(obs.ratio)
        d = m.demand(obs, ratio=r)
        self.prev_dt = d.dt
        split = self.ecms.act_on(obs, d)
        return Action(battery_current_A=split, ratio=r)
