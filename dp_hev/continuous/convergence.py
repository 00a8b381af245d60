"""Convergence study: DP fuel on a sequence of refined grids against the continuous optimum.

The grids are a base grid (default: ``legacy``, the plain DP) with its speed and SoC steps divided by 1, 2, 4, ... (the stage length
is kept, so the continuous optimum of the transcription is the same for all of them: the gap measures
the DP's quantisation error alone). Each DP run is compared with the continuous optimum solved on its
stages, warm-started from it, with its trip time and final SoC imposed.
"""

from __future__ import annotations

import time

import numpy as np

from .nlp import solve_continuous
from ..dp.discretisation import default_ratio_mode, discretise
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
    """Rows ``{speed_step, soc_step, dp_fuel_g, continuous_fuel_g, gap_pct, dp_wall_s, ipopt_status}``.

    The continuous optimum of every row is the same problem up to the DP's slightly different trip
    time (within its 0.2 % tolerance) and final SoC, both imposed; its spread across rows is reported.
    """
    sc = load_scenario(scenario, transmission=transmission)
    mode = ratio_mode or default_ratio_mode(sc.transmission)
    rows = []
    grids = refined_grids(base or load_grid("legacy"), factors)
    bar = progress_bar(total=len(grids), desc=f"convergence {sc.name}", unit="grid") if progress else None
    for g in grids:
        t0 = time.perf_counter()
        sol = solve(sc, g, SolverSettings(ratio_mode=mode), progress=progress)
        t_dp = time.perf_counter() - t0
        # a state-mode solve by relaxation and repair keeps the relaxation's (free-ratio) discretisation
        disc = sol.disc if sol.disc.ratio_mode == mode else discretise(sc, g, mode)
        cs = solve_continuous(sc, disc, sol.trajectory, trip_time_s=sol.summary["trip_time_s"],
                              soc_final=sol.summary["soc_final"], progress=progress_bar if progress else None)
        rows.append({"grid": g.name, "distance_step_m": g.distance_step_m, "speed_step_m_per_s": g.speed_step_m_per_s,
                     "soc_step": g.soc_step, "dp_fuel_g": sol.summary["fuel_g"],
                     "continuous_fuel_g": cs.summary["fuel_g"],
                     "gap_pct": (sol.summary["fuel_g"] / cs.summary["fuel_g"] - 1) * 100, "dp_wall_s": t_dp,
                     "continuous_wall_s": cs.summary["wall_time_s"], "ipopt_status": cs.summary["ipopt_status"]})
        del sol
        if bar is not None:
            bar.set_postfix_str(f"{g.name}: gap {rows[-1]['gap_pct']:+.3f} %")
            bar.update(1)
    if bar is not None:
        bar.close()
    return rows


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
    ax.set_title("DP convergence to the continuous optimum (20 m stages)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return fig
