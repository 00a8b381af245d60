"""The per-stage power demand of a prescribed speed profile and ratio on a route's stages.

Shared by the exact-model re-simulation (:mod:`dp_hev.simulate.resimulate`, hence :func:`dp_hev.evaluate`) and
the reference controllers (:mod:`dp_hev.controllers`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..dp.discretisation import Discretisation
from ..model.powertrain import dc_power_interval, stage_wheel_demand

__all__ = ["StageDemand", "stage_demand"]


@dataclass(frozen=True)
class StageDemand:
    """Per-stage arrays, shape (K,): DC-link power interval ``p_lo``/``p_hi`` (W; NaN where the motor
    cannot meet the demand), stage time ``dt`` (s), wheel power ``pw`` (W), operating ``ratio``, and the
    reason ``code`` of :func:`dp_hev.model.powertrain.dc_power_interval` (0 feasible)."""
    p_lo: np.ndarray
    p_hi: np.ndarray
    dt: np.ndarray
    pw: np.ndarray
    ratio: np.ndarray
    code: np.ndarray


def stage_demand(disc: Discretisation, speed_m_per_s, ratio) -> StageDemand:
    """Demand of the speed profile ``speed_m_per_s`` (K+1 stage-boundary speeds) at ``ratio`` (K or scalar)."""
    c = disc.constants
    K = disc.n_stages
    v = np.asarray(speed_m_per_s, float)
    ratio = np.broadcast_to(np.asarray(ratio, float), (K,)).copy()
    out = {n: np.empty(K) for n in ("p_lo", "p_hi", "dt", "pw")}
    codes = np.zeros(K, np.int64)
    ds = disc.stage_length_m
    for k in range(K):
        pw, dt, _ = stage_wheel_demand(max(v[k], 1e-9), max(v[k + 1], 1e-9), ds[k], disc.sin_grade[k], c)
        wm = ratio[k] * 0.5 * (v[k] + v[k + 1]) / c.wheel_radius_m
        lo, hi, _, _, codes[k] = dc_power_interval(wm, pw, c)
        out["p_lo"][k], out["p_hi"][k] = (lo, hi) if codes[k] == 0 else (math.nan, math.nan)
        out["dt"][k], out["pw"][k] = dt, pw
    return StageDemand(ratio=ratio, code=codes, **out)
