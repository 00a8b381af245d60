"""Figures. matplotlib is imported only inside these functions; each takes an optional ``ax``."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

__all__ = ["save_figure", "plot_motor_map", "plot_trajectories", "plot_runs", "plot_front", "plot_route_map", "plot_fuel_line",
           "plot_engine_map", "plot_battery", "plot_battery_table", "run_axis"]



def save_figure(fig, path, dpi: int = 120) -> Path:
    """Write ``fig`` to ``path`` (its suffix picks the format) through a temporary sibling renamed into place, so an
    interrupted write leaves no half-written figure; the figure is closed."""
    import matplotlib.pyplot as plt
    from ..base.zarr_io import temporary_sibling
    path = Path(path)
    tmp = temporary_sibling(path).with_suffix(path.suffix)
    try:
        fig.savefig(tmp, dpi=dpi)
        os.replace(tmp, path)
    finally:
        plt.close(fig)
        if tmp.exists():
            tmp.unlink()
    return path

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
    # start/stop: shade where each trajectory's engine is stopped, on the generator panel
    ax_g = axes.flat[3]
    for i, (lab, tr) in enumerate(trajectories.items()):
        if "engine_on" in tr and "distance" in tr.dims and bool((tr.engine_on == 0).any()):
            off = np.concatenate([tr.engine_on.values == 0, [False]])
            ax_g.fill_between(tr.distance.values, 0, 1, where=off, step="post", alpha=0.15, color=f"C{i}",
                              transform=ax_g.get_xaxis_transform(), label=f"engine stopped ({lab})")
            ax_g.legend(fontsize=8)
    axes[0, 0].legend(fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("distance [m]")
    if title:
        fig.suptitle(title)
    return fig


def plot_route_map(route, trajectories: dict, stops=(), title: str = ""):
    """A road map coloured by the optimal speed, and the speed profiles with the legal limit.

    Parameters
    ----------
    route : dp_hev.mission.route.Route
        The road (``x_m``, ``y_m`` on ``s_m``).
    trajectories : dict of label -> xarray.Dataset
        Rollouts on this route (``speed`` on ``distance``, ``speed_limit`` on ``segment``); the first colours the
        map.
    stops : sequence of dp_hev.mission.scenario.Stop, optional
        Marked on the map and the profile.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection
    import numpy as np

    fig, (ax_map, ax_v) = plt.subplots(1, 2, figsize=(12, 4.8), constrained_layout=True,
                                       gridspec_kw={"width_ratios": [1, 1.4]})
    first = next(iter(trajectories.values()))
    v = np.interp(route.s_m, first.distance.values, first.speed.values) * 3.6
    pts = np.column_stack([route.x_m, route.y_m]).reshape(-1, 1, 2)
    lc = LineCollection(np.concatenate([pts[:-1], pts[1:]], axis=1), cmap="viridis", linewidths=3)
    lc.set_array(0.5 * (v[:-1] + v[1:]))
    ax_map.add_collection(lc)
    ax_map.autoscale()
    ax_map.set_aspect("equal")
    fig.colorbar(lc, ax=ax_map, label=f"speed [km/h] ({next(iter(trajectories))})", shrink=0.8)
    ax_map.plot(route.x_m[0], route.y_m[0], "go", ms=7, label="start")
    ax_map.plot(route.x_m[-1], route.y_m[-1], "rs", ms=7, label="end")
    for st in stops:
        ax_map.plot(np.interp(st.distance_m, route.s_m, route.x_m), np.interp(st.distance_m, route.s_m, route.y_m),
                    "kX", ms=8)
    ax_map.set_xlabel("east [m]")
    ax_map.set_ylabel("north [m]")
    ax_map.legend(loc="best", fontsize=8)
    for label, tr in trajectories.items():
        ax_v.plot(tr.distance.values, tr.speed.values * 3.6, lw=1.2, label=label)
    ax_v.step(first.segment.values, first.speed_limit.values * 3.6, where="mid", color="k", lw=0.8, ls="--",
              label="legal limit")
    for st in stops:
        ax_v.axvline(st.distance_m, color="0.5", lw=0.8, ls=":")
    ax_v.set_xlabel("distance [m]")
    ax_v.set_ylabel("speed [km/h]")
    ax_v.legend(loc="lower center", fontsize=8, ncol=len(trajectories) + 1)
    if title:
        fig.suptitle(title)
    return fig


