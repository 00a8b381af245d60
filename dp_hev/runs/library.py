"""A directory of run stores that solves a run only when no matching complete store exists.

Used by ``dp-hev reproduce``: every experiment asks the library for a run by a :class:`RunSpec`;
the library answers from ``ROOT/LABEL.zarr`` when that store is complete and was made by this dp_hev
version from the same parameters, scenario, grid and solver settings, and otherwise solves and writes
it (atomically, see :mod:`dp_hev.runs.store`). Re-running an interrupted reproduction therefore redoes only
the missing runs, and a changed parameter file is never answered from a stale store.
"""

from __future__ import annotations

import dataclasses
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import xarray as xr
import zarr

from .._version import __version__
from ..errors import InfeasibleMissionError, InputError, SolveFailedError
from ..dp.grid import Grid
from ..mission.scenario import Scenario, load_scenario
from ..dp.solver import SolverSettings, solve
from ..base.identity import json_safe, run_key
from ..base.locks import store_lock
from ..base.progress import forwarding
from .store import open_run_group, write_run

__all__ = ["RunSpec", "RunResult", "RunLibrary", "LOCK_WAIT_S", "baseline_cache_root"]

#: how long :meth:`RunLibrary.result` waits for another process writing the same run, s
LOCK_WAIT_S = 3600.0


def baseline_cache_root() -> Path:
    """The user cache of solved DP baselines (the scored suite's and the pytest plugin's): ``DP_HEV_BASELINE_CACHE``
    if set, else ``baselines/`` in the platform's user cache directory (``platformdirs.user_cache_dir``, e.g.
    ``~/.cache/dp_hev/baselines`` on Linux); never the working directory."""
    env = os.environ.get("DP_HEV_BASELINE_CACHE")
    if env:
        return Path(env)
    import platformdirs
    return Path(platformdirs.user_cache_dir("dp_hev", appauthor=False)) / "baselines"


def _say(text: str) -> None:
    print(f"dp-hev: {text}", file=sys.stderr)


@dataclass(frozen=True)
class RunSpec:
    """One DP run: a shipped or file scenario, a transmission and ratio mode, parameter overrides.

    Attributes
    ----------
    label : str
        File stem of the run store (``LABEL.zarr``).
    scenario : str
        Scenario name or path (:func:`dp_hev.load_scenario`).
    transmission : {"ft", "cvt"}
    ratio_mode : {"fixed", "free", "state"}
    overrides : tuple of (str, float)
        ``("section.key", value)`` parameter overrides (:meth:`dp_hev.ParameterSet.replace`).
    """
    label: str
    scenario: str
    transmission: str
    ratio_mode: str
    overrides: tuple[tuple[str, float], ...] = ()

    def build(self) -> Scenario:
        sc = load_scenario(self.scenario, transmission=self.transmission)
        if self.overrides:
            sc = sc.with_parameters(sc.parameters.replace(**dict(self.overrides)))
        return sc


@dataclass
class RunResult:
    """What an experiment needs from a run: its summary and trajectory (``None`` if it failed)."""
    spec: RunSpec
    store: Path
    summary: dict | None
    trajectory: xr.Dataset | None
    error: str | None = None
    reused: bool = False
    wall_time_s: float = 0.0


