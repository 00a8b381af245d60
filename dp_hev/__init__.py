"""dp_hev: global-optimum dynamic-programming baselines for series-HEV energy management.

Distance-domain backward DP over SoC, speed and CVT ratio (MODEL.md §3) with Numba stage-cost
kernels, value functions in Zarr, forward rollout to an xarray Dataset.

Typical use::

    import dp_hev
    sc = dp_hev.load_scenario("rural-6.8km", transmission="ft")
    sol = dp_hev.solve(sc, dp_hev.load_grid("default"))
    sol.trajectory.speed.plot()
"""

from ._version import __version__
from . import accessor as _accessor  # noqa: F401  (registers the .hev xarray accessor)
from .evaluate import Evaluation, evaluate
from .errors import FieldError, InfeasibleMissionError, InputError, SolveFailedError, StoreError
from .grid import Grid, load_grid
from .motor_map import motor_efficiency_map
from .parameters import ParameterSet, load_parameters
from .rollout import rollout_store
from .route import Route, build_route, load_centreline
from .scenario import Scenario, load_scenario
from .solver import Solution, SolverSettings, solve
from .store import open_run, open_trajectory, write_run
from .sweep import open_sweep, run_sweep

__all__ = [
    "__version__", "InputError", "FieldError", "InfeasibleMissionError", "SolveFailedError", "StoreError",
    "Grid", "load_grid", "ParameterSet", "load_parameters", "Route", "build_route", "load_centreline",
    "Scenario", "load_scenario", "Solution", "SolverSettings", "solve", "open_run", "write_run",
    "rollout_store", "motor_efficiency_map", "open_sweep", "run_sweep", "open_trajectory", "evaluate", "Evaluation",
]
