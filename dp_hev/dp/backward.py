"""The backward pass: stage tables and Bellman backups from the last stage to the first.

``V[k]`` has shape ``(n_r, n_v, n_soc)`` (``n_r = 1`` for the ``fixed`` and ``free`` modes); the terminal
value is :func:`dp_hev.dp.bellman.terminal_value`. The stage tables of stage ``k`` are computed once and
used for every SoC node.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .bellman import backup_ratio_state, backup_speed, terminal_value
from .discretisation import Discretisation
from .stage_tables import stage_table_fixed, stage_table_free, stage_table_state

__all__ = ["StageTable", "stage_table", "backward_pass", "BackwardStats", "table_bytes"]


@dataclass
class StageTable:
    """Tables of one stage. Arrays (n_v, n_v') for fixed/free, (n_N, n_v, n_v', n_N') for state."""
    code: np.ndarray
    p_lo: np.ndarray
    p_hi: np.ndarray
    dt: np.ndarray
    ib_ev: np.ndarray
    ratio_op: np.ndarray | None = None


def stage_table(disc: Discretisation, k: int) -> StageTable:
    """Compute the stage table of stage ``k``."""
    v0, v1 = disc.stage_speeds(k), disc.stage_speeds(k + 1)
    n, m = v0.size, v1.size
    args = (v0, v1, float(disc.stage_length_m[k]), disc.curvature_points_per_m[k], float(disc.speed_limit_m_per_s[k]),
            float(disc.sin_grade[k]))
    c = disc.constants
    if disc.ratio_mode == "state":
        r = disc.n_ratio_window
        shape = (r, n, m, r)
    else:
        shape = (n, m)
    t = StageTable(np.empty(shape, np.int8), np.empty(shape), np.empty(shape), np.empty(shape), np.empty(shape))
    if disc.ratio_mode == "fixed":
        stage_table_fixed(*args, float(disc.ratios[0]), c, t.code, t.p_lo, t.p_hi, t.dt, t.ib_ev)
    elif disc.ratio_mode == "free":
        t.ratio_op = np.empty(shape)
        stage_table_free(*args, disc.search_ratios, c, t.code, t.p_lo, t.p_hi, t.dt, t.ib_ev, t.ratio_op)
    else:
        stage_table_state(*args, disc.stage_ratios(k), disc.stage_ratios(k + 1), disc.ratio_half_step, c, t.code,
                          t.p_lo, t.p_hi, t.dt, t.ib_ev)
    return t


@dataclass
class BackwardStats:
    """What one backward pass cost."""
    evaluations: int = 0
    table_seconds: float = 0.0
    backup_seconds: float = 0.0


def table_bytes(disc: Discretisation) -> int:
    """Memory of one stage's tables, bytes."""
    n, r = disc.n_speed_window, disc.n_ratio_window
    cells = r * n * n * r if disc.ratio_mode == "state" else n * n
    return cells * (1 + 8 * (5 if disc.ratio_mode == "free" else 4))


def _backup(disc: Discretisation, t: StageTable, v_next: np.ndarray, mu: float, v_out: np.ndarray,
            counts: np.ndarray, engine: float) -> None:
    """One Bellman backup of a stage for one engine state (``v_next``, ``v_out``: (n_r, n_v, n_soc))."""
    c = disc.constants
    if disc.ratio_mode == "state":
        backup_ratio_state(v_next, t.code, t.p_lo, t.p_hi, t.dt, t.ib_ev, disc.ib_grid_A, disc.pb_grid_W,
                           disc.battery_nodes, disc.soc_step, mu, c, v_out, counts, engine)
    else:
        backup_speed(v_next[0], t.code, t.p_lo, t.p_hi, t.dt, t.ib_ev, disc.ib_grid_A, disc.pb_grid_W,
                     disc.battery_nodes, disc.soc_step, mu, c, v_out[0], counts[: v_next.shape[1]], engine)


def backward_pass(disc: Discretisation, mu: float, penalty_kg: float, out: np.ndarray | None = None,
                  progress=None, on_stage=None, start_stage: int | None = None,
                  tables: list | None = None) -> tuple[np.ndarray, BackwardStats]:
    """Run the backward pass.

    Parameters
    ----------
    disc : Discretisation
    mu : float
        Time multiplier, kg/s.
    penalty_kg : float
        Terminal SoC-deficit slope, kg per unit SoC.
    out : ndarray (K+1, n_r, n_v, n_soc), optional
        Where to write the value functions (allocated if None).
    progress : tqdm-like, optional
        ``update(1)`` is called after each stage.
    on_stage : callable(k, V_k), optional
        Called after stage ``k`` is complete (e.g. to persist it).
    start_stage : int, optional
        Resume: ``out[start_stage:]`` already holds completed stages; continue below it.
    tables : list of (StageTable or None), optional
        A per-stage cache: missing tables are computed and stored in it (the tables do not depend on
        ``mu``, so a multiplier search computes them once).

    Returns
    -------
    (V, stats)
    """
    K = disc.n_stages
    shape = disc.value_shape
    V = np.empty(shape) if out is None else out
    stats = BackwardStats()
    c = disc.constants
    n_r, n_e = disc.n_ratio_window, disc.n_engine
    if start_stage is None:
        V[K] = terminal_value(shape[1], shape[2], disc.socs, float(disc.socs[disc.soc_index0]), penalty_kg)
        if n_e == 2:
            # a mission starts and ends with the engine running (a piece of a longer drive): ending it
            # stopped costs the start that follows
            V[K, n_r:] = V[K, :n_r] + c.start_penalty_kg
        if on_stage is not None:
            on_stage(K, V[K])
        start = K
    else:
        start = start_stage
    counts = np.zeros(n_r * shape[2], np.int64)
    w_off = np.empty((n_r,) + shape[2:]) if n_e == 2 else None
    # an intermediate stop is a state constraint on a boundary: only v_min may be passed there
    stops = disc.stop_mask
    dwell = disc.dwell_at_edge_s
    for k in range(start - 1, -1, -1):
        t0 = time.perf_counter()
        t = tables[k] if tables is not None else None
        if t is None:
            t = stage_table(disc, k)
            if tables is not None:
                tables[k] = t
        t1 = time.perf_counter()
        _backup(disc, t, V[k + 1, :n_r], mu, V[k, :n_r], counts, 1.0)
        stats.evaluations += int(counts.sum())
        if n_e == 2:
            # start/stop: W_off (engine stopped in stage k) against the stopped block of V_{k+1}; then
            # V_k(running) = min(W_on, W_off), V_k(stopped) = min(W_on + start penalty, W_off)
            _backup(disc, t, V[k + 1, n_r:], mu, w_off, counts, 0.0)
            stats.evaluations += int(counts.sum())
            np.minimum(V[k, :n_r] + c.start_penalty_kg, w_off, out=V[k, n_r:])
            np.minimum(V[k, :n_r], w_off, out=V[k, :n_r])
        t2 = time.perf_counter()
        stats.table_seconds += t1 - t0
        stats.backup_seconds += t2 - t1
        if stops[k]:
            V[k][:, 1:, :] = np.inf
            if n_e == 2:
                # start/stop at an intermediate stop: arriving with the engine running, it idles through the
                # dwell (qf0 dwell) or is stopped there (and restarted later at the start penalty if need be)
                np.minimum(V[k, :n_r] + c.idle_fuel_kg_per_s * dwell[k], V[k, n_r:], out=V[k, :n_r])
        if on_stage is not None:
            on_stage(k, V[k])
        if progress is not None:
            progress.update(1)
    return V, stats
