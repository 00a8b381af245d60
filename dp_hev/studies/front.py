"""The fuel-time front: one mission solved over a range of trip times, the eco-driving trade-off.

A front is a sweep (:mod:`dp_hev.studies.sweep`, the same store layout and reuse of finished runs) over one
mission key, ``average_speed_km_per_h`` or ``trip_time_s``, with the transmission and ratio mode fixed. Its
points are solved in this process in order of trip time, each multiplier search started from the nearest solved
point's multiplier (:attr:`dp_hev.dp.settings.SolverSettings.initial_multiplier_kg_per_s`), instead of in parallel
from scratch: neighbouring missions have nearby multipliers, and the multiplier is the front's own slope
(``mu = -dF/dT``, the fuel one second less trip time costs), so :func:`front_dataset` sets the one beside the
other (``slope_mu_kg_per_s``).

Every point carries its bracket ``[F - E, F]`` (:mod:`dp_hev.dp.error_estimate`): the optimum at that trip time lies
inside it. Where the multiplier is positive the optimal fuel falls as the trip time grows (less power against drag
and fewer losses); it stops falling where ``mu`` reaches zero: with an engine that always runs, its idle fuel per
second then outweighs what a slower trip saves, and a still slower mission costs more. On the shipped routes at
50-70 km/h ``mu`` is positive throughout (measured: 0.1-1.2 g/s, rural FT), so where two points' brackets
separate there, the longer trip must be the cheaper one (:func:`front_order_violations`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

from ..base.progress import progress_bar
from ..dp.grid import Grid
from ..errors import InputError
from .sweep import SweepAxis, open_sweep, parse_set, run_sweep, solve_run

__all__ = ["FRONT_KEYS", "front_axis", "run_front", "open_front", "front_dataset", "front_order_violations"]

#: The mission keys a front runs over.
FRONT_KEYS = ("average_speed_km_per_h", "trip_time_s")


def front_axis(speeds: str | None = None, trip_times: str | None = None) -> SweepAxis:
    """The front's axis from ``--speeds A:B:STEP | V1,V2,...`` (km/h) or ``--trip-times`` (s): exactly one.

    Raises
    ------
    InputError
        Neither or both given, malformed values (:func:`dp_hev.studies.sweep.parse_set`), fewer than two points.
    """
    if (speeds is None) == (trip_times is None):
        raise InputError("dp-hev front: give exactly one of --speeds (km/h) and --trip-times (s), as A:B:STEP or "
                         "V1,V2,...")
    key, text, flag = (("average_speed_km_per_h", speeds, "--speeds") if speeds is not None
                       else ("trip_time_s", trip_times, "--trip-times"))
    try:
        axis = parse_set(f"{key}={text}")
    except InputError as err:
        # parse_set speaks of --set KEY=VALUES: say it in this command's words
        whole = f"{key}={text}"
        raise InputError(str(err).replace(f"--set {whole!r}", f"{flag} {text!r}")
                         .replace(f"--set {key}", flag)) from None
    if len(axis.values) < 2:
        raise InputError(f"{flag} {text!r}: a front needs at least 2 points, got {len(axis.values)}")
    if min(axis.values) <= 0:
        raise InputError(f"{flag} {text!r}: values must be > 0")
    return axis


def _target_trip_time_s(length_m: float, key: str, value: float) -> float:
    return value if key == "trip_time_s" else length_m / (value / 3.6)


def run_front(scenario: str, axis: SweepAxis, grid: Grid, store: str | Path, transmission: str | None = None,
              ratio_mode: str | None = None, progress: bool = True, retry_failed: bool = False) -> xr.Dataset:
    """Solve the front (or complete a stored one); returns :func:`front_dataset` of the sweep summary.

    Parameters
    ----------
    scenario : str
        Scenario name or path.
    axis : SweepAxis
        :func:`front_axis`: average speeds (km/h) or trip times (s).
    grid : Grid
    store : path
        The front's sweep store (created; finished points of an earlier run are reused).
    transmission, ratio_mode : str, optional
        Override the scenario's (``ft``/``cvt``; ``fixed``/``free``/``state``); each point is solved with them.

    Raises
    ------
    InputError
        A key other than :data:`FRONT_KEYS`; a bad transmission or ratio mode. A point that cannot be solved (too
        fast for the road, too slow for the grid) is recorded as failed in the store and the front goes on.
    """
    from ..dp.ratio_treatment import ratio_treatment
    from ..mission.scenario import load_scenario
    if axis.key not in FRONT_KEYS:
        raise InputError(f"front axis {axis.key!r}: allowed {', '.join(FRONT_KEYS)}")
    sc = load_scenario(scenario, transmission=transmission)
    mode = ratio_treatment(sc.transmission, ratio_mode).mode
    length_m = sc.length_m

    def execute(todo, done):
        # in order of trip time, each search started from the nearest point solved so far (reused ones included)
        order = sorted(todo, key=lambda r: _target_trip_time_s(length_m, axis.key, r["settings"][axis.key]))
        solved = dict(_done_points(done))   # target trip time -> multiplier
        grid_dict, store_path = grid.to_dict(), str(Path(store).resolve())
        bar = progress_bar(total=len(order), desc="front", unit="point") if progress else None
        results = {}
        try:
            for r in order:
                t_target = _target_trip_time_s(length_m, axis.key, r["settings"][axis.key])
                mu0 = solved[min(solved, key=lambda t: abs(t - t_target))] if solved else None
                res = solve_run(str(scenario), grid_dict, r["settings"], store_path, r["id"],
                                initial_multiplier_kg_per_s=mu0)
                results[r["id"]] = res
                if res["status"] == "ok" and res["summary"].get("mu_kg_per_s") is not None:
                    solved[t_target] = float(res["summary"]["mu_kg_per_s"])
                if bar is not None:
                    bar.update(1)
        finally:
            if bar is not None:
                bar.close()
        return results

    ds = run_sweep(str(scenario), [axis], grid, store, progress=progress, retry_failed=retry_failed, execute=execute,
                   attrs={"front_axis": axis.key, "route_length_m": float(length_m), "transmission": sc.transmission,
                          "ratio_mode": mode},
                   fixed={"transmission": sc.transmission, "ratio_mode": mode})
    return front_dataset(ds)


def _done_points(done: dict):
    """``(target trip time, multiplier)`` of each reused run that has a multiplier."""
    for res in done.values():
        if res.get("status") != "ok":
            continue
        s = res["summary"]
        mu = s.get("mu_kg_per_s")
        target = s.get("target_trip_time_s")
        if mu is None or target is None:
            continue
        yield float(target), float(mu)


def open_front(store: str | Path) -> xr.Dataset:
    """A stored front (``dp-hev front``) as :func:`front_dataset` gives it, loaded.

    Raises
    ------
    StoreError
        Not a sweep store, no summary yet, or a sweep that is not a front.
    """
    from ..errors import StoreError
    ds = open_sweep(store).load()
    if "route_length_m" not in ds.attrs or not any(k in ds.dims for k in FRONT_KEYS):
        raise StoreError(f"{store}: a sweep store but not a front (no route length, or no axis "
                         f"{' or '.join(FRONT_KEYS)}); open it with dp_hev.open_sweep")
    return front_dataset(ds)


def front_dataset(sweep: xr.Dataset) -> xr.Dataset:
    """The front along one dimension ``point`` (in order of target trip time) from its sweep summary.

    Variables (each with ``units``/``long_name``): ``target_trip_time_s`` (coordinate), ``average_speed_km_per_h``,
    the sweep's per-run fields (``fuel_g``, ``fuel_error_estimate_g``, ``fuel_lower_estimate_g``, ``trip_time_s``,
    ``mu_kg_per_s``, ``status``, ...) and ``slope_mu_kg_per_s`` (``-dF/dT`` of neighbouring points, central
    differences of the fuel at the target trip time; the multiplier should match it where the front is smooth).
    """
    key = next(k for k in FRONT_KEYS if k in sweep.dims)
    length_m = float(sweep.attrs["route_length_m"])
    ds = sweep
    values = np.asarray(ds[key].values, dtype=float)
    target = np.array([_target_trip_time_s(length_m, key, v) for v in values])
    order = np.argsort(target)
    ds = ds.isel({key: order}).rename({key: "point"})
    ds = ds.drop_vars("point").assign_coords(
        target_trip_time_s=("point", target[order], {"units": "s", "long_name": "target trip time"}),
        average_speed_km_per_h=("point", length_m / target[order] * 3.6,
                                {"units": "km/h", "long_name": "target average speed"}))
    # the fuel moved to the target trip time where the point has it (no error estimate: its own fuel)
    fuel = np.where(np.isfinite(ds.fuel_at_target_trip_time_g.values), ds.fuel_at_target_trip_time_g.values,
                    ds.fuel_g.values)
    ok = (ds.status.values == 0) & np.isfinite(fuel)
    slope = np.full(fuel.shape, np.nan)
    if ok.sum() >= 2:          # over the points solved (a failed neighbour is skipped)
        slope[ok] = -np.gradient(fuel[ok], target[order][ok]) * 1e-3
    ds["slope_mu_kg_per_s"] = ("point", slope, {"units": "kg/s", "long_name": "-dF/dT of the front (finite "
                                                                            "differences of neighbouring points)"})
    return ds


def front_order_violations(front: xr.Dataset) -> list[tuple[float, float]]:
    """Pairs ``(T_short, T_long)`` of target trip times whose brackets separate the wrong way: the longer trip's
    lower end ``F - E`` above the shorter trip's fuel ``F``. Empty for a sound front where the multiplier is positive
    (failed points are skipped; below ``mu = 0`` a longer trip may rightly cost more, see the module docstring)."""
    ok = front.status.values == 0
    t = front.target_trip_time_s.values[ok]
    fuel, lower = front.fuel_g.values[ok], front.fuel_lower_estimate_g.values[ok]
    return [(float(t[i]), float(t[j])) for i in range(t.size) for j in range(i + 1, t.size)
            if t[j] > t[i] and lower[j] > fuel[i]]
