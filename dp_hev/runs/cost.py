"""A solve's cost estimated before it runs, so that a batch's time left weighs each run by its cost.

A batch's runs differ by an order of magnitude (``dp-hev reproduce``: a 1 km fixed-ratio solve takes ~1.4 s, the
6.8 km rate-limited CVT ~15 s on the 2-core dev VM); counting runs promised 11 s for what took over a minute when the
cheap runs came first. The model is a fixed part plus a part linear in the route's length with a factor per ratio
mode: a calibration, not physics. Measured on the 2-core dev VM (2026-12-24), warm cache, ``dp-hev reproduce`` in one
process, each run's time as its bar counts it (solve, error estimate and store): on the default grid a 1 km straight
FT run 1.3 s, the 6.8 km rural FT 4.2 s, CVT free 14.2 s, CVT state 18.9 s (relaxation and repair); on the coarse
grid 1.3, 2.5, 3.9 and 18.4 s (the state solve with the ratio as a DP state over the whole lattice, ``rate_limit_method
= "lattice"``). A fixed part of 3 km, the free factor 3, the state factor 10 and the lattice state factor 6 fit both
runs best: replayed at every finished run from a quarter of the runs on, the time left is within 0.63-1.54x of the time
taken (tests/base/test_progress.py replays both). The factors before (fixed part 1.8, state 6, lattice 16) had been
fitted to the lines of a reproduction whose bar moved once per batch; counted run by run they said up to 2.7x. The
fixed part stands for what every run pays whatever its length (set-up, the coarse levels, the store). Only the ratios between runs
matter: the unit (kilometres of fixed-ratio route) cancels in the estimate of the time left.
"""

from __future__ import annotations

__all__ = ["MODE_FACTOR", "LATTICE_STATE_FACTOR", "FIXED_PART_KM", "run_cost"]

#: A kilometre of each ratio mode, in kilometres of fixed-ratio route (see the module docstring).
MODE_FACTOR = {"fixed": 1.0, "free": 3.0, "state": 10.0}

#: A kilometre of the ratio-state mode where the grid treats the rate limit with the ratio as a DP state
#: (``rate_limit_method = "lattice"``), in kilometres of fixed-ratio route (see the module docstring).
LATTICE_STATE_FACTOR = 6.0

#: A solve's part that does not grow with the route (set-up, the coarse levels, the store), in kilometres of
#: fixed-ratio route (see the module docstring).
FIXED_PART_KM = 3.0


def run_cost(length_m: float, ratio_mode: str, rate_limit_method: str = "repair") -> float:
    """Estimated cost of one solve of a route ``length_m`` long in ``ratio_mode`` (relative units) on a grid whose
    ``rate_limit_method`` is given (``"repair"``, the default grid's, or ``"lattice"``: the ratio a DP state)."""
    factor = MODE_FACTOR.get(ratio_mode, MODE_FACTOR["state"])
    if ratio_mode == "state" and rate_limit_method == "lattice":
        factor = LATTICE_STATE_FACTOR
    return FIXED_PART_KM + max(float(length_m), 0.0) / 1e3 * factor
