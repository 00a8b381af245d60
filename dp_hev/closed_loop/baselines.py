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
from ..base.locks import store_lock
from ..base.zarr_io import json_safe
from ..dp.grid import Grid, grid_from_dict, load_grid
from ..errors import InputError, StoreError
from ..runs.library import baseline_cache_root as cache_root
from .cases import is_suite_file, suite_cases

__all__ = ["RECORD_GRID", "RECORD_RTOL", "RECORD_FORMAT", "Baseline", "cache_root", "case_problem", "case_key",
           "case_scenario_path", "record_path", "read_record", "record_status", "baseline_of_record", "regenerate_record"]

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
        return load_scenario(case_scenario_path(case), transmission=case.transmission), None
    cyc = load_cycle(case.source)
    if case.from_s is not None:
        cyc = cyc.window(case.from_s, cyc.time_s[-1] if case.until_s is None else case.until_s)
    elif case.until_s is not None:
        cyc = cyc.until(case.until_s)
    return cyc, load_parameters("series-hev")


def case_scenario_path(case):
    """A route case's scenario: a shipped name as it is, a relative ``.toml`` path from its suite file's folder
    (:class:`~dp_hev.closed_loop.cases.Case`)."""
    p = Path(case.source)
    if p.suffix == ".toml" and not p.is_absolute() and case.folder:
        return Path(case.folder) / p
    return case.source


def case_key(case, grid: Grid, problem=None) -> str:
    """The run identity of the case's baseline on ``grid`` (what the cache and the record are keyed by)."""
    from ..dp.ratio_treatment import ratio_treatment
    from ..dp.solver import SolverSettings
    obj, params = problem if problem is not None else case_problem(case)
    if case.kind == "route":
        return run_key(obj, grid, SolverSettings(ratio_mode=ratio_treatment(case.transmission).mode))
    return cycle_key(obj, params, case.transmission, grid)


def record_path(origin: str) -> Path:
    """The store of the baselines of record of the cases the suite ``origin`` defines: shipped for a shipped suite,
    beside the suite file for one of the user's (``my-suite.toml`` -> ``my-suite.zarr.zip``)."""
    from ..base.resources import data_dir
    if is_suite_file(origin):
        return Path(origin).with_suffix(".zarr.zip")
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
    for case in suite_cases(origin):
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
        spec = RunSpec(baseline_label(key), str(case_scenario_path(case)), case.transmission, mode)
        r = RunLibrary(root, grid, progress=progress).result(spec)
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


def _solve_to_record(case, grid: Grid, rtol: float, progress: bool, say, problem=None):
    """A route: :func:`~dp_hev.dp.tolerance.solve_to_tolerance` (a banded grid gains levels until the estimate is at
    most ``rtol`` x fuel or a limit stops it: the repair cost, the finest grid, the feasibility, time, memory; then
    its finest level is kept). A cycle: one solve on ``grid`` (its estimate is a few hundredths of a percent).
    ``problem``: the case's, if already loaded (:func:`case_problem`). Returns ``(solution, problem)``."""
    problem = case_problem(case) if problem is None else problem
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
                      out: str | Path | None = None, progress: bool = False, say=_say, force: bool = False,
                      only=None) -> Path:
    """Solve every case of suite ``origin`` (refined towards ``rtol``, see :func:`_solve_to_record`) and write the
    store of baselines of record at ``out`` (default: the shipped location, :func:`record_path`).

    A case whose baseline in the existing store still matches the code (its run identity, the same ``rtol`` and
    start grid) is kept as it is unless ``force``. The cases go into a work folder beside the store
    (``.NAME.work``), which is zipped and renamed into place at the end: an interrupted regeneration leaves the old
    store as it was, and the next one resumes from the work folder (its matching cases are kept too). The store's
    lock (:func:`~dp_hev.base.locks.store_lock`) is held meanwhile: a second regeneration of it is refused.

    ``only`` (case names): solve these again (as ``force`` would), and keep every other case whose stored baseline
    matches the code even where its estimate stopped short of ``rtol`` (a case refined as far as its limits allow
    is not solved again for a change that concerns another). A case outside ``only`` that does not match the code
    is solved as usual.
    """
    everything = suite_cases(origin)
    cases = [c for c in everything if c.origin == origin]
    if not cases:
        raise InputError(f"--suite {origin!r} defines no cases of its own (it extends {everything[0].origin!r}: "
                         f"regenerate that one)")
    if only is not None:
        only = set(only)
        unknown = sorted(only - {c.name for c in cases})
        if unknown or not only:
            raise InputError(f"--cases {','.join(unknown) or '(none)'}: not a case of suite {origin!r}; its cases: "
                             f"{', '.join(c.name for c in cases)}")
    grid = load_grid(grid) if isinstance(grid, str) else grid
    path = Path(out) if out is not None else record_path(origin)
    if not path.parent.is_dir():
        raise InputError(f"--out {path}: directory {path.parent} does not exist")
    # one writer at a time: a second regeneration of the same store is refused with its holder named
    with store_lock(path):
        _regenerate(origin, cases, grid, rtol, path, progress, say, force, only)
    _read.cache_clear()
    _read_trajectory.cache_clear()
    return path


