r"""Where the stage boundaries go: stages that fit the physics (docs/model.md §3).

A stage is driven at one constant acceleration, and its constraints are imposed conservatively: the stage's
largest curvature and lowest speed limit hold at both of its ends (so the whole stage obeys them). Two
things then make the stage length matter, and neither vanishes with the speed step:

* **standstill** — where the speed is pinned to ``v_min`` (start, end, intermediate stops) a long stage forces
  one acceleration over the whole launch or stop;
* **curves** — where the curve speed ``v_c(s) = sqrt(ay_max / |Theta(s)|)`` changes, a long stage imposes the
  tightest curvature of the stage over all of it: an error of first order in the stage length.

So the stage length follows a mesh-size function ``h(s)``:

.. math::

    h_{raw}(s) = \min\Big(h_{max},\; \frac{\delta v}{|dv_c/ds|}\Big), \qquad h_{raw}(s_p) = h_0 \text{ at every
    standstill point } s_p,

graded so that it grows by at most a factor ``g`` from one stage to the next,
``h(s) = min_{s'} (h_raw(s') + ln(g) |s - s'|)``; ``h_0 = h_first ln(g) / (g - 1)`` makes the first stage at a
standstill point ``h_first`` long (where ``h`` grows linearly with slope ``ln g``, the stages grow geometrically
by ``g``). Standstill points and speed-limit changes are stage boundaries; between two of them the boundaries
sit where ``int ds / h`` crosses whole numbers (its total rounded up). With ``h_first = 0`` and no curve step
the stages are equal (the layout before graded stages).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["graded_edges", "curve_speed_size", "SAMPLES_PER_FIRST_STAGE"]

#: Samples of the size function per shortest stage (the boundaries are placed on this sampling, interpolated).
SAMPLES_PER_FIRST_STAGE = 16


def curve_speed_size(s_m: np.ndarray, curvature_per_m: np.ndarray, accel_lat_max: float, speed_cap_m_per_s: float,
                     speed_step_m_per_s: float) -> np.ndarray:
    """The curve term of the size function: ``delta v / |dv_c/ds|`` at the route samples ``s_m``, m.

    Parameters
    ----------
    s_m, curvature_per_m : (n,) route samples and their (smoothed) curvature, m and 1/m.
    accel_lat_max : float
        ``ay_max``, m/s^2.
    speed_cap_m_per_s : float
        The curve speed is capped here (the highest speed limit): above it a curve does not constrain.
    speed_step_m_per_s : float
        ``delta v``: the largest change of the curve speed within one stage, m/s.

    Returns
    -------
    (n,) stage length allowed at each sample, m (``inf`` where the curve speed does not change).
    """
    theta = np.maximum(np.abs(np.asarray(curvature_per_m, float)), 1e-12)
    vc = np.minimum(np.sqrt(accel_lat_max / theta), speed_cap_m_per_s)
    slope = np.abs(np.gradient(vc, s_m))
    with np.errstate(divide="ignore"):
        return np.where(slope > 0, speed_step_m_per_s / slope, np.inf)


def _cone_envelope(x: np.ndarray, h: np.ndarray, slope: float) -> np.ndarray:
    """``min_j (h_j + slope |x - x_j|)`` by a forward and a backward running minimum."""
    return np.minimum(slope * x + np.minimum.accumulate(h - slope * x),
                      -slope * x + np.minimum.accumulate((h + slope * x)[::-1])[::-1])


def graded_edges(length_m: float, longest_m: float, first_m: float, growth: float, pinned_m=(), breaks_m=(),
                 size_s_m: np.ndarray | None = None, size_m: np.ndarray | None = None) -> np.ndarray:
    """Stage boundaries (K+1,) from 0 to ``length_m`` under the size function of the module docstring.

    Parameters
    ----------
    length_m : float
        Route length ``L``, m.
    longest_m : float
        ``h_max``, the cruise stage length, m.
    first_m : float
        The first stage's length at a standstill point (``0`` and no ``size_m``: equal stages of about
        ``longest_m``), m.
    growth : float
        ``g``, the largest ratio of neighbouring stage lengths.
    pinned_m : sequence of float
        Intermediate standstill points (stops), m; 0 and ``L`` are always standstill points.
    breaks_m : sequence of float
        Further points that must be boundaries (speed-limit changes), m.
    size_s_m, size_m : (n,) arrays, optional
        An extra size term sampled along the route (:func:`curve_speed_size`), m.
    """
    L = float(length_m)
    if first_m <= 0.0 and size_m is None:
        k = max(2, int(math.ceil(L / longest_m - 1e-9)))
        return np.linspace(0.0, L, k + 1)
    beta = math.log(growth)
    finest = first_m if first_m > 0 else longest_m
    if size_m is not None and np.isfinite(size_m).any():
        finest = min(finest, float(np.nanmin(size_m)))
    finest = max(finest, 1e-3)
    n_s = int(min(4_000_000, max(4000, math.ceil(SAMPLES_PER_FIRST_STAGE * L / finest)))) + 1
    stand = np.unique(np.concatenate([[0.0, L], np.asarray(pinned_m, float)]))
    cuts = np.unique(np.concatenate([stand, np.asarray(breaks_m, float)]))
    cuts = cuts[(cuts >= 0.0) & (cuts <= L)]
    x = np.unique(np.concatenate([np.linspace(0.0, L, n_s), cuts]))
    h = np.full(x.size, float(longest_m))
    if size_m is not None:
        h = np.minimum(h, np.interp(x, size_s_m, size_m))
    if first_m > 0.0:
        h[np.searchsorted(x, stand)] = first_m * beta / (growth - 1.0)
    # grading: h(x) = min_j (h_j + beta |x - x_j|)
    h = _cone_envelope(x, h, beta)
    w = 1.0 / h
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(x))])
    at_cut = cum[np.searchsorted(x, cuts)]
    parts = [np.zeros(1)]
    for (a, b), (ca, cb) in zip(zip(cuts[:-1], cuts[1:]), zip(at_cut[:-1], at_cut[1:])):
        n = max(1, int(math.ceil(cb - ca - 1e-6)))
        inner = np.interp(ca + np.arange(1, n) * ((cb - ca) / n), cum, x)
        parts.append(np.concatenate([inner, [b]]))
    edges = np.concatenate(parts)
    if edges.size < 3:
        edges = np.array([0.0, 0.5 * L, L])
    return edges
