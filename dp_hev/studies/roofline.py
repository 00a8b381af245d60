"""The machine's ceiling for the Bellman backup's inner operation, measured in the same run as the kernel.

The backup's innermost loop (:func:`dp_hev.dp.bellman._relax`) is a shifted two-point blend with an add and a
running minimum over the SoC nodes: per evaluation it reads two neighbouring successor values and the node's current
minimum and writes the minimum back (32 bytes touched, 24 of them distinct: neighbouring evaluations share a successor
value), with two fused multiply-adds and one minimum (5 floating-point operations, an FMA counted as two). The
ceiling is that operation alone: every thread relaxes its own SoC row of the kernel's width with many costs, in
cache, with none of the kernel's control logic (shifts, stage costs, window bounds, the transition loop). The DRAM
bandwidth (a parallel triad) says what the rate would be if the rows streamed from memory instead; the vector width
is read from the compiled code (the widest packed register its loop uses).

``dp-hev bench`` reports the route kernel as a fraction of the in-cache ceiling (docs/performance.md).
"""

from __future__ import annotations

import re
import time

import numpy as np
from numba import njit, prange

from ..base.numba_config import FASTMATH

__all__ = ["BYTES_PER_EVALUATION", "FLOPS_PER_EVALUATION", "blend_min_rows", "blend_min_rows_reference", "triad",
           "packed_width_bits", "sustained_rate", "measure_ceiling"]

#: Distinct bytes an evaluation moves (one new successor value, the node's minimum read and written).
BYTES_PER_EVALUATION = 24
#: Floating-point operations per evaluation: two FMAs (counted as two each) and one minimum.
FLOPS_PER_EVALUATION = 5


@njit(cache=True, fastmath=FASTMATH)
def _blend_min_row(o, v, n_nodes, costs, w):
    """One row of :func:`blend_min_rows` (its own function so that its compiled loop can be read)."""
    a = 1.0 - w
    one = np.uint64(1)
    n = np.uint64(n_nodes)
    for u in range(costs.shape[0]):
        c = costs[u]
        for i in range(n):
            o[i] = np.fmin(o[i], c + a * v[i] + w * v[i + one])


@njit(cache=True, parallel=True, fastmath=FASTMATH)
def blend_min_rows(out, vn, n_nodes, costs, w):
    """``out[t, i] = min(out[t, i], cost + (1 - w) vn[t, i] + w vn[t, i + 1])`` for ``i < n_nodes`` and every cost,
    each row ``t`` in its own thread: the backup's inner operation with nothing around it.

    Parameters
    ----------
    out : ndarray (n_rows, m), m >= n_nodes
        Running minima, updated in place (rows padded to whole cache lines, so that two threads never write
        one line).
    vn : ndarray (n_rows, m'), m' > n_nodes
        Successor values.
    n_nodes : int
        SoC nodes a row.
    costs : ndarray (n_costs,)
        The controls' costs, applied one after another (each a pass over the row).
    w : float
        Blend weight in (0, 1).
    """
    for t in prange(out.shape[0]):
        _blend_min_row(out[t], vn[t], n_nodes, costs, w)


def blend_min_rows_reference(out, vn, n_nodes, costs, w):
    """NumPy twin of :func:`blend_min_rows` (returns the new minima of the first ``n_nodes`` columns)."""
    out = np.array(out[:, :n_nodes], float)
    blend = (1.0 - w) * vn[:, :n_nodes] + w * vn[:, 1:n_nodes + 1]
    for c in costs:
        out = np.fmin(out, c + blend)
    return out


@njit(cache=True, parallel=True, fastmath=FASTMATH)
def triad(a, b, c, s):
    """``a = b + s c`` in parallel: the memory-bandwidth probe (24 bytes per element, write-allocate not counted)."""
    for i in prange(a.shape[0]):
        a[i] = b[i] + s * c[i]


def packed_width_bits(asm: str) -> int:
    """Widest register a compiled function's packed double-precision arithmetic uses: 512 (zmm), 256 (ymm),
    128 (xmm, packed), or 64 when it has no packed arithmetic (scalar code)."""
    packed = re.findall(r"\bv?(?:fmadd\d*|fmsub\d*|mul|add|min|max|blendv)pd\b[^\n]*", asm)
    if not packed:
        return 64
    text = "\n".join(packed)
    return 512 if "zmm" in text else 256 if "ymm" in text else 128


