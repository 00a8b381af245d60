"""The paper's figures (its Figs. 3-8, plus the CVT-efficiency sensitivity) from stored results.

Every function takes xarray objects (trajectories, sweep Datasets), draws into a new figure and returns
it; matplotlib is imported only inside the functions (callers pick the backend). Colours: FT blue,
CVT orange throughout.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from ..analysis.drive_phases import PHASES, classify_phases
from ..dp.trajectory import LOSS_COMPONENTS

__all__ = ["fig_ratio_sweep", "fig_speed_phases", "fig_route_curvature", "fig_ft_vs_cvt",
           "fig_motor_operating_points", "fig_energy_losses", "fig_cvt_efficiency"]

_FT, _CVT = "tab:blue", "tab:orange"
_PHASE_COLOURS = {"accelerate": "tab:red", "cruise": "tab:green", "coast": "tab:cyan", "brake": "tab:purple"}


def _figure(nrows=1, ncols=1, **kw):
    import matplotlib.pyplot as plt
    return plt.subplots(nrows, ncols, constrained_layout=True, **kw)


def fig_ratio_sweep(sweep: xr.Dataset, optimum: float, paper_optimum: float):
    """Fuel vs FT ratio on the straight (paper Fig. 3).

    Parameters
    ----------
    sweep : xarray.Dataset
        ``fuel_g`` (g), ``fuel_economy_km_per_L`` and (optional) ``fuel_error_estimate_g`` (g) on
        dimension ``ratio``; the error estimate is drawn as a band below the curve.
    optimum, paper_optimum : float
        dp_hev's fitted optimal ratio and the paper's (5.44), drawn as vertical lines.
    """
    fig, ax = _figure(figsize=(6.5, 4))
    ok = np.isfinite(sweep.fuel_g.values)
    ax.plot(sweep.ratio.values[ok], sweep.fuel_g.values[ok], "o-", color=_FT, ms=4, label="DP optimum per ratio")
    if "fuel_error_estimate_g" in sweep:
        err = sweep.fuel_error_estimate_g.values
        band = ok & np.isfinite(err)
        if band.any():
            ax.fill_between(sweep.ratio.values[band], (sweep.fuel_g.values - err)[band], sweep.fuel_g.values[band],
                            color=_FT, alpha=0.18, lw=0, label="DP error estimate (band: estimated range of the optimum)")
    ax.axvline(optimum, color="k", ls="--", lw=1, label=f"dp_hev optimum {optimum:.2f}")
    ax.axvline(paper_optimum, color="0.5", ls=":", lw=1.5, label=f"paper optimum {paper_optimum:.2f}")
    ax.set_xlabel("FT ratio Nf [-]")
    ax.set_ylabel("fuel over the 1 km straight [g]")
    ax.set_title("FT ratio sweep, straight 1 km, 50 km/h average")
    ax2 = ax.secondary_yaxis("right", functions=(lambda g: 1.0 / np.maximum(g, 1e-9) * 750.0,
                                                 lambda e: 750.0 / np.maximum(e, 1e-9)))
    ax2.set_ylabel("fuel economy [km/L]")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def fig_speed_phases(traj: xr.Dataset, title: str):
    """Speed profile with its pulse-and-glide phases shaded (paper Fig. 4)."""
    fig, (ax, axp) = _figure(2, 1, figsize=(7, 5), sharex=True, height_ratios=[3, 1])
    s = traj.distance.values
    ax.plot(s, traj.speed.values * 3.6, color=_FT, lw=1.5)
    if "speed_limit" in traj:
        ax.step(traj.segment.values, traj.speed_limit.values * 3.6, where="mid", color="k", lw=0.8, ls="--",
                label="speed limit")
    code = classify_phases(traj).values
    for i, name in enumerate(PHASES):
        m = code == i
        for a, b in zip(s[:-1][m], s[1:][m]):
            ax.axvspan(a, b, color=_PHASE_COLOURS[name], alpha=0.15, lw=0)
        axp.bar(traj.segment.values[m], np.ones(m.sum()), width=np.diff(s)[m], color=_PHASE_COLOURS[name],
                label=name)
    ax.set_ylabel("speed [km/h]")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower center")
    axp.set_yticks([])
    axp.set_xlabel("distance [m]")
    axp.legend(fontsize=7, ncol=4, loc="upper center", bbox_to_anchor=(0.5, -0.6))
    return fig


def fig_route_curvature(x_m, y_m, curvature_per_m, title: str):
    """The route coloured by |curvature| (paper Fig. 5).

    Parameters
    ----------
    x_m, y_m, curvature_per_m : ndarray, shape (n,)
        Smoothed centre line (m) and its signed curvature (1/m).
    """
    from matplotlib.collections import LineCollection
    fig, ax = _figure(figsize=(6.5, 5.5))
    pts = np.column_stack([x_m, y_m]).reshape(-1, 1, 2)
    segs = np.concatenate([pts[:-1], pts[1:]], axis=1)
    k = np.abs(0.5 * (curvature_per_m[1:] + curvature_per_m[:-1]))
    lc = LineCollection(segs, array=k, cmap="plasma", linewidths=3)
    ax.add_collection(lc)
    ax.plot(x_m[0], y_m[0], "go", label="start")
    ax.plot(x_m[-1], y_m[-1], "rs", label="end")
    ax.set_aspect("equal")
    ax.autoscale()
    fig.colorbar(lc, ax=ax, label="|curvature| [1/m]")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_title(title)
    ax.legend(fontsize=8)
    return fig


def fig_ft_vs_cvt(ft: xr.Dataset, cvt: xr.Dataset, title: str):
    """FT vs CVT speed profiles, and the CVT ratio along the route (paper Fig. 6)."""
    fig, (a1, a2) = _figure(2, 1, figsize=(8, 6), sharex=True)
    a1.plot(ft.distance.values, ft.speed.values * 3.6, color=_FT, label="FT")
    a1.plot(cvt.distance.values, cvt.speed.values * 3.6, color=_CVT, label="CVT")
    a1.step(ft.segment.values, ft.speed_limit.values * 3.6, where="mid", color="k", lw=0.8, ls="--",
            label="speed limit")
    a1.set_ylabel("speed [km/h]")
    a1.set_title(title)
    a1.legend(fontsize=8)
    a1.grid(alpha=0.3)
    a2.plot(cvt.segment.values, cvt.ratio.values, color=_CVT, label="CVT ratio")
    a2.axhline(float(ft.ratio.values[0]), color=_FT, ls="--", label="FT ratio")
    a2.set_ylabel("transmission ratio [-]")
    a2.set_xlabel("distance [m]")
    a2.legend(fontsize=8)
    a2.grid(alpha=0.3)
    return fig


def fig_motor_operating_points(motor_map: xr.Dataset, ft: xr.Dataset, cvt: xr.Dataset):
    """Motor operating points over the efficiency map, and the distribution of motor efficiency
    weighted by time (paper Fig. 7)."""
    from ..analysis.plotting import plot_motor_map
    fig, axes = _figure(1, 3, figsize=(16, 4.8), width_ratios=[1.2, 1.2, 1])
    for ax, traj, name in ((axes[0], ft, "FT"), (axes[1], cvt, "CVT")):
        plot_motor_map(motor_map, ax=ax, points=(traj.motor_speed.values, traj.motor_torque.values))
        ax.set_title(f"{name}: motor operating points")
    ax = axes[2]
    bins = np.linspace(0.5, 1.0, 51)
    for traj, name, col in ((ft, "FT", _FT), (cvt, "CVT", _CVT)):
        eff = traj.motor_efficiency.values
        ok = np.isfinite(eff)
        ax.hist(eff[ok], bins=bins, weights=traj.stage_time.values[ok], alpha=0.6, color=col,
                label=f"{name} (median {np.median(eff[ok]):.3f})")
    ax.set_xlabel("motor efficiency [-]")
    ax.set_ylabel("time [s]")
    ax.set_title("distribution of motor efficiency")
    ax.legend(fontsize=8)
    return fig


def fig_energy_losses(ft: xr.Dataset, cvt: xr.Dataset, title: str):
    """Energy losses over the trip per component, FT vs CVT (paper Fig. 8)."""
    fig, ax = _figure(figsize=(8, 4.5))
    comps = [c for c in LOSS_COMPONENTS if c != "primary"]
    x = np.arange(len(comps))
    for off, traj, name, col in ((-0.2, ft, "FT", _FT), (0.2, cvt, "CVT", _CVT)):
        ax.bar(x + off, [float(traj[f"loss_{c}"].sum()) / 1e3 for c in comps], width=0.4, color=col, label=name)
    ax.set_xticks(x, comps, rotation=30)
    ax.set_ylabel("energy loss over the trip [kJ]")
    ax.set_title(title + " (the primary conversion loss, ~2/3 of the fuel energy, is left out)")
    ax.legend()
    ax.grid(alpha=0.3, axis="y")
    return fig


def fig_cvt_efficiency(sens: xr.Dataset, ft_economy: float, break_even: float | None):
    """CVT fuel economy vs CVT efficiency against the FT result (sensitivity study).

    Parameters
    ----------
    sens : xarray.Dataset
        ``fuel_economy_km_per_L`` on dimension ``cvt_efficiency``.
    ft_economy : float
        The FT economy, km/L.
    break_even : float or None
        The interpolated break-even efficiency.
    """
    fig, ax = _figure(figsize=(6.5, 4))
    ax.plot(sens.cvt_efficiency.values, sens.fuel_economy_km_per_L.values, "o-", color=_CVT,
            label="CVT (ratio free per stage)")
    ax.axhline(ft_economy, color=_FT, ls="--", label=f"FT {ft_economy:.2f} km/L")
    if break_even is not None:
        ax.axvline(break_even, color="k", ls=":", label=f"break-even {break_even:.3f}")
    ax.axvline(0.90, color="0.6", ls="-.", lw=1, label="paper's break-even ~0.90")
    ax.set_xlabel("CVT efficiency [-]")
    ax.set_ylabel("fuel economy [km/L]")
    ax.set_title("CVT efficiency sensitivity, rural route")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return fig