def plot_fuel_line(params, ax=None, points=None):
    """The engine-generator's fuel rate against its electrical output power (the paper's operating line).

    Parameters
    ----------
    params : dp_hev.model.parameters.ParameterSet
    points : (generator power W, fuel rate kg/s) arrays, optional
        Operating points of a run to overlay.
    """
    import matplotlib.pyplot as plt
    from ..model.powertrain import fuel_rate
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 4), constrained_layout=True)
    c = params.kernel_constants("ft")
    pg = np.union1d(np.linspace(0.0, c.pg_max_W, 101), c.fuel_pg_W)    # a table's own points (its kinks) too
    q = np.array([fuel_rate(p, c) for p in pg])           # the kernel's own function, point by point
    model = params.primary_source.model
    label = {"linear": "fuel rate (engine running)", "table": "operating line (table)",
             "map": "least-fuel line of the engine map"}[model]
    ax.plot(pg / 1e3, q * 1e3, "k-", lw=1.5, label=label)
    if points is not None:
        ax.plot(np.asarray(points[0]) / 1e3, np.asarray(points[1]) * 1e3, "o", ms=3, color="tab:orange",
                label="operating points")
    ax.set_xlabel("generator power Pg [kW]")
    ax.set_ylabel("fuel rate [g/s]")
    ax.set_title(f"{params.name}: engine-generator")
    ax.legend(fontsize=8)
    return ax


def plot_engine_map(params, ax=None, power_points=None):
    """The engine map of a ``model = "map"`` parameter set: the engine's efficiency (fuel power to shaft power)
    over speed x torque, its full-load torque and the least-fuel operating line derived from it (docs/model.md §7).

    Parameters
    ----------
    params : dp_hev.model.parameters.ParameterSet
        With ``primary_source.model == "map"``.
    power_points : array_like, optional
        A run's generator powers (W, one per stage): drawn at the engine speed and torque the line runs them at
        (stages with the engine stopped or idling at zero power are left out).
    """
    import matplotlib.pyplot as plt
    from ..model.fuel_maps import bilinear
    ps = params.primary_source
    em = ps.engine_map
    if ax is None:
        _, ax = plt.subplots(figsize=(6.5, 4.5), constrained_layout=True)
    ws, ts, fuel = em.fuel_grid()
    w = np.linspace(ws[0], ws[-1], 200)
    tmax = np.interp(w, ws, np.asarray(em.torque_max_N_m))
    t = np.linspace(max(ts[0], 0.0), ts[-1], 150)
    W, T = np.meshgrid(w, t, indexing="ij")
    q = bilinear(ws, ts, fuel, W, T)
    with np.errstate(divide="ignore", invalid="ignore"):
        eff = np.where((T > 0) & (T <= tmax[:, None]), W * T / (q * ps.fuel_heating_value_J_per_kg), np.nan)
    cs = ax.contourf(W * 30 / np.pi, T, eff, levels=12, cmap="viridis")
    plt.colorbar(cs, ax=ax, label="engine efficiency (shaft power / fuel power, QHV)")
    ax.plot(w * 30 / np.pi, tmax, "k-", lw=1.5, label="full-load torque")
    line = ps.derived_line()
    keep = line.electrical_power_W <= ps.generator_power_max_W
    ax.plot(line.speed_rad_per_s[keep] * 30 / np.pi, line.torque_N_m[keep], "r.-", ms=3, lw=1,
            label="least-fuel operating line")
    if power_points is not None:
        pg = np.asarray(power_points, float)
        pg = pg[np.isfinite(pg) & (pg > 0)]
        # the line's speed and torque at each power (linear between its points, as its fuel is)
        ws_run = np.interp(pg, line.electrical_power_W, line.speed_rad_per_s)
        ts_run = np.interp(pg, line.electrical_power_W, line.torque_N_m)
        ax.plot(ws_run * 30 / np.pi, ts_run, "o", ms=4, mfc="none", color="tab:orange", label="run's operating points")
    ax.set_xlabel("engine speed [rpm]")
    ax.set_ylabel("engine torque [N m]")
    ax.set_title(f"{params.name}: engine map")
    ax.legend(fontsize=8, loc="lower right")
    return ax


