"""dp_hev: global-optimum dynamic-programming baselines for series-HEV energy management.

Distance-domain backward DP over SoC, speed and CVT ratio (MODEL.md §3) with Numba stage-cost
kernels, value functions in Zarr, forward rollout to an xarray Dataset.

Typical use::

    import dp_hev
    sc = dp_hev.load_scenario("rural-6.8km", transmission="ft")
    sol = dp_hev.solve(sc, dp_hev.load_grid("default"))
    sol.trajectory.speed.plot()
"""

import sys as _sys

from ._version import __version__
from .analysis import accessor as _accessor  # noqa: F401  (registers the .hev xarray accessor)
from .validate.evaluate import Evaluation, evaluate
from .validate.evaluate import evaluate as _evaluate_function
from .errors import FieldError, InfeasibleMissionError, InputError, SolveFailedError, StoreError
from .dp.grid import Grid, load_grid
from .model.motor_map import motor_efficiency_map
from .model.parameters import ParameterSet, load_parameters
from .runs.rollout import rollout_store
from .mission.route import Route, build_route, load_centreline
from .closed_loop.protocol import Action, Controller, ControllerBase, Mission, Observation
from .mission.osm import route_from_osm, write_route_scenario
from .mission.scenario import Scenario, Stop, load_scenario
from .dp.solver import Solution, SolverSettings, solve
from .runs.store import open_run, open_trajectory, write_run
from .studies.sweep import open_sweep, run_sweep

# ``from dp_hev.evaluate import evaluate`` was the documented 0.2.0 import path; the module now lives in
# dp_hev.validate. Registering it under its old name keeps that path working while ``dp_hev.evaluate``
# (the attribute) stays the function.
_sys.modules.setdefault(__name__ + ".evaluate", _sys.modules[_evaluate_function.__module__])

__all__ = [
    "__version__", "InputError", "FieldError", "InfeasibleMissionError", "SolveFailedError", "StoreError",
    "Grid", "load_grid", "ParameterSet", "load_parameters", "Route", "build_route", "load_centreline",
    "Controller", "ControllerBase", "Action", "Observation", "Mission",
    "Scenario", "Stop", "load_scenario", "route_from_osm", "write_route_scenario", "Solution", "SolverSettings", "solve", "open_run", "write_run",
    "rollout_store", "motor_efficiency_map", "open_sweep", "run_sweep", "open_trajectory", "evaluate", "Evaluation",
]
