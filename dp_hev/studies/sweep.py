"""Batch sweeps on ``dask.distributed``: the Cartesian product of settings, one run per task.

One of the axes may be the scenario itself (``scenario``: many routes at once, :func:`scenario_axis`): each run
then loads its own scenario file, and a file that cannot be loaded or solved is recorded as that run's failure
with its one-line reason while the others run.

Layout of a sweep store (one Zarr v3 hierarchy)::

    STORE/            attrs: format "dp_hev.sweep", scenario (or the scenarios' spec), grid, axes, dp_hev_version
      runs/RUN_ID/    one complete run store (dp_hev.runs.store layout) per successful run, or a small
                      group with format "dp_hev.failed_run" and the error message of a failed one
      summary/        xarray Dataset, one dimension per swept key: fuel, economy, trip time, final SoC,
                      status, wall time, run id

``RUN_ID`` is a content hash of the run's settings, scenario, grid and dp_hev version, so re-running a
sweep recognises what is done: completed runs (and recorded failures) are skipped, runs interrupted
midway left only temporary directories, which are ignored and redone. Every run group is written
under a temporary name and renamed into place when complete (:mod:`dp_hev.runs.store`), so a killed sweep
never leaves a group that looks complete. The store must be on a filesystem every worker can reach.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr
import zarr

from .._version import __version__
from ..errors import InfeasibleMissionError, InputError, SolveFailedError, StoreError
from ..dp.grid import Grid, grid_from_dict
from ..base.identity import content_key
from ..base.locks import store_lock
from ..base.progress import forwarding
from ..base.zarr_io import json_safe, write_group_atomically
from ..runs.batch import execute_tasks
from ..runs.cost import run_cost
from ..runs.store import write_run

__all__ = ["SweepAxis", "parse_set", "scenario_axis", "sweep_runs", "run_sweep", "run_costs", "open_sweep", "run_store",
           "MISSION_KEYS", "SWEEP_FORMAT"]

SWEEP_FORMAT = "dp_hev.sweep"
FAILED_FORMAT = "dp_hev.failed_run"
#: Sweepable keys that are not ``section.key`` parameters.
MISSION_KEYS = ("scenario", "average_speed_km_per_h", "trip_time_s", "transmission", "ratio_mode")
#: Axes whose values are words, not numbers.
TEXT_KEYS = ("scenario", "transmission", "ratio_mode")
_STATUS = ("ok", "failed")


@dataclass(frozen=True)
class SweepAxis:
    """One swept key and its values (floats, or strings for ``transmission`` / ``ratio_mode``)."""
    key: str
    values: tuple


def parse_set(text: str) -> SweepAxis:
    """Parse ``KEY=V1,V2,...`` or ``KEY=START:STOP:STEP`` (inclusive of STOP) into a :class:`SweepAxis`.

    Raises
    ------
    InputError
        Malformed text, an unknown key (checked against the parameter set and :data:`MISSION_KEYS`), or a
        value that is not a number where one is needed.
    """
    key, sep, rhs = text.partition("=")
    key = key.strip()
    if not sep or not key or not rhs.strip():
        raise InputError(f"--set {text!r}: expected KEY=V1,V2,... or KEY=START:STOP:STEP")
    if key == "scenario":
        return scenario_axis(rhs)
    if key in ("transmission", "ratio_mode"):
        allowed = ("ft", "cvt") if key == "transmission" else ("fixed", "free", "state")
        vals = tuple(v.strip() for v in rhs.split(","))
        bad = [v for v in vals if v not in allowed]
        if bad:
            raise InputError(f"--set {key}: value {bad[0]!r}: allowed {', '.join(allowed)}")
        return SweepAxis(key, vals)
    if key not in ("average_speed_km_per_h", "trip_time_s"):
        from ..model.parameter_reference import parameter_keys
        # every key a parameter set may hold, a map's sub-table's too (motor.map.loss_scale)
        known = {f"{r['section'].strip('[]')}.{r['key']}" for r in parameter_keys()}
        if key not in known:
            raise InputError(f"--set {key!r}: unknown key; allowed 'section.key' of the parameter file "
                             f"(e.g. transmission.ft_ratio, motor.map.loss_scale) or one of {', '.join(MISSION_KEYS)}")
    try:
        if ":" in rhs:
            parts = [float(x) for x in rhs.split(":")]
            if len(parts) != 3 or parts[2] <= 0 or parts[1] < parts[0]:
                raise ValueError
            n = int(math.floor((parts[1] - parts[0]) / parts[2] + 1e-9))
            vals = tuple(round(parts[0] + i * parts[2], 10) for i in range(n + 1))
        else:
            vals = tuple(float(x) for x in rhs.split(","))
    except ValueError:
        raise InputError(f"--set {text!r}: values must be numbers, as V1,V2,... or START:STOP:STEP with "
                         f"STOP >= START and STEP > 0") from None
    if len(set(vals)) != len(vals):
        raise InputError(f"--set {key}: repeated values {vals}")
    return SweepAxis(key, vals)


def scenario_axis(spec: str) -> SweepAxis:
    """The ``scenario`` axis of ``--scenarios SPEC``: a directory (its ``*.toml`` files), a glob pattern
    (``routes/*.toml``), or names and paths separated by commas (``straight-1km,my/route.toml``); files in sorted
    order, each value the path as matched (or the name as given).

    Raises
    ------
    InputError
        Nothing matched, or a value repeated.
    """
    import glob
    spec = spec.strip()
    if "," in spec:
        vals = tuple(v.strip() for v in spec.split(",") if v.strip())
    elif Path(spec).is_dir():
        vals = tuple(sorted(str(p) for p in Path(spec).glob("*.toml")))
        if not vals:
            raise InputError(f"--scenarios {spec!r}: the directory holds no scenario .toml files")
    elif glob.has_magic(spec):
        vals = tuple(sorted(glob.glob(spec)))
        if not vals:
            raise InputError(f"--scenarios {spec!r}: no file matches the pattern")
    else:
        vals = (spec,)
    if not vals:
        raise InputError(f"--scenarios {spec!r}: expected a directory of scenario .toml files, a glob pattern "
                         f"or names separated by commas")
    if len(set(vals)) != len(vals):
        raise InputError(f"--scenarios {spec!r}: repeated scenarios")
    return SweepAxis("scenario", vals)


def _run_id(scenario: str, grid: dict, settings: dict) -> str:
    """A sweep point's run id: the content key of its settings (the same 16 digits 0.3 gave, so a 0.3 sweep store
    resumes with its runs reused)."""
    return content_key({"scenario": scenario, "grid": grid, "settings": settings, "version": __version__}, length=16)


def sweep_runs(scenario: str, axes: list[SweepAxis], grid: Grid, fixed: dict | None = None) -> list[dict]:
    """The runs of the Cartesian product: ``{"index": (i, j, ...), "settings": {key: value}, "id": str}``; ``fixed``
    settings (``{key: value}``, e.g. a front's transmission) go into every run's settings, and so into its id."""
    keys = [a.key for a in axes] + list(fixed or {})
    if len(set(keys)) != len(keys):
        raise InputError(f"--set: key given twice ({', '.join(keys)})")
    if {"average_speed_km_per_h", "trip_time_s"} <= set(keys):
        # both say how long the trip takes: one would silently override the other
        raise InputError("--set: average_speed_km_per_h and trip_time_s both set the trip time; sweep one of them")
    runs = []
    for idx in itertools.product(*(range(len(a.values)) for a in axes)):
        settings = {**(fixed or {}), **{a.key: a.values[i] for a, i in zip(axes, idx)}}
        runs.append({"index": idx, "settings": settings, "id": _run_id(str(scenario), grid.to_dict(), settings)})
    return runs


def _build(scenario: str, settings: dict):
    from ..mission.scenario import load_scenario
    sc = load_scenario(settings.get("scenario", scenario), transmission=settings.get("transmission"))
    params = {k: v for k, v in settings.items() if k not in MISSION_KEYS}
    if params:
        sc = sc.with_parameters(sc.parameters.replace(**params))
    if "average_speed_km_per_h" in settings:
        sc = sc.with_average_speed(settings["average_speed_km_per_h"] / 3.6)
    if "trip_time_s" in settings:
        sc = sc.with_trip_time(settings["trip_time_s"])
    return sc


def solve_run(scenario: str, grid_dict: dict, settings: dict, store: str, run_id: str,
              initial_multiplier_kg_per_s: float | None = None) -> dict:
    """Solve one run and write its group ``runs/RUN_ID`` (a task: runs on a Dask worker).

    ``initial_multiplier_kg_per_s``: where the multiplier search starts (a neighbouring point's, ``dp-hev front``).

    Returns
    -------
    dict
        ``{"id", "status": "ok"|"failed", "summary" or "error", "wall_time_s"}``; only errors of the
        mission (infeasible, grid too coarse, a bad value) are caught and recorded.
    """
    from ..dp.ratio_treatment import ratio_treatment
    from ..dp.solver import SolverSettings, solve
    t0 = time.perf_counter()
    dest = Path(store) / "runs" / run_id
    try:
        sc = _build(scenario, settings)
        mode = ratio_treatment(sc.transmission, settings.get("ratio_mode")).mode
        # on a worker the solve's progress lines go to the client, which shows the longest-running run's
        sol = solve(sc, grid_from_dict(grid_dict), SolverSettings(ratio_mode=mode,
                                                                  initial_multiplier_kg_per_s=initial_multiplier_kg_per_s),
                    progress=forwarding())
    except (InfeasibleMissionError, SolveFailedError, InputError) as err:
        _write_failure(dest, settings, str(err), time.perf_counter() - t0)
        return {"id": run_id, "status": "failed", "error": str(err), "wall_time_s": time.perf_counter() - t0}
    write_run(dest, sol, overwrite=True)
    g = zarr.open_group(dest, mode="r+")
    g.attrs["sweep_settings"] = json_safe(settings)
    g.attrs["sweep_wall_time_s"] = time.perf_counter() - t0
    return {"id": run_id, "status": "ok", "summary": json_safe(sol.summary), "wall_time_s": time.perf_counter() - t0}


def _write_failure(dest: Path, settings: dict, message: str, wall: float) -> None:
    from ..base.zarr_io import temporary_sibling
    tmp = temporary_sibling(dest)
    g = zarr.open_group(tmp, mode="w", zarr_format=3)
    g.attrs.update({"format": FAILED_FORMAT, "dp_hev_version": __version__, "sweep_settings": json_safe(settings),
                    "error": message, "sweep_wall_time_s": wall, "complete": True})
    if dest.exists():
        shutil.rmtree(dest)
    os.replace(tmp, dest)


def _completed(store: Path, run_id: str) -> dict | None:
    dest = store / "runs" / run_id
    if not (dest / "zarr.json").exists():
        return None
    try:
        attrs = dict(zarr.open_group(dest, mode="r").attrs)
    except Exception:  # an unreadable leftover: redo the run
        return None
    if attrs.get("complete") is not True:
        return None
    if attrs.get("format") == FAILED_FORMAT:
        return {"id": run_id, "status": "failed", "error": attrs["error"], "wall_time_s": attrs.get("sweep_wall_time_s")}
    return {"id": run_id, "status": "ok", "summary": attrs["summary"], "wall_time_s": attrs.get("sweep_wall_time_s")}


def _sweep_attrs(store: Path, hint: str = "") -> dict:
    """The root attributes of a sweep store; StoreError if it is not one."""
    try:
        attrs = dict(zarr.open_group(store, mode="r").attrs)
    except Exception:
        raise StoreError(f"{store}: not a Zarr store{hint}") from None
    if attrs.get("format") != SWEEP_FORMAT:
        raise StoreError(f"{store}: not a dp_hev sweep store (format {attrs.get('format')!r}){hint}")
    return attrs


def _open_or_create(store: Path, scenario: str, grid: Grid, axes: list[SweepAxis]) -> None:
    meta = {"format": SWEEP_FORMAT, "scenario": str(scenario), "grid": grid.to_dict(),
            "axes": [{"key": a.key, "values": list(a.values)} for a in axes], "dp_hev_version": __version__}
    if store.exists():
        attrs = _sweep_attrs(store, "; choose another --out")
        if attrs.get("scenario") != meta["scenario"] or attrs.get("grid") != json_safe(meta["grid"]):
            raise StoreError(f"{store}: holds a sweep of {attrs.get('scenario')!r} on grid "
                             f"{attrs.get('grid', {}).get('name')!r}; use another --out for {scenario!r} on {grid.name!r}")
        # Same scenario and grid: the axes may change (new runs are added, done ones reused).
        g = zarr.open_group(store, mode="r+")
        g.attrs.update(json_safe(meta))
    else:
        if not store.parent.exists():
            raise StoreError(f"{store}: parent directory {store.parent} does not exist")
        g = zarr.open_group(store, mode="w", zarr_format=3)
        g.attrs.update(json_safe(meta))
    if not (store / "runs" / "zarr.json").exists():
        zarr.open_group(store, mode="r+").require_group("runs")


def _summary_dataset(axes: list[SweepAxis], runs: list[dict], results: dict) -> xr.Dataset:
    shape = tuple(len(a.values) for a in axes)
    fields = {"fuel_g": ("g", "fuel"), "fuel_economy_km_per_L": ("km/L", "fuel economy"),
              "fuel_error_estimate_g": ("g", "discretisation-error estimate of the fuel (two-grid GCI)"),
              "fuel_at_target_trip_time_g": ("g", "fuel moved to the target trip time (by the multiplier)"),
              "fuel_lower_estimate_g": ("g", "lower end of the bracket [F - E, F] of the optimum at the target trip time"),
              "trip_time_s": ("s", "trip time"), "soc_final": ("1", "final state of charge"),
              "mu_kg_per_s": ("kg/s", "time multiplier: the fuel one second less trip time costs at the optimum"),
              "wall_time_s": ("s", "wall time of the run")}
    data = {k: np.full(shape, np.nan) for k in fields}
    status = np.zeros(shape, np.int8)
    run_ids = np.zeros(shape, dtype=np.uint64)   # the 16-hex-digit id as an integer (no string dtype in Zarr v3)
    errors = {}
    for r in runs:
        res = results[r["id"]]
        i = r["index"]
        run_ids[i] = int(r["id"], 16)
        data["wall_time_s"][i] = res.get("wall_time_s") or np.nan
        if res["status"] == "ok":
            for k in fields:
                if k != "wall_time_s":
                    value = res["summary"].get(k)
                    data[k][i] = np.nan if value is None else value
        else:
            status[i] = 1
            errors[r["id"]] = res["error"]
    dims = tuple(a.key for a in axes)
    # words as variable-length strings (Zarr v3's specified string type; fixed-width NumPy strings are not)
    ds = xr.Dataset({k: (dims, data[k], {"units": u, "long_name": ln}) for k, (u, ln) in fields.items()},
                    coords={a.key: (a.key, np.array(a.values, dtype=object if a.key in TEXT_KEYS else float),
                                    {"long_name": f"swept {a.key}"}) for a in axes})
    ds["status"] = (dims, status, {"long_name": "run status", "flag_values": [0, 1], "flag_meanings": "ok failed",
                                   "units": "1"})
    ds["run_id"] = (dims, run_ids, {"long_name": "run group runs/RUN_ID, RUN_ID = this integer as 16 hex digits"})
    ds.attrs["errors"] = json.dumps(errors)
    return ds


def run_sweep(scenario: str, axes: list[SweepAxis], grid: Grid, store: str | Path, workers: int = 1,
              scheduler: str | None = None, progress: bool = True, retry_failed: bool = False,
              execute=None, attrs: dict | None = None, fixed: dict | None = None) -> xr.Dataset:
    """Run (or complete) a sweep; returns the summary Dataset (also written to ``STORE/summary``).

    Parameters
    ----------
    scenario : str
        Scenario name or path (must be readable by the workers).
    axes : list of SweepAxis
    grid : Grid
    store : path
        The sweep store (created; an existing one of the same scenario and grid is completed).
    workers : int
        Worker processes of the ``LocalCluster`` started when no ``scheduler`` is given (one task thread
        each, the CPUs' Numba threads split between them).
    scheduler : str, optional
        Address of a running ``dask.distributed`` scheduler (e.g. ``tcp://10.0.0.1:8786``).
    retry_failed : bool
        Solve recorded failures again instead of keeping them.
    execute : callable, optional
        ``execute(todo, done) -> {run id: result}`` solves the runs still to do (``done``: the results of those
        reused) instead of the Dask batch; :func:`dp_hev.studies.front.run_front` solves them in order,
        each warm-started from its neighbour.
    attrs : dict, optional
        Further attributes of the summary (a front's route length).
    fixed : dict, optional
        Settings every run shares (``{key: value}``, keys as for an axis; a front's transmission and ratio mode).
    """
    store = Path(store)
    runs = sweep_runs(scenario, axes, grid, fixed)
    if not store.parent.exists():          # (before the lock, which lives beside the store)
        raise StoreError(f"{store}: parent directory {store.parent} does not exist")
    # one client per sweep store: two sweeps into one store would solve and write the same run groups
    with store_lock(store):
        _open_or_create(store, scenario, grid, axes)
        results, todo = {}, []
        for r in runs:
            done = _completed(store, r["id"])
            if done is not None and not (retry_failed and done["status"] == "failed"):
                results[r["id"]] = done
            else:
                todo.append(r)
        if todo and execute is not None:
            results.update(execute(todo, dict(results)))
        elif todo:
            results.update(_execute(scenario, grid, store, todo, workers, scheduler, progress))
        ds = _summary_dataset(axes, runs, results)
        ds.attrs.update({"scenario": str(scenario), "grid": grid.name, "dp_hev_version": __version__,
                         "runs_solved_now": len(todo), "runs_total": len(runs), "store": str(store), **(attrs or {})})
        write_group_atomically(store, "summary", ds)
    return ds


def _execute(scenario, grid, store, todo, workers, scheduler, progress) -> dict:
    grid_dict = grid.to_dict()
    tasks = [(solve_run, (str(scenario), grid_dict, r["settings"], str(store.resolve()), r["id"]), f"dp_hev-{r['id']}")
             for r in todo]
    costs = run_costs(scenario, todo, grid.rate_limit_method) if progress else None
    return {res["id"]: res for res in execute_tasks(tasks, workers, scheduler, progress, desc="sweep", costs=costs)}


def run_costs(scenario: str, runs: list[dict], rate_limit_method: str = "repair") -> list[float]:
    """Each run's estimated cost (:func:`dp_hev.runs.cost.run_cost`: its route's length and ratio mode), for the time
    left of a sweep whose runs differ (``--scenarios``: routes of different lengths; a transmission axis). A run whose
    scenario does not build costs a fixed-ratio run of no length (its solve fails at once and is recorded)."""
    from ..dp.ratio_treatment import ratio_treatment
    from ..mission.scenario import load_scenario
    scenarios, out = {}, []
    for r in runs:
        st = r["settings"]
        name = st.get("scenario", scenario)
        try:
            if name not in scenarios:
                scenarios[name] = load_scenario(name)
            sc = scenarios[name]
            mode = ratio_treatment(st.get("transmission", sc.transmission), st.get("ratio_mode")).mode
            out.append(run_cost(sc.length_m, mode, rate_limit_method))
        except (InputError, InfeasibleMissionError, OSError, ValueError):
            out.append(run_cost(0.0, "fixed"))
    return out


def run_store(sweep: xr.Dataset, selection: dict) -> Path:
    """Path of the run store of one point of a sweep (``selection``: ``{swept key: value}``)."""
    rid = int(sweep.run_id.sel(selection).values)
    return Path(sweep.attrs["store"]) / "runs" / f"{rid:016x}"


def open_sweep(store: str | Path) -> xr.Dataset:
    """The summary Dataset of a sweep store, lazily backed by Zarr.

    Raises
    ------
    StoreError
        Not a sweep store, or one whose summary was never written (an interrupted first run).
    """
    store = Path(store)
    _sweep_attrs(store)
    if not (store / "summary" / "zarr.json").exists():
        raise StoreError(f"{store}: the sweep has no summary yet (interrupted); re-run the same dp-hev sweep")
    ds = xr.open_zarr(store, group="summary", consolidated=False)
    ds.attrs["store"] = str(store)
    return ds
