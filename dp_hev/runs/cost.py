"""A solve's cost estimated before it runs, so that a batch's time left weighs each run by its cost.

A batch's runs differ by an order of magnitude (``dp-hev reproduce``: a 1 km fixed-ratio solve takes ~1.4 s, the
6.8 km rate-limited CVT ~15 s on the 2-core dev VM); counting runs promised 11 s for what took over a minute when the
cheap runs came first. The model is a fixed part plus a part linear in the route's length with a factor per ratio
mode, fitted to one ``dp-hev bench`` run on the default grid (2026-12-24, 2-core dev VM: straight 1 km FT 1.4 s and
CVT state 3.5 s; rural 6.8 km FT 3.9 s, CVT free 9.8 s, CVT state 15.1 s). Only the ratios between runs matter:
the unit (kilometres of fixed-ratio route) cancels in the estimate of the time left.
"""

from __future__ import annotations

__all__ = ["MODE_FACTOR", "FIXED_PART_KM", "run_cost"]

#: A kilometre of each ratio mode, in kilometres of fixed-ratio route (the bench's rural route: 9.8 / 3.9 and
#: 15.1 / 3.9 of the length-dependent part).
MODE_FACTOR = {"fixed": 1.0, "free": 3.0, "state": 4.8}

#: A solve's part that does not grow with the route (set-up, the coarse levels, the store), in kilometres of
#: fixed-ratio route (the straight and rural FT solves: 0.97 s of fixed part, 0.43 s a km).
FIXED_PART_KM = 2.3


def run_cost(length_m: float, ratio_mode: str) -> float:
    """Estimated cost of one solve of a route ``length_m`` long in ``ratio_mode`` (relative units)."""
    return FIXED_PART_KM + max(float(length_m), 0.0) / 1e3 * MODE_FACTOR.get(ratio_mode, MODE_FACTOR["state"])
