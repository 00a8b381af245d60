"""A solve's cost estimated before it runs, so that a batch's time left weighs each run by its cost.

A batch's runs differ by an order of magnitude (``dp-hev reproduce``: a 1 km fixed-ratio solve takes ~1.4 s, the
6.8 km rate-limited CVT ~15 s on the 2-core dev VM); counting runs promised 11 s for what took over a minute when the
cheap runs came first. The model is a fixed part plus a part linear in the route's length with a factor per ratio
mode: a calibration, not physics. Measured on the 2-core dev VM (2026-12-24): one ``dp-hev bench`` run on the
default grid (in-process, two threads: rural 6.8 km FT 3.9 s, CVT free 9.8 s, CVT state 15.1 s, straight 1 km FT
1.4 s) gives the free factor (3.0) and starting values for the others; ``dp-hev reproduce`` on the default and the
coarse grid (the sweeps on two workers of one thread each, the rate-limited CVT in-process after them) set the fixed
part (1.8 km) and the state factor (6.0), with which the time left it printed stayed within 1.9x of the time taken on
both grids at every line they printed once a quarter of the runs were done (tests/base/test_progress.py replays
both runs; between the coarse run's lines it would have said up to 2.2x), except the coarse run's last line, before
its rate-limited CVT: 9 s said for 21 s. The coarse grid solves that case with the ratio as a DP state over the whole
lattice (``rate_limit_method = "lattice"``), not by the default grid's relaxation and repair: measured warm in one
process (2026-12-24), coarse straight FT 0.55 s, rural FT 1.4 s, CVT free 3.1 s, CVT state 14.3-16.2 s, the state
solve 4.9x the free one where the repair's is 2.2x, hence its own factor (16). Only
the ratios between runs matter: the unit (kilometres of fixed-ratio route) cancels in the estimate of the time left.
"""

from __future__ import annotations

__all__ = ["MODE_FACTOR", "LATTICE_STATE_FACTOR", "FIXED_PART_KM", "run_cost"]

#: A kilometre of each ratio mode, in kilometres of fixed-ratio route (see the module docstring).
MODE_FACTOR = {"fixed": 1.0, "free": 3.0, "state": 6.0}

#: A kilometre of the ratio-state mode where the grid treats the rate limit with the ratio as a DP state
#: (``rate_limit_method = "lattice"``), in kilometres of fixed-ratio route (see the module docstring).
LATTICE_STATE_FACTOR = 16.0

#: A solve's part that does not grow with the route (set-up, the coarse levels, the store), in kilometres of
#: fixed-ratio route (see the module docstring).
FIXED_PART_KM = 1.8


def run_cost(length_m: float, ratio_mode: str, rate_limit_method: str = "repair") -> float:
    """Estimated cost of one solve of a route ``length_m`` long in ``ratio_mode`` (relative units) on a grid whose
    ``rate_limit_method`` is given (``"repair"``, the default grid's, or ``"lattice"``: the ratio a DP state)."""
    factor = MODE_FACTOR.get(ratio_mode, MODE_FACTOR["state"])
    if ratio_mode == "state" and rate_limit_method == "lattice":
        factor = LATTICE_STATE_FACTOR
    return FIXED_PART_KM + max(float(length_m), 0.0) / 1e3 * factor
