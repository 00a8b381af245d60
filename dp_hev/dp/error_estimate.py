r"""Discretisation-error estimate of a DP optimum: two grid levels and Roache's Grid Convergence Index.

Every :func:`dp_hev.solve` has two levels of the same mission whose steps differ by a factor of two: speed, SoC,
the CVT ratio steps and, on graded stages (:mod:`dp_hev.dp.stages`, the shipped grids), every stage length. The
stage length belongs in the estimate: at launches, stops and curves a stage's one acceleration is held to its
constraints' tightest point, an error of first order in the stage length that refining the speed step alone
cannot see (measured on the rural route: the continuous optimum on equal 20 m stages is 0.7 % above its
mesh-converged value). Equal stages (the ``legacy`` grid) keep
their length on both levels, as before graded stages. On a plain grid (``band_levels = 0``) the second level is
an extra solve on the grid with all its steps doubled (:meth:`dp_hev.dp.grid.Grid.refined` with factor 1/2). On a
banded grid (:mod:`dp_hev.dp.refinement`) it is the level before the last, whose steps are twice the last level's
(:meth:`dp_hev.dp.grid.Grid.level_grid`), so the estimate costs no extra solve; the levels' bands are the evidence
that both are the optima of their lattices. There a third level (the one before) guards the estimate against a
last difference that is small by chance (see :func:`two_grid_estimate`). Both fuels are first brought to the
target trip time ``T`` with the first-order sensitivity of the optimum to its time constraint, ``dF/dT = -mu``
(each level meets ``T`` only within the multiplier search's tolerance):

.. math::

    F^*_h = F_h + \mu_h (T_h - T), \qquad \delta = F^*_{2h} - F^*_h .

The estimate of the fine level's error is the Grid Convergence Index of a two-grid study,

.. math::

    E = F_s \, |\delta| / (r^p - 1), \qquad r = 2,\; p = 1,\; F_s = 3,

with the order ``p = 1`` the DP shows in the convergence table of the docs (docs/continuous.md) (the error is first order in the
speed step) and ``F_s = 3`` the safety factor Roache recommends when only two grids are available (P. J.
Roache, *Verification and Validation in Computational Science and Engineering*, 1998; ASME V&V 20-2009).
The DP's trajectory is feasible for the exact model, so its fuel is an upper bound of the optimum at its own trip
time; the estimate gives the bracket ``[min(F_h, F^*_h) - E, F_h]`` (:func:`lower_estimate`). ``F^*_h - \delta / (r^p - 1)`` is the Richardson
extrapolation (reported, not used).
"""

from __future__ import annotations

__all__ = ["SAFETY_FACTOR", "ORDER", "REFINEMENT_RATIO", "METHOD", "METHOD_GUARDED", "coarse_grid", "two_grid_estimate",
           "lower_estimate", "unavailable"]

SAFETY_FACTOR = 3.0
ORDER = 1.0
REFINEMENT_RATIO = 2.0
METHOD = ("two-grid GCI (Roache): speed, SoC and ratio steps (and graded stage lengths) x2, Fs = 3, p = 1, fuels at the "
          "target trip time")
METHOD_GUARDED = (METHOD + "; not below the first-order prediction of the pair of levels before (banded solve: "
                  "E = 3 max(|F_2h - F_h|, |F_4h - F_2h| / 2))")


def coarse_grid(grid):
    """The coarse level of ``grid``: every step doubled, graded stage lengths included (raises FieldError off range)."""
    return grid.refined(1.0 / REFINEMENT_RATIO, name=f"{grid.name}-coarse", ratio_steps=True)


def _at_target(summary: dict, target_s: float) -> float:
    """Fuel (g) moved to the target trip time with ``dF/dT = -mu`` (a drive cycle has no ``mu``: as is)."""
    mu = summary.get("mu_kg_per_s")
    if mu is None:
        return summary["fuel_g"]
    return summary["fuel_g"] + 1e3 * mu * (summary["trip_time_s"] - target_s)


def two_grid_estimate(fine: dict, coarse: dict, target_trip_time_s: float, coarse_grid: str,
                      coarser: dict | None = None) -> dict:
    """Summary entries of the error estimate from the fine and the coarse solve's summaries.

    Parameters
    ----------
    fine, coarse : dict
        Solve summaries with ``fuel_g`` (g) and, for a route, ``mu_kg_per_s`` (kg/s) and ``trip_time_s`` (s).
    target_trip_time_s : float or None
        The mission's trip time ``T``, s (None for a drive cycle, whose time is prescribed).
    coarse_grid : str
        Name of the coarse level's grid (recorded).
    coarser : dict, optional
        The summary of a third level, with steps twice the coarse level's (a banded solve's level before the
        last two). Then the estimate is not below what that pair predicts for the fine level at the order
        ``p``: ``E = F_s max(|delta|, |F*_4h - F*_2h| / r^p) / (r^p - 1)`` — a guard against a last difference
        that is small by chance (non-monotone convergence; measured on the rural FT: 0.10 g where the pair
        before predicted 0.34 g, and the gap to the continuous optimum was 0.41 g).

    Returns
    -------
    dict
        ``fuel_error_estimate_g`` (``E``, g), ``fuel_lower_estimate_g`` (:func:`lower_estimate`),
        ``fuel_at_target_trip_time_g``, ``fuel_coarse_g``, ``fuel_coarse_at_target_trip_time_g``,
        ``fuel_extrapolated_g``, ``error_estimate_method``, ``error_estimate_grid`` (and, with ``coarser``,
        ``fuel_coarser_at_target_trip_time_g``).
    """
    f_h = _at_target(fine, target_trip_time_s)
    f_2h = _at_target(coarse, target_trip_time_s)
    delta = f_2h - f_h
    denom = REFINEMENT_RATIO ** ORDER - 1.0
    size = abs(delta)
    extra = {}
    method = METHOD
    if coarser is not None:
        f_4h = _at_target(coarser, target_trip_time_s)
        size = max(size, abs(f_4h - f_2h) / REFINEMENT_RATIO ** ORDER)
        extra = {"fuel_coarser_at_target_trip_time_g": f_4h}
        method = METHOD_GUARDED
    err = SAFETY_FACTOR * size / denom
    return {"fuel_error_estimate_g": err, "fuel_lower_estimate_g": lower_estimate(fine["fuel_g"], f_h, err),
            "fuel_at_target_trip_time_g": f_h, "fuel_coarse_g": coarse["fuel_g"],
            "fuel_coarse_at_target_trip_time_g": f_2h, "fuel_extrapolated_g": f_h - delta / denom,
            "error_estimate_method": method, "error_estimate_grid": coarse_grid, **extra}


def lower_estimate(fuel_g: float, fuel_at_target_g: float, error_g: float) -> float:
    """``min(F_h, F*_h) - E``: the lower end of the bracket of the optimum at the target trip time.

    ``F_h`` is the fuel at the rolled-out trip time, which meets the target only within the multiplier search's
    tolerance; a trip slower than the target burns less than the target's optimum, so the bracket starts below
    both ``F_h`` and the fuel moved to the target, ``F*_h``.
    """
    return min(fuel_g, fuel_at_target_g) - error_g


def unavailable(reason: str) -> dict:
    """Summary entries when no estimate could be made (``fuel_error_estimate_g`` is None: JSON null)."""
    return {"fuel_error_estimate_g": None, "fuel_lower_estimate_g": None,
            "error_estimate_method": METHOD, "error_estimate_note": reason}