def plot_battery(params, ax=None, points=None):
    """The battery's power at the DC link against its current, within the C-rate limits (with a battery table,
    at the SoC window's ends and middle).

    Parameters
    ----------
    params : dp_hev.model.parameters.ParameterSet
    points : (battery current A, DC-link battery power W) arrays, optional
        Operating points of a run to overlay.
    """
    import matplotlib.pyplot as plt
    from ..model.powertrain import battery_low_side_power, dcdc_link_power
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 4), constrained_layout=True)
    c = params.kernel_constants("ft")
    b = params.battery
    ib = np.linspace(c.ib_min_A, c.ib_max_A, 121)
    socs = [c.soc_ref] if b.table is None else [b.soc_min, c.soc_ref, b.soc_max]
    for n, soc in enumerate(socs):
        pbl = np.array([battery_low_side_power(i, soc, c) for i in ib])
        pb = np.array([dcdc_link_power(p, c) for p in pbl])
        at = "" if b.table is None else f" at SoC {soc:.2f}"
        ax.plot(ib, pbl / 1e3, "--", color=f"C{n}" if b.table is not None else "k", lw=1,
                label=f"terminal power Pbl{at}")
        ax.plot(ib, pb / 1e3, "-", color=f"C{n}" if b.table is not None else "k", lw=1.5,
                label=f"at the DC link Pb (through the DC/DC){at}")
    if points is not None:
        ax.plot(points[0], np.asarray(points[1]) / 1e3, "o", ms=3, color="tab:orange", label="operating points")
    ax.axhline(0.0, color="0.3", lw=0.5)
    ax.axvline(0.0, color="0.3", lw=0.5)
    ax.set_xlabel("battery current [A] (discharge > 0)")
    ax.set_ylabel("power [kW]")
    ax.set_title(f"{params.name}: battery (C-rate limits at the ends)")
    ax.legend(fontsize=8)
    return ax


def run_axis(traj, name: str, x: str):
    """The x values of trajectory variable ``name`` on the axis ``x`` ("distance" or "time"): the points or the
    interval midpoints. A route trajectory (dims distance/segment) has both axes (its ``time`` is a variable over the
    points); a drive cycle's (time/step) has only time.

    Raises
    ------
    ValueError
        ``x = "distance"`` for a drive-cycle trajectory.
    """
    dims = traj[name].dims
    if "distance" in traj.dims:
        if x == "distance":
            return (traj.distance if dims == ("distance",) else traj.segment).values
        t = np.asarray(traj["time"].values, float)
        return t if dims == ("distance",) else 0.5 * (t[:-1] + t[1:])
    if x == "distance":
        raise ValueError("a drive-cycle trajectory has no distance axis; use x = 'time'")
    return (traj.time if dims == ("time",) else traj.step).values


def plot_battery_table(params, ax=None, socs=None):
    """A battery table's open-circuit voltage (left axis) and resistances (right axis) over SoC, the SoC window
    shaded (docs/model.md §9).

    Parameters
    ----------
    params : dp_hev.model.parameters.ParameterSet with ``battery.model = "table"``
    socs : array, optional
        SoC of a run's stages (a histogram strip along the bottom shows where the run was).
    """
    import matplotlib.pyplot as plt
    b = params.battery
    if b.table is None:
        raise ValueError("plot_battery_table: the parameter set's battery is not a table")
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 4), constrained_layout=True)
    s = np.linspace(b.table.soc[0], b.table.soc[-1], 201)
    voc, r_dis, r_chg = b.table.at(s)
    ax.plot(s, voc, "k-", lw=1.5, label="open-circuit voltage")
    ax.plot(b.table.soc, b.table.at(b.table.soc)[0], "k.", ms=5)
    ax.axvspan(b.soc_min, b.soc_max, color="0.9", zorder=0, label="SoC window")
    ax.set_xlabel("state of charge [-]")
    ax.set_ylabel("open-circuit voltage [V]")
    r = ax.twinx()
    r.plot(s, r_dis * 1e3, "-", color="tab:red", lw=1.2, label="discharge resistance")
    r.plot(s, r_chg * 1e3, "--", color="tab:blue", lw=1.2, label="charge resistance")
    r.set_ylabel("resistance [mohm]")
    if socs is not None:
        ax.plot(np.asarray(socs, float), np.full(np.size(socs), ax.get_ylim()[0]), "|", color="tab:orange",
                ms=8, label="run's SoC")
    lines = ax.get_legend_handles_labels()
    more = r.get_legend_handles_labels()
    ax.legend(lines[0] + more[0], lines[1] + more[1], fontsize=8, loc="best")
    ax.set_title(f"{params.name}: battery table")
    return ax


