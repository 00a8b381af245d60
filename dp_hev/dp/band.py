"""Bands: per-boundary windows of a fine speed (and ratio) lattice, for multi-level refinement.

A banded pass solves the DP on a fine lattice (speed step ``dv``, ratio step ``dN``) but keeps, at each
stage boundary ``k``, only a window of ``speed_count`` consecutive speed nodes starting at global node
``speed_offset[k]`` (and, in ``state`` mode, ``ratio_count`` ratio nodes from ``ratio_offset[k]``), placed
around the previous level's optimal path. Value functions are then ``(K+1, n_e * ratio_count,
speed_count, n_soc)`` instead of the full lattice's, and a stage's work is the window's transitions.
The SoC axis is never banded: with a near-linear fuel map the optimal SoC path is nearly indifferent, so
a SoC band would bind all the time.

The windows at the start, the end and every intermediate stop start at node 0 (``v_min``): those
boundaries pin the speed to ``v_min``, and the Bellman backup then reads local node 0 as ``v_min``.

A band *binds* where the refined optimum presses against a window edge that is not a lattice edge: the
pass is then repeated with the window re-centred on the new path and widened
(:func:`dp_hev.dp.solver.solve`), so the reported optimum is one no window edge constrained.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Band", "band_around", "binding_boundaries"]


@dataclass(frozen=True)
class Band:
    """Windows of the fine lattice at each stage boundary.

    Attributes
    ----------
    speed_offset : ndarray (K+1,) int64
        First global speed node of each boundary's window.
    speed_count : int
        Speed nodes per window.
    ratio_offset : ndarray (K+1,) int64
        First global ratio node of each boundary's window (``state`` mode; zeros otherwise).
    ratio_count : int
        Ratio nodes per window (1 outside ``state`` mode).
    """
    speed_offset: np.ndarray
    speed_count: int
    ratio_offset: np.ndarray
    ratio_count: int


def _offsets(centre_index: np.ndarray, half: int, count: int, n_total: int) -> np.ndarray:
    """Window starts ``centre - half`` clipped to the lattice, as int64."""
    start = np.rint(centre_index).astype(np.int64) - half
    return np.clip(start, 0, max(0, n_total - count)).astype(np.int64)


def band_around(speeds_path: np.ndarray, speed_nodes: np.ndarray, speed_half_nodes: int,
                pinned: np.ndarray, ratio_path: np.ndarray | None = None, ratio_nodes: np.ndarray | None = None,
                ratio_half_nodes: float = 0.0) -> Band:
    """The band of half-width ``speed_half_nodes`` (and ``ratio_half_nodes``) around a path.

    Parameters
    ----------
    speeds_path : ndarray (K+1,)
        Speed at each boundary of the path to refine around, m/s.
    speed_nodes : ndarray (n_v,)
        The fine lattice's speed nodes (uniform, ``speed_nodes[0] = v_min``), m/s.
    speed_half_nodes : int
        Fine nodes kept on each side of the path.
    pinned : ndarray (K+1,) bool
        Boundaries held at ``v_min`` (start, end, stops): their window starts at node 0.
    ratio_path : ndarray (K+1,), optional
        Ratio at each boundary (``state`` mode).
    ratio_nodes : ndarray (n_N,), optional
        The fine lattice's ratio nodes (uniform).
    ratio_half_nodes : float
        Fine ratio nodes kept on each side: ``2 h + 1`` nodes (rounded), an even count (``h`` = 1.5, 2.5, ...)
        centred on the half-node nearest the path.
    """
    n_v = speed_nodes.size
    count = min(n_v, 2 * speed_half_nodes + 1)
    dv = speed_nodes[1] - speed_nodes[0]
    off = _offsets((np.asarray(speeds_path) - speed_nodes[0]) / dv, speed_half_nodes, count, n_v)
    off[np.asarray(pinned, bool)] = 0
    K1 = off.size
    if ratio_path is None or ratio_nodes is None or ratio_nodes.size < 2:
        return Band(off, int(count), np.zeros(K1, np.int64), 1 if ratio_nodes is None else int(ratio_nodes.size))
    n_r = ratio_nodes.size
    r_count = min(n_r, int(round(2 * ratio_half_nodes)) + 1)
    dr = ratio_nodes[1] - ratio_nodes[0]
    # an even count centres the window on the half-node nearest the path: a path alternating between two
    # neighbouring nodes (the ratio state's way of operating at (N + N')/2 between them) keeps both inside
    x = (np.asarray(ratio_path) - ratio_nodes[0]) / dr
    r_off = np.clip(np.floor(x - 0.5 * (r_count - 1) + 0.5).astype(np.int64), 0, max(0, n_r - r_count))
    return Band(off, int(count), r_off, int(r_count))


def binding_boundaries(band: Band, speed_index: np.ndarray, n_speed: int, ratio_index: np.ndarray | None = None,
                       n_ratio: int = 1, margin: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Boundaries where a path lies within ``margin`` nodes of a window edge that is not the lattice's.

    Parameters
    ----------
    band : Band
    speed_index : ndarray (K+1,)
        The path's (fractional) global speed-node index at each boundary.
    n_speed : int
        Speed nodes of the whole lattice.
    ratio_index : ndarray (K+1,) int, optional
        The path's global ratio node at each boundary (``state`` mode).
    n_ratio : int
        Ratio nodes of the whole lattice.
    margin : float
        Distance to an edge, in speed nodes, that counts as pressing on it (a ratio node counts when it is
        the window's edge node).

    Returns
    -------
    (speed, ratio) : ndarray of int
        The boundaries where the speed window, and where the ratio window, bound (both empty: no window
        edge constrained the path).
    """
    lo = band.speed_offset
    hi = lo + band.speed_count - 1
    x = np.asarray(speed_index, float)
    speed = ((x < lo + margin) & (lo > 0)) | ((x > hi - margin) & (hi < n_speed - 1))
    ratio = np.zeros_like(speed)
    if ratio_index is not None and band.ratio_count < n_ratio:
        rlo = band.ratio_offset
        rhi = rlo + band.ratio_count - 1
        r = np.asarray(ratio_index)
        ratio = ((r <= rlo) & (rlo > 0)) | ((r >= rhi) & (rhi < n_ratio - 1))
    return np.flatnonzero(speed), np.flatnonzero(ratio)