def sustained_rate(fn, work, warmup_s=0.5, sample_s=0.05, repeat=10):
    """Best ``work`` per second of ``fn``: after ``warmup_s`` of calls (the first also compiles), the best of
    ``repeat`` samples of back-to-back calls, each at least ``sample_s`` long (a call of a few milliseconds alone
    times the thread wake-up and the clock's ramp as much as the work): the kernel's and the ceiling's timing in
    ``dp-hev bench``, so that the two compare."""
    fn()
    t0 = time.perf_counter()
    calls = 0
    while time.perf_counter() - t0 < warmup_s:
        fn()
        calls += 1
    per_call = (time.perf_counter() - t0) / max(calls, 1)
    per_sample = max(1, int(np.ceil(sample_s / max(per_call, 1e-9))))
    best = 0.0
    for _ in range(repeat):
        t = time.perf_counter()
        for _ in range(per_sample):
            fn()
        best = max(best, work * per_sample / (time.perf_counter() - t))
    return best


def measure_ceiling(n_soc: int = 301, n_threads: int | None = None) -> dict:
    """The in-cache ceiling of the inner operation on rows of ``n_soc`` nodes (the kernel's width), one row per
    thread, the DRAM bandwidth, and the vector width of the compiled loops (the ceiling's and the route kernel's).

    Returns
    -------
    dict
        ``ceiling_evaluations_per_second``, ``ceiling_flops_per_second``, ``memory_bandwidth_bytes_per_second``,
        ``bandwidth_bound_evaluations_per_second`` (the bandwidth over :data:`BYTES_PER_EVALUATION`),
        ``vector_width_bits`` (the ceiling loop's), ``kernel_vector_width_bits`` (the route kernel's SoC loop,
        :func:`dp_hev.dp.bellman._relax`), ``bytes_per_evaluation``,
        ``flops_per_evaluation``, ``threads``.
    """
    import numba
    threads = n_threads or numba.get_num_threads()
    rng = np.random.default_rng(0)
    # enough costs a call (~1 ms) that the parallel region's start is noise
    costs = rng.random(4096) * 1e-3
    width = -(-(n_soc + 1) // 8) * 8    # whole 64-byte lines a row
    vn = np.cumsum(rng.random((threads, width)), axis=1) * 1e-3
    out = np.full((threads, width), np.inf)
    ceiling = sustained_rate(lambda: blend_min_rows(out, vn, n_soc, costs, 0.375), threads * costs.size * n_soc)
    n = 1 << 23                      # 64 MiB a vector, well beyond any cache
    a, b, c = np.empty(n), np.ones(n), np.ones(n)
    bandwidth = sustained_rate(lambda: triad(a, b, c, 0.5), 24 * n, warmup_s=0.2, sample_s=0.1, repeat=5)
    from ..dp import bellman
    # the code is read from fresh compiles of the same sources with the same flags (Numba does not show the code of
    # a function loaded from its on-disk cache)
    row = np.zeros(n_soc)
    relax = njit(fastmath=FASTMATH)(bellman._relax.py_func)
    relax(row, row.copy(), 0.0, 0.5, 0, n_soc)
    one_row = njit(fastmath=FASTMATH)(_blend_min_row.py_func)
    one_row(out[0].copy(), vn[0], 8, costs[:2], 0.375)
    return {"threads": threads, "soc_nodes": n_soc, "bytes_per_evaluation": BYTES_PER_EVALUATION,
            "flops_per_evaluation": FLOPS_PER_EVALUATION, "ceiling_evaluations_per_second": ceiling,
            "ceiling_flops_per_second": ceiling * FLOPS_PER_EVALUATION,
            "memory_bandwidth_bytes_per_second": bandwidth,
            "bandwidth_bound_evaluations_per_second": bandwidth / BYTES_PER_EVALUATION,
            "vector_width_bits": packed_width_bits(list(one_row.inspect_asm().values())[0]),
            "kernel_vector_width_bits": packed_width_bits(list(relax.inspect_asm().values())[0])}
