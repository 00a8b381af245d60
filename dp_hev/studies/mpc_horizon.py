"""The DP-based MPC's gap to the DP baseline against its preview horizon (a figure of issue #14)."""

from __future__ import annotations

import time

from ..closed_loop.episode import run_episode
from ..closed_loop.suite import SUITES, baseline_of_record, make_stepper
from ..controllers.mpc import DpMpc
from ..dp.grid import Grid

__all__ = ["mpc_horizon_study", "plot_mpc_horizon"]


def mpc_horizon_study(case: str = "rural-ft", grid: Grid | str = "coarse",
                      horizons=(5, 10, 25, 50, 100, 200, None)) -> dict:
    """Score :class:`DpMpc` with each horizon (stages; ``None`` = the whole mission) on a suite case.

    Each horizon replans every ``max(1, H // 10)`` stages. Returns ``{"case", "grid", "ds_m" (the mean stage length), "baseline_fuel_g",
    "baseline_error_g", "rows": [{horizon_stages, horizon_m, fuel_g, gap_pct, soc_corrected_gap_pct, soc_final,
    wall_time_s}]}``.
    """
    c = {x.name: x for x in SUITES["standard"]}[case]
    base = baseline_of_record(c, grid)           # "record", a grid name or path, or a Grid
    g = base.grid
    st = make_stepper(c, g, base)
    # graded stages (short at launches and stops): a horizon in metres is its stages times the mean length
    ds = float(st.disc.stage_length_m.mean()) if c.kind == "route" else float("nan")
    rows = []
    for h in horizons:
        H = st.K if h is None else int(h)
        t0 = time.perf_counter()
        ep = run_episode(DpMpc(horizon=H, replan_every=max(1, H // 10)), make_stepper(c, g, base), case)
        s, bf = ep.summary, base.summary["fuel_g"]
        rows.append({"horizon_stages": H, "horizon_m": H * ds, "fuel_g": s["fuel_g"], "gap_pct": (s["fuel_g"] / bf - 1) * 100,
                     "soc_corrected_gap_pct": (s["fuel_soc_corrected_g"] / bf - 1) * 100, "soc_final": s["soc_final"],
                     "wall_time_s": time.perf_counter() - t0})
    return {"case": case, "grid": g.name, "ds_m": ds, "baseline_fuel_g": base.summary["fuel_g"],
            "baseline_error_g": base.summary.get("fuel_error_estimate_g"), "rows": rows}


def plot_mpc_horizon(study: dict, ax=None):
    """Gap (raw and SoC-corrected) against the horizon, with the baseline's error estimate as a band."""
    import matplotlib.pyplot as plt
    if ax is None:
        _, ax = plt.subplots(figsize=(7, 4), constrained_layout=True)
    rows = study["rows"]
    x = [r["horizon_stages"] for r in rows]
    ax.plot(x, [r["soc_corrected_gap_pct"] for r in rows], "o-", label="SoC-corrected gap")
    ax.plot(x, [r["gap_pct"] for r in rows], "s--", alpha=0.6, label="raw fuel gap")
    err = study["baseline_error_g"]
    if err:
        e = err / study["baseline_fuel_g"] * 100
        ax.axhspan(-e, e, color="0.85", label="baseline error estimate")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xscale("log")
    ax.set_xlabel(f"MPC horizon [stages, {study['ds_m']:.1f} m on average]" if study["ds_m"] == study["ds_m"] else "MPC horizon [steps]")
    ax.set_ylabel("gap to the DP baseline [%]")
    ax.set_title(f"DP-based MPC on {study['case']}, grid {study['grid']}")
    ax.legend()
    return ax
