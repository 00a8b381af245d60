"""The scored cases' DP baselines: shipped with the package (the baselines of record), or solved into the user cache.

Where a case's baseline comes from (:func:`baseline_of_record`):

- ``grid="record"`` (the default of ``dp-hev score`` and of the environment): the **baseline of record** shipped in
  ``scenarios/baselines/SUITE.zarr.zip`` (one group per case of the suite that defines it), solved once by
  :func:`regenerate_record` (``dp-hev suite regenerate``) on the default grid, refined level by level until its
  error estimate is at most :data:`RECORD_RTOL` of its fuel where refinement can get there. It is used only while
  its run identity (:mod:`dp_hev.base.identity`: the case, the parameters, the grid it records, the solver
  settings and the dp_hev version) is the one the installed code computes: after any change the shipped baseline
  is not used; the case is solved on the grid the record names, into the cache, with a line on stderr saying why.
- any other grid: solved once and cached as a run store named by its run identity, in the **user cache**:
  ``DP_HEV_BASELINE_CACHE`` if set, else the platform's user cache directory (:func:`platformdirs.user_cache_dir`,
  e.g. ``~/.cache/dp_hev/baselines`` on Linux) -- never the working directory.

The shipped store holds what a score needs and no value functions: per case its summary (fuel, error estimate,
the solve's levels), its trajectory, the run identity and the grid; ``dp-hev suite baselines`` lists them.
"""

from __future__ import annotations

import os
import shutil
import sys
import zipfile
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from .._version import __version__
from ..base.identity import baseline_label, cycle_key, run_key
from ..base.zarr_io import json_safe, temporary_sibling
from ..dp.grid import Grid, grid_from_dict, load_grid
from ..errors import InputError, StoreError
from ..runs.library import baseline_cache_root as cache_root
from .cases import SUITES

__all__ = ["RECORD_GRID", "RECORD_RTOL", "RECORD_FORMAT", "Baseline", "cache_root", "case_problem", "case_key",
           "record_path", "read_record", "record_status", "baseline_of_record", "regenerate_record"]

#: the grid name that selects the shipped baselines of record
RECORD_GRID = "record"
#: the error estimate a baseline of record is refined to, as a share of its fuel (where refinement can reach it)
RECORD_RTOL = 0.0025
#: the shipped store's format tag
RECORD_FORMAT = "dp_hev-baselines-of-record"


@dataclass
class Baseline:
    """A case's DP baseline: ``summary`` (with ``fuel_error_estimate_g``), ``trajectory``, ``store``, the ``grid``
    it was solved on (a controller is scored on its stages) and its ``source`` (``"record"`` or ``"cache"``)."""
    case: object
    summary: dict
    trajectory: object
    store: Path
    grid: Grid
    source: str = "cache"


def case_problem(case):
    """``(scenario, None)`` for a route case, ``(cycle, parameters)`` for a cycle case."""
    from ..mission.drive_cycle import load_cycle
    from ..mission.scenario import load_scenario
    from ..model.parameters import load_parameters
    if case.kind == "route":
        return load_scenario(case.source, transmission=case.transmission), None
    cyc = load_cycle(case.source)
    if case.until_s is not None:
        cyc = cyc.until(case.until_s)
    return cyc, load_parameters("series-hev")


def case_key(case, grid: Grid, problem=None) -> str:
    """The run identity of the case's baseline on ``grid`` (what the cache and the record are keyed by)."""
    from ..dp.ratio_treatment import ratio_treatment
    from ..dp.solver import SolverSettings
    obj, params = problem if problem is not None else case_problem(case)
    if case.kind == "route":
        return run_key(obj, grid, SolverSettings(ratio_mode=ratio_treatment(case.transmission).mode))
    return cycle_key(obj, params, case.transmission, grid)


def record_path(origin: str) -> Path:
    """The shipped store of the baselines of record of the cases the suite ``origin`` defines."""
    from ..base.resources import data_dir
    return data_dir("baselines") / f"{origin}.zarr.zip"


@dataclass(frozen=True)
class _Entry:
    case: str
    key: str
    grid: Grid
    summary: dict
    solved_utc: str


@lru_cache(maxsize=8)
def _read(path: str, mtime_ns: int) -> dict:
    import zarr
    store = zarr.storage.ZipStore(path, mode="r", read_only=True)
    try:
        root = zarr.open_group(store, mode="r")
        if root.attrs.get("format") != RECORD_FORMAT:
            raise StoreError(f"{path}: not a store of baselines of record (format {root.attrs.get('format')!r})")
        out = {}
        for name in root.attrs["cases"]:
            a = root[name].attrs
            out[name] = _Entry(name, a["key"], grid_from_dict(a["grid"]), dict(a["summary"]), a["solved_utc"])
        return out
    finally:
        store.close()