def plot_runs(trajectories: dict, x: str = "distance", motor_map=None, title: str = ""):
    """The figure of one or several runs: speed (and the route's limit), SoC, ratio, generator / battery / brake
    powers against distance or time, and (``motor_map``) the first run's motor operating points on the map.

    Parameters
    ----------
    trajectories : dict of {label: xarray.Dataset}
        Route or drive-cycle trajectories (mixed on ``x = "time"``); a variable a trajectory lacks is left out.
    x : {"distance", "time"}
    motor_map : xarray.Dataset, optional
        :func:`dp_hev.model.motor_map.motor_efficiency_map` of the first run's vehicle.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt
    rows = 4 if motor_map is not None else 3
    fig = plt.figure(figsize=(12, 3 * rows), constrained_layout=True)
    grid = fig.add_gridspec(rows, 2)
    panels = [("speed", "speed [km/h]", 3.6), ("soc", "SoC [-]", 1.0), ("ratio", "transmission ratio [-]", 1.0),
              ("generator_power", "generator power [kW]", 1e-3), ("battery_power", "battery power at DC link [kW]", 1e-3),
              ("brake_power", "brake power [kW]", 1e-3)]
    axes = [fig.add_subplot(grid[i // 2, i % 2]) for i in range(6)]
    for ax in axes[1:]:
        ax.sharex(axes[0])
    styles = ["-", "--", ":", "-."]
    for ax, (name, label, scale) in zip(axes, panels):
        for i, (lab, tr) in enumerate(trajectories.items()):
            if name not in tr:
                continue
            ax.plot(run_axis(tr, name, x), tr[name].values * scale, styles[i % 4], color=f"C{i}", lw=1.2, label=lab)
            if name == "speed" and "speed_limit" in tr:
                ax.step(run_axis(tr, "speed_limit", x), tr.speed_limit.values * scale, where="mid", color=f"C{i}",
                        lw=0.8, alpha=0.5, label=f"speed limit ({lab})")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    for ax in axes[-2:]:
        ax.set_xlabel("distance [m]" if x == "distance" else "time [s]")
    if motor_map is not None:
        first = next(iter(trajectories.values()))
        points = ((first.motor_speed.values, first.motor_torque.values)
                  if "motor_speed" in first and "motor_torque" in first else None)
        plot_motor_map(motor_map, ax=fig.add_subplot(grid[3, :]), points=points)
    if title:
        fig.suptitle(title)
    return fig


def plot_front(fronts: dict, ax=None, title: str = ""):
    """The fuel-time front(s): each point's fuel ``F`` and its bracket ``[F - E, F]`` against the target trip time,
    the target average speed on the top axis.

    Parameters
    ----------
    fronts : dict of {label: xarray.Dataset}
        :func:`dp_hev.studies.front.front_dataset` results (dimension ``point``); failed points are left out.
    ax : matplotlib Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt
    if ax is None:
        fig, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
    else:
        fig = ax.figure
    length_m = None
    for i, (label, fr) in enumerate(fronts.items()):
        ok = fr.status.values == 0
        t = fr.target_trip_time_s.values[ok]
        fuel, lower = fr.fuel_g.values[ok], fr.fuel_lower_estimate_g.values[ok]
        tag = f" ({label})" if len(fronts) > 1 else ""
        ax.fill_between(t, lower, fuel, color=f"C{i}", alpha=0.25, lw=0, label=f"bracket [F - E, F]{tag}")
        ax.plot(t, fuel, "o-", color=f"C{i}", lw=1.2, ms=4, label=f"DP fuel F{tag}")
        length_m = fr.attrs.get("route_length_m", length_m)
    ax.set_xlabel("target trip time [s]")
    ax.set_ylabel("fuel [g]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    if length_m:
        with np.errstate(divide="ignore"):
            top = ax.secondary_xaxis("top", functions=(lambda t: length_m / np.maximum(t, 1e-9) * 3.6,
                                                       lambda v: length_m / np.maximum(v, 1e-9) * 3.6))
        top.set_xlabel("average speed [km/h]")
    if title:
        ax.set_title(title)
    return fig