class RunLibrary:
    """Solve-or-load runs in ``root`` on one grid.

    Parameters
    ----------
    root : path
        Directory of the run stores (created if missing).
    grid : Grid
    progress : bool
        Let long solves (``state`` mode) show their own progress bars.
    """

    def __init__(self, root: str | Path, grid: Grid, progress: bool = False):
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)
        self.grid = grid
        self.progress = progress

    def _matches(self, path: Path, sc: Scenario, settings: SolverSettings) -> bool:
        """Whether the store at ``path`` holds this run: its run identity (:func:`dp_hev.base.identity.run_key`)."""
        try:
            attrs = open_run_group(path).attrs
        except InputError:
            return False
        if "run_key" in attrs:
            return attrs["run_key"] == run_key(sc, self.grid, settings)
        return self._matches_0_3(attrs, sc, settings)

    def _matches_0_3(self, attrs, sc: Scenario, settings: SolverSettings) -> bool:
        """A store written before the run identity (0.3): its recorded version, parameters, grid, settings, scenario."""
        want = {"dp_hev_version": __version__, "parameters": json_safe(sc.parameters.to_dict()),
                "grid": json_safe(self.grid.to_dict()), "solver": json_safe(dataclasses.asdict(settings))}
        if any(attrs.get(k) != v for k, v in want.items()):
            return False
        stored = attrs.get("scenario", {})
        return all(stored.get(k) == v for k, v in json_safe(sc.summary()).items())

    def _path(self, spec: RunSpec) -> Path:
        return self.root / f"{spec.label}.zarr"

    def _load(self, spec: RunSpec, sc: Scenario, settings: SolverSettings) -> RunResult | None:
        """The stored run of ``spec`` when its store matches, else None."""
        path = self._path(spec)
        t0 = time.perf_counter()
        if not (path.exists() and self._matches(path, sc, settings)):
            return None
        root = zarr.open_group(path, mode="r")
        traj = xr.open_zarr(path, group="trajectory", consolidated=False).load()
        return RunResult(spec, path, dict(root.attrs["summary"]), traj, reused=True,
                         wall_time_s=time.perf_counter() - t0)

    def results(self, specs: list[RunSpec], workers: int = 1, scheduler: str | None = None,
                progress: bool = False, on_running=None, on_done=None) -> list[RunResult]:
        """The runs of ``specs`` (in order); the missing ones are solved on ``dask.distributed`` workers
        (:func:`dp_hev.runs.batch.execute_tasks`, which passes ``on_running`` how many run and the longest's time)
        when ``workers > 1`` or a ``scheduler`` is given, else here.

        ``on_done(spec, one_off_s)``, when given, is called as each missing run is solved (a reused one is not), with
        the seconds of wall time its worker spent compiling kernels, divided among the workers (0 when solved here:
        this process's own clock counts them): a caller's bar moves run by run, not batch by batch.
        """
        if not (workers > 1 or scheduler):
            out = []
            for s in specs:
                r = self.result(s)
                out.append(r)
                if on_done is not None and not r.reused:
                    on_done(s, 0.0)
            return out
        built = {s: (s.build(), SolverSettings(ratio_mode=s.ratio_mode)) for s in specs}
        out = {s: self._load(s, *built[s]) for s in specs}
        pending = [s for s in specs if out[s] is None]
        if pending:
            from .batch import execute_tasks
            tasks = [(_solve_into, (s, self.grid.to_dict(), str(self.root.resolve())), f"dp_hev-{s.label}")
                     for s in pending]
            by_label = {s.label: s for s in pending}
            done = None if on_done is None else (lambda res, one_off: on_done(by_label[res[0]], one_off))
            errors = dict(execute_tasks(tasks, workers, scheduler, progress, desc="runs", on_running=on_running,
                                        on_done=done))
            for s in pending:
                if errors.get(s.label):
                    out[s] = RunResult(s, self._path(s), None, None, error=errors[s.label])
                else:   # solved by a worker just now: report the solve, not the load
                    r = self._load(s, *built[s])
                    r.reused, r.wall_time_s = False, float(r.summary.get("wall_time_s", r.wall_time_s))
                    out[s] = r
        return [out[s] for s in specs]

    def result(self, spec: RunSpec) -> RunResult:
        """The run of ``spec``: loaded from its store when it matches, else solved and stored.

        An infeasible mission (or a grid too coarse for it) is returned with ``error`` set and no store;
        every other error propagates.
        """
        sc = spec.build()
        settings = SolverSettings(ratio_mode=spec.ratio_mode)
        stored = self._load(spec, sc, settings)
        if stored is not None:
            return stored
        # another process (a second test session sharing the baseline cache, a second reproduce) may be solving
        # the same run: wait for it, then take its store instead of solving again
        with store_lock(self._path(spec), wait_s=LOCK_WAIT_S, on_wait=_say):
            return self._load(spec, sc, settings) or self._solve_and_store(spec, sc, settings)

    def _solve_and_store(self, spec: RunSpec, sc: Scenario, settings: SolverSettings) -> RunResult:
        path = self._path(spec)
        t0 = time.perf_counter()
        try:
            # the long rate-limited CVT solve shows its passes; on a worker every solve does, its lines go to the
            # client (dp_hev.runs.batch), which shows the longest-running one's
            sol = solve(sc, self.grid, settings,
                        progress=self.progress and (spec.ratio_mode == "state" or forwarding()))
        except (InfeasibleMissionError, SolveFailedError) as err:
            return RunResult(spec, path, None, None, error=str(err), wall_time_s=time.perf_counter() - t0)
        write_run(path, sol, overwrite=True)
        return RunResult(spec, path, json_safe(sol.summary), sol.trajectory, wall_time_s=time.perf_counter() - t0)


def _solve_into(spec: RunSpec, grid_dict: dict, root: str) -> tuple[str, str | None]:
    """Task for a worker: solve ``spec`` into ``root/LABEL.zarr``; returns ``(label, error or None)``."""
    from ..dp.grid import grid_from_dict
    r = RunLibrary(root, grid_from_dict(grid_dict), progress=forwarding()).result(spec)
    return spec.label, r.error
