"""Figures. matplotlib is imported only inside these functions; each takes an optional ``ax``."""

from __future__ import annotations


__all__ = ["plot_motor_map", "plot_trajectories"]


def plot_motor_map(ds, ax=None, points=None):
    """Contour plot of the motor efficiency map with its torque-limit curves.

    Parameters
    ----------
    ds : xarray.Dataset
        From :func:`dp_hev.model.motor_map.motor_efficiency_map`.
    points : (speed, torque) arrays, optional
        Operating points to overlay.
    """
    import matplotlib.pyplot as plt
    if ax is None:
        _, ax = plt.subplots(figsize=(7, 5), constrained_layout=True)
    eff = ds.efficiency.values.T
    levels = [0.5, 0.6, 0.7, 0.8, 0.85, 0.88, 0.9, 0.92, 0.94, 0.95, 0.96]
    cf = ax.contourf(ds.speed.values, ds.torque.values, eff, levels=[0.0] + levels + [1.0], cmap="viridis")
    cs = ax.contour(ds.speed.values, ds.torque.values, eff, levels=levels, colors="k", linewidths=0.5)
    ax.clabel(cs, fmt="%.2f", fontsize=7)
    ax.plot(ds.speed.values, ds.torque_max.values, "r-", lw=1.5, label="current/voltage limit")
    ax.plot(ds.speed.values, ds.torque_min.values, "r-", lw=1.5)
    ax.axhline(0.0, color="0.3", lw=0.5)
    if points is not None:
        ax.plot(points[0], points[1], "o", ms=3.5, color="w", mec="k", mew=0.5, label="operating points")
    ax.set_xlabel(f"{ds.speed.attrs['long_name']} [{ds.speed.attrs['units']}]")
    ax.set_ylabel(f"{ds.torque.attrs['long_name']} [{ds.torque.attrs['units']}]")
    ax.set_title("PMS motor efficiency (motoring > 0, generating < 0)")
    ax.figure.colorbar(cf, ax=ax, label="efficiency [-]")
    ax.legend(loc="upper right", fontsize=8)
    return ax


def plot_trajectories(trajectories: dict, title: str = ""):
    """Overlay speed, SoC, ratio and the generator / battery / brake powers of several trajectories.

    Parameters
    ----------
    trajectories : dict of {label: xarray.Dataset}
        Trajectory Datasets (DP rollout, continuous optimum, a controller) on the same route.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(3, 2, figsize=(12, 8), sharex=True, constrained_layout=True)
    panels = [("speed", "speed [km/h]", 3.6), ("soc", "SoC [-]", 1.0), ("ratio", "transmission ratio [-]", 1.0),
              ("generator_power", "generator power [kW]", 1e-3), ("battery_power", "battery power at DC link [kW]", 1e-3),
              ("brake_power", "brake power [kW]", 1e-3)]
    styles = ["-", "--", ":", "-."]
    for ax, (name, label, scale) in zip(axes.flat, panels):
        for i, (lab, tr) in enumerate(trajectories.items()):
            x = tr.distance if tr[name].dims == ("distance",) else tr.segment
            ax.plot(x.values, tr[name].values * scale, styles[i % 4], lw=1.2, label=lab)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("distance [m]")
    if title:
        fig.suptitle(title)
    return fig
