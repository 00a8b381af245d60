"""Assertions for controller test suites: is a result near the global-optimum baseline?

::

    from dp_hev.testing import assert_near_baseline
    assert_near_baseline(my_evaluation, baseline, rel=0.03)
"""

from __future__ import annotations

import numpy as np
import xarray as xr

__all__ = ["assert_near_baseline", "BaselineGapError"]


class BaselineGapError(AssertionError):
    """A result is farther from the baseline than allowed; the message has the diagnosis."""


def _parts(obj):
    """(summary, trajectory) of a Solution, an Evaluation, a pytest-plugin Baseline or a trajectory Dataset."""
    if isinstance(obj, xr.Dataset):
        return {"fuel_g": float(obj.fuel_mass[-1]) * 1e3, "soc_initial": float(obj.soc[0]),
                "soc_final": float(obj.soc[-1])}, obj
    return obj.summary, obj.trajectory


def assert_near_baseline(result, baseline, rel: float = 0.02, abs_soc: float = 1e-3, corrected: bool = True) -> float:
    """Assert that ``result`` spends at most ``(1 + rel)`` times the baseline's fuel and ends within
    ``abs_soc`` of the baseline's final SoC; returns the relative fuel gap.

    Parameters
    ----------
    result, baseline
        A :class:`dp_hev.Solution`, a :class:`dp_hev.Evaluation`, a baseline of the
        ``dp_hev_baseline`` fixture, or a trajectory Dataset.
    rel : float
        Allowed relative fuel excess over the baseline.
    abs_soc : float
        Allowed ``|SoC_result(T) - SoC_baseline(T)|``.
    corrected : bool
        Compare the SoC-corrected fuel (``fuel_soc_corrected_g``) when the result has one.

    Raises
    ------
    BaselineGapError
        With the gap, the SoC deviation, and where the speed and SoC trajectories diverge most.
    """
    rs, rt = _parts(result)
    bs, bt = _parts(baseline)
    f_r = rs.get("fuel_soc_corrected_g", rs["fuel_g"]) if corrected else rs["fuel_g"]
    gap = f_r / bs["fuel_g"] - 1
    dsoc = rs["soc_final"] - bs["soc_final"]
    problems = []
    if gap > rel:
        problems.append(f"fuel {f_r:.3f} g is {gap:+.2%} over the baseline's {bs['fuel_g']:.3f} g (allowed {rel:+.2%})")
    if abs(dsoc) > abs_soc:
        problems.append(f"final SoC {rs['soc_final']:.4f} vs the baseline's {bs['soc_final']:.4f} "
                        f"(|difference| {abs(dsoc):.2e} > {abs_soc:.1e})")
    if problems:
        where = []
        for name, unit, scale in (("speed", "km/h", 3.6), ("soc", "", 1.0)):
            if name in rt and name in bt and "distance" in rt[name].dims and "distance" in bt[name].dims:
                other = np.interp(bt.distance.values, rt.distance.values, rt[name].values)
                d = other - bt[name].values
                i = int(np.argmax(np.abs(d)))
                where.append(f"{name} differs most at {float(bt.distance[i]):.0f} m "
                             f"({other[i] * scale:.3g} vs {float(bt[name][i]) * scale:.3g}{(' ' + unit) if unit else ''})")
        raise BaselineGapError("; ".join(problems + where))
    return gap
