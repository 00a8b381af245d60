"""Convergence study: DP fuel on a sequence of refined grids against the continuous optimum.

The grids are a base grid (default: ``legacy``, the plain DP on equal stages) with its steps divided by 1, 2, 4, ...
(:meth:`dp_hev.dp.grid.Grid.refined`: speed and SoC steps, and on graded stages the stage lengths too). Every row is
compared with one reference, the continuous optimum at the target trip time on its own converged mesh
(:func:`dp_hev.continuous.reference.reference_optimum`), and, labelled as such, with the continuous optimum on the
row's own stages (the gap to that one is the DP's quantisation error alone).
"""

from __future__ import annotations

import time

import numpy as np

from .nlp import solve_continuous
from .reference import reference_optimum
from ..dp.discretisation import discretise
from ..dp.ratio_treatment import ratio_treatment
from ..dp.grid import Grid, load_grid
from ..mission.scenario import load_scenario
from ..base.progress import progress_bar
from ..dp.solver import SolverSettings, solve

__all__ = ["refined_grids", "convergence_study", "plot_convergence"]


def refined_grids(base: Grid, factors=(0.5, 1, 2, 4)) -> list[Grid]:
    """``base`` with speed and SoC steps divided by each factor (:meth:`~dp_hev.dp.grid.Grid.refined`)."""
    return [base.refined(f) for f in factors]


def convergence_study(scenario: str, transmission: str | None = None, ratio_mode: str | None = None,
                      factors=(0.5, 1, 2, 4), base: Grid | None = None, progress: bool = False) -> list[dict]:
    """Rows ``{grid, stages, speed_step, soc_step, dp_fuel_g, dp_fuel_at_target_g, fuel_error_estimate_g,
    bracket_holds, continuous_fuel_g (the reference), continuous_dp_stages_fuel_g, gap_pct, dp_wall_s, ...}``.

    ``gap_pct`` is the DP's fuel above the reference; ``reference`` (the same dict in every row) its summary.
    """
    sc = load_scenario(scenario, transmission=transmission)
    mode = ratio_treatment(sc.transmission, ratio_mode).mode
    rows = []
    grids = refined_grids(base or load_grid("legacy"), factors)
    bar = progress_bar(total=len(grids), desc=f"convergence {sc.name}", unit="grid") if progress else None
    bars = progress_bar if progress else None
    ref = None
    for g in reversed(grids):          # the finest first: the best warm start for the reference
        t0 = time.perf_counter()
        sol = solve(sc, g, SolverSettings(ratio_mode=mode), progress=progress)
        t_dp = time.perf_counter() - t0
        if ref is None:
            ref = reference_optimum(sc, sol.trajectory, mode, progress=bars).summary()
        # the continuous problem of the row's own stages (a repaired solve keeps the free relaxation's discretisation)
        disc = sol.disc if sol.disc.ratio_mode == mode else discretise(sc, g, mode)
        cs = solve_continuous(sc, disc, sol.trajectory, trip_time_s=sc.trip_time_s, progress=bars)
        s = sol.summary
        lower = s.get("fuel_lower_estimate_g")
        rows.append({"grid": g.name, "stages": int(disc.n_stages), "distance_step_m": g.distance_step_m,
                     "speed_step_m_per_s": g.speed_step_m_per_s, "soc_step": g.soc_step, "dp_fuel_g": s["fuel_g"],
                     "dp_fuel_at_target_g": s.get("fuel_at_target_trip_time_g", s["fuel_g"]),
                     "fuel_error_estimate_g": s.get("fuel_error_estimate_g"), "fuel_lower_estimate_g": lower,
                     "bracket_holds": None if lower is None else bool(lower <= ref["fuel_g"]),
                     "continuous_fuel_g": ref["fuel_g"], "continuous_dp_stages_fuel_g": cs.summary["fuel_g"],
                     "gap_pct": (s["fuel_g"] / ref["fuel_g"] - 1) * 100, "dp_wall_s": t_dp,
                     "continuous_wall_s": cs.summary["wall_time_s"], "ipopt_status": cs.summary["ipopt_status"],
                     "reference": ref})
        del sol
        if bar is not None:
            bar.set_postfix_str(f"{g.name}: gap {rows[-1]['gap_pct']:+.3f} %")
            bar.update(1)
    if bar is not None:
        bar.close()
    return rows[::-1]


def plot_convergence(rows_by_case: dict):
    """Log-log plot of the DP's gap to the continuous optimum against the speed step.

    Parameters
    ----------
    rows_by_case : dict of {label: rows of :func:`convergence_study`}
    """
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 4.2), constrained_layout=True)
    for label, rows in rows_by_case.items():
        h = np.array([r["speed_step_m_per_s"] for r in rows])
        gap = np.array([r["gap_pct"] for r in rows])
        ax.loglog(h, np.maximum(gap, 1e-3), "o-", label=label)
    ax.set_xlabel("speed step [m/s] (SoC step proportional)")
    ax.set_ylabel("DP fuel above the continuous optimum [%]")
    ax.set_title("DP convergence to the continuous reference (own mesh)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return fig