def read_record(origin: str) -> dict:
    """The shipped record of suite ``origin``: case name -> entry (``key``, ``grid``, ``summary``); {} if none."""
    path = record_path(origin)
    if not path.exists():
        return {}
    return _read(str(path), path.stat().st_mtime_ns)


@lru_cache(maxsize=16)
def _read_trajectory(path: str, mtime_ns: int, name: str):
    import xarray as xr
    import zarr
    store = zarr.storage.ZipStore(path, mode="r", read_only=True)
    try:
        # chunks=None: plain NumPy arrays (dask adds ~0.15 s a trajectory for nothing here)
        return xr.open_zarr(store, group=f"{name}/trajectory", consolidated=False, chunks=None).load()
    finally:
        store.close()


def _record_trajectory(origin: str, name: str):
    # read once per process (~0.1 s each through zarr's per-array reads); a deep copy, so that no caller's edit
    # reaches the next
    path = record_path(origin)
    return _read_trajectory(str(path), path.stat().st_mtime_ns, name).copy(deep=True)


def record_status(origin: str) -> list[dict]:
    """One row per case of suite ``origin``: its shipped baseline (grid, fuel, estimate) and whether it matches."""
    rec = read_record(origin)
    rows = []
    for case in SUITES[origin]:
        e = rec.get(case.name)
        if e is None:
            rows.append({"case": case.name, "shipped": False})
            continue
        f, est = e.summary["fuel_g"], e.summary.get("fuel_error_estimate_g")
        rows.append({"case": case.name, "shipped": True, "grid": e.grid.name, "fuel_g": f,
                     "fuel_error_estimate_g": est, "error_pct": None if est is None else est / f * 100,
                     "matches_code": e.key == case_key(case, e.grid), "solved_utc": e.solved_utc})
    return rows


def _say(text: str) -> None:
    print(f"dp-hev: {text}", file=sys.stderr, flush=True)


def baseline_of_record(case, grid: Grid | str = RECORD_GRID, root: str | Path | None = None,
                       progress: bool = False) -> Baseline:
    """The case's DP baseline: the shipped one for ``grid="record"`` while it matches the code, else solved once
    and cached in ``root`` (default :func:`cache_root`) as a run store named by its run identity, as the pytest
    plugin's are (see the module docstring)."""
    if isinstance(grid, str) and grid == RECORD_GRID:
        problem = case_problem(case)
        e = read_record(case.origin).get(case.name)
        if e is not None and e.key == case_key(case, e.grid, problem):
            return Baseline(case, dict(e.summary), _record_trajectory(case.origin, case.name),
                            record_path(case.origin), e.grid, source="record")
        fallback = e.grid if e is not None else load_grid("default")
        why = ("has no shipped baseline of record" if e is None else
               f"has a shipped baseline of record (dp_hev {e.summary.get('dp_hev_version', '?')}) that does not "
               f"match this code, its parameters or its case")
        _say(f"case {case.name} {why}; solving it on grid {fallback.name} into "
             f"{Path(root) if root is not None else cache_root()} (dp-hev suite regenerate renews the record)")
        return _cached(case, fallback, root, progress, problem)
    grid = load_grid(grid) if isinstance(grid, str) else grid
    return _cached(case, grid, root, progress, case_problem(case))


def _cached(case, grid: Grid, root, progress: bool, problem) -> Baseline:
    from ..runs.store import open_run_group, open_trajectory
    root = Path(root) if root is not None else cache_root()
    root.mkdir(parents=True, exist_ok=True)
    obj, params = problem
    key = case_key(case, grid, problem)
    if case.kind == "route":
        from ..dp.ratio_treatment import ratio_treatment
        from ..runs.library import RunLibrary, RunSpec
        mode = ratio_treatment(case.transmission).mode
        r = RunLibrary(root, grid, progress=progress).result(RunSpec(baseline_label(key), case.source,
                                                                     case.transmission, mode))
        if r.summary is None:
            raise InputError(f"{case.name}: its DP baseline failed on grid {grid.name}: {r.error}")
        return Baseline(case, r.summary, r.trajectory.load(), r.store, grid)
    from ..dp.cycle_solver import solve_cycle
    from ..runs.store import write_cycle_run
    path = root / f"{baseline_label(key)}.zarr"
    if not path.exists():
        write_cycle_run(path, solve_cycle(obj, params, case.transmission, grid), overwrite=True)
    summary = dict(open_run_group(path).attrs["summary"])
    return Baseline(case, summary, open_trajectory(path).load(), path, grid)


