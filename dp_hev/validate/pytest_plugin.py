"""pytest plugin (entry point ``pytest11``): the ``dp_hev_baseline`` fixture.

::

    def test_my_ecms(dp_hev_baseline):
        base = dp_hev_baseline("rural-6.8km", grid="coarse", transmission="ft")
        result = dp_hev.evaluate(base.scenario, my_controller(base.trajectory.speed), grid=base.grid)
        assert_near_baseline(result, base, rel=0.03)

A baseline is solved once and cached as a run store in the user cache of baselines
(:func:`dp_hev.runs.library.baseline_cache_root`: ``DP_HEV_BASELINE_CACHE`` if set, else the platform's user cache
directory, e.g. ``~/.cache/dp_hev/baselines``; never the working directory), named by a content hash of the scenario,
parameters, grid, solver settings and dp_hev version: any change to them solves a new baseline, and
an unchanged one is read back (also in later test sessions and on other machines sharing the cache).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pytest

__all__ = ["Baseline", "dp_hev_baseline"]


@dataclass
class Baseline:
    """A cached DP baseline: ``scenario``, ``grid``, ``summary``, ``trajectory`` and its ``store`` path."""
    scenario: object
    grid: object
    summary: dict
    trajectory: object
    store: Path


@pytest.fixture(scope="session")
def dp_hev_baseline(request):
    """A function ``(scenario, grid="coarse", transmission=None, ratio_mode=None) -> Baseline``."""
    from ..base.identity import baseline_label, run_key
    from ..dp.ratio_treatment import ratio_treatment
    from ..dp.grid import load_grid
    from ..runs.library import RunLibrary, RunSpec
    from ..mission.scenario import load_scenario
    from ..dp.solver import SolverSettings
    from ..runs.library import baseline_cache_root
    root = baseline_cache_root()
    memo = {}

    def get(scenario, grid="coarse", transmission=None, ratio_mode=None) -> Baseline:
        sc = load_scenario(scenario, transmission=transmission)
        g = load_grid(grid) if isinstance(grid, str) else grid
        mode = ratio_treatment(sc.transmission, ratio_mode).mode
        key = run_key(sc, g, SolverSettings(ratio_mode=mode))
        if key not in memo:
            r = RunLibrary(root, g).result(RunSpec(baseline_label(key), str(scenario), sc.transmission, mode))
            if r.summary is None:
                pytest.fail(f"dp_hev baseline for {scenario!r} on grid {g.name!r} failed: {r.error}", pytrace=False)
            memo[key] = Baseline(sc, g, r.summary, r.trajectory, r.store)
        return memo[key]

    return get