def _regenerate(origin: str, cases: list, grid: Grid, rtol: float, path: Path, progress: bool, say,
                force: bool, only: set | None = None) -> None:
    import datetime

    import zarr

    work = path.with_name(f".{path.name}.work")
    tmp_zip = path.with_name(f".{path.name}.partial")
    if force:
        shutil.rmtree(work, ignore_errors=True)
    root = zarr.open_group(work, mode="a", zarr_format=3)
    old = _read(str(path), path.stat().st_mtime_ns) if path.exists() else {}
    names = []
    try:
        for i, case in enumerate(cases, start=1):
            problem = case_problem(case)
            names.append(case.name)
            again = force or (only is not None and case.name in only)
            met = only is None             # outside --cases, a match is kept even if it stopped short of rtol
            if not again and _kept(root, case, problem, rtol, grid, met):
                say(f"{case.name} ({i}/{len(cases)}): kept (solved by the interrupted run before)")
                continue
            if not again and _kept_from_store(path, old.get(case.name), work, case, problem, rtol, grid, met):
                say(f"{case.name} ({i}/{len(cases)}): kept (its stored baseline matches this code)")
                continue
            sol, problem = _solve_to_record(case, grid, rtol, progress, say, problem)
            summary = json_safe(sol.summary) | {"record_rtol": rtol, "dp_hev_version": __version__}
            if case.name in root:
                del root[case.name]
            group = root.create_group(case.name)
            sol.trajectory.to_zarr(work, group=f"{case.name}/trajectory", mode="w", zarr_format=3,
                                   consolidated=False)
            # the attributes last: a case is complete (and kept by a resumed run) once they are written
            group.attrs.update({"case": case.name, "kind": case.kind, "source": case.source,
                                "transmission": case.transmission, "key": case_key(case, sol.grid, problem),
                                "grid": sol.grid.to_dict(), "start_grid": grid.to_dict(), "summary": summary,
                                "solved_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")})
        for name in list(root.group_keys()):
            if name not in names:
                del root[name]            # a case the suite no longer has
        root.attrs.update({"format": RECORD_FORMAT, "suite": origin, "cases": names, "dp_hev_version": __version__,
                           "rtol": rtol, "start_grid": grid.to_dict()})
        with zipfile.ZipFile(tmp_zip, "w", zipfile.ZIP_DEFLATED) as zf:
            # deflated: the arrays are compressed by zarr's codec already, but each small array's zarr.json (about
            # 0.8 kB, half of a 65-case store) is not; sorted paths make the file's layout reproducible
            for p in sorted(work.rglob("*")):
                if p.is_file():
                    zf.write(p, p.relative_to(work).as_posix())
        os.replace(tmp_zip, path)
        shutil.rmtree(work, ignore_errors=True)
    finally:
        tmp_zip.unlink(missing_ok=True)


def _matches(attrs, case, problem, rtol: float, grid: Grid, require_met: bool = True) -> bool:
    """Whether a stored case (its group's ``attrs``) is what regenerating it now would solve: the same run identity,
    tolerance and start grid, and (``require_met``) its estimate within the tolerance (one that stopped short is
    tried again: the code may now refine further)."""
    try:
        s = attrs["summary"]
        met = s.get("fuel_error_estimate_g") is not None and s["fuel_error_estimate_g"] <= rtol * s["fuel_g"]
        return ((met or not require_met) and attrs["key"] == case_key(case, grid_from_dict(attrs["grid"]), problem)
                and s.get("record_rtol") == rtol and attrs.get("start_grid") == grid.to_dict())
    except (KeyError, TypeError, ValueError, InputError):
        return False


def _kept(root, case, problem, rtol: float, grid: Grid, require_met: bool = True) -> bool:
    return case.name in root and _matches(dict(root[case.name].attrs), case, problem, rtol, grid, require_met)


def _kept_from_store(path: Path, entry, work: Path, case, problem, rtol: float, grid: Grid,
                     require_met: bool = True) -> bool:
    """Copy ``case`` from the existing store ``path`` into the work folder ``work`` if it matches; whether it did."""
    import zarr
    if entry is None:
        return False
    store = zarr.storage.ZipStore(path, mode="r", read_only=True)
    try:
        top = zarr.open_group(store, mode="r")
        attrs = dict(top[case.name].attrs)
        # a store written before each case recorded its start grid: the store's own (one for all its cases)
        attrs.setdefault("start_grid", top.attrs.get("start_grid"))
    finally:
        store.close()
    if not _matches(attrs, case, problem, rtol, grid, require_met):
        return False
    root = zarr.open_group(work, mode="a", zarr_format=3)
    if case.name in root:
        del root[case.name]
    group = root.create_group(case.name)
    traj = _read_trajectory(str(path), path.stat().st_mtime_ns, case.name)
    traj.to_zarr(work, group=f"{case.name}/trajectory", mode="w", zarr_format=3, consolidated=False)
    group.attrs.update(attrs)
    return True