def _solve_to_record(case, grid: Grid, rtol: float, progress: bool, say):
    """A route: :func:`~dp_hev.dp.tolerance.solve_to_tolerance` (a banded grid gains levels until the estimate is at
    most ``rtol`` x fuel or a limit stops it: the repair cost, the finest grid, time, memory; then its finest level
    is kept). A cycle: one solve on ``grid`` (its estimate is a few hundredths of a percent). Returns
    ``(solution, problem)``."""
    problem = case_problem(case)
    obj, params = problem
    if case.kind == "route":
        from ..dp.ratio_treatment import ratio_treatment
        from ..dp.solver import SolverSettings
        from ..dp.tolerance import ToleranceNotReached, solve_to_tolerance
        try:
            sol = solve_to_tolerance(obj, grid, rtol, SolverSettings(ratio_mode=ratio_treatment(case.transmission).mode),
                                     progress=progress)
        except ToleranceNotReached as err:
            say(f"{case.name}: kept its finest level ({err})")
            sol = err.solution
        levels = sol.summary["refinement_levels"]
    else:
        from ..dp.cycle_solver import solve_cycle
        sol = solve_cycle(obj, params, case.transmission, grid)
        levels = [{"grid": grid.name, "fuel_g": sol.summary["fuel_g"],
                   "fuel_error_estimate_g": sol.summary["fuel_error_estimate_g"],
                   "wall_time_s": sol.summary["wall_time_s"]}]
    for lv in levels:
        est = lv["fuel_error_estimate_g"]
        shown = "n/a" if est is None else f"{est:.3f} g ({est / lv['fuel_g'] * 100:.3f} %)"
        say(f"{case.name} on grid {lv['grid']}: {lv['fuel_g']:.3f} g +- {shown}, {lv['wall_time_s']:.0f} s")
    return sol, problem


def regenerate_record(origin: str = "standard", grid: Grid | str = "default", rtol: float = RECORD_RTOL,
                      out: str | Path | None = None, progress: bool = False, say=_say) -> Path:
    """Solve every case of suite ``origin`` (refined towards ``rtol``, see :func:`_solve_to_record`) and write the
    store of baselines of record at ``out`` (default: the shipped location, :func:`record_path`), atomically: built
    beside it and renamed into place, so an interrupted regeneration leaves the old store as it was."""
    import datetime

    import zarr

    if origin not in SUITES:
        raise InputError(f"--suite {origin!r}: allowed {', '.join(SUITES)}")
    cases = [c for c in SUITES[origin] if c.origin == origin]
    if not cases:
        raise InputError(f"--suite {origin!r} defines no cases of its own (it extends {SUITES[origin][0].origin!r}: "
                         f"regenerate that one)")
    grid = load_grid(grid) if isinstance(grid, str) else grid
    path = Path(out) if out is not None else record_path(origin)
    tmp_dir = temporary_sibling(path.with_suffix(""))
    tmp_zip = path.with_name(f".{path.name}.partial")
    try:
        root = zarr.open_group(tmp_dir, mode="w", zarr_format=3)
        names = []
        for case in cases:
            sol, problem = _solve_to_record(case, grid, rtol, progress, say)
            summary = json_safe(sol.summary) | {"record_rtol": rtol, "dp_hev_version": __version__}
            group = root.create_group(case.name)
            group.attrs.update({"case": case.name, "kind": case.kind, "source": case.source,
                                "transmission": case.transmission, "key": case_key(case, sol.grid, problem),
                                "grid": sol.grid.to_dict(), "summary": summary,
                                "solved_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")})
            sol.trajectory.to_zarr(tmp_dir, group=f"{case.name}/trajectory", mode="w", zarr_format=3,
                                   consolidated=False)
            names.append(case.name)
        root.attrs.update({"format": RECORD_FORMAT, "suite": origin, "cases": names, "dp_hev_version": __version__,
                           "rtol": rtol, "start_grid": grid.to_dict()})
        with zipfile.ZipFile(tmp_zip, "w", zipfile.ZIP_STORED) as zf:
            # the arrays are compressed by zarr's codec already; sorted paths make the file's layout reproducible
            for p in sorted(tmp_dir.rglob("*")):
                if p.is_file():
                    zf.write(p, p.relative_to(tmp_dir).as_posix())
        path.parent.mkdir(parents=True, exist_ok=True)
        os.replace(tmp_zip, path)
    finally:
        shutil.rmtree(tmp_dir, ignore_errors=True)
        tmp_zip.unlink(missing_ok=True)
    _read.cache_clear()
    return path
