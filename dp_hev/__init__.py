"""dp_hev: global-optimum dynamic-programming baselines for series-HEV energy management.

Distance-domain backward DP over SoC, speed and CVT ratio (docs/model.md §3) with Numba stage-cost
kernels, value functions in Zarr, forward rollout to an xarray Dataset.

Typical use::

    import dp_hev
    sc = dp_hev.load_scenario("rural-6.8km", transmission="ft")
    sol = dp_hev.solve(sc, dp_hev.load_grid("default"))
    sol.trajectory.speed.plot()

The names below are imported on first use (PEP 562): ``import dp_hev`` itself loads neither xarray nor
Numba, so the command line's ``--help`` and the pytest plugin start at once. The ``.hev`` xarray
accessor is registered as soon as xarray is imported, by dp_hev or by the caller.
"""

from importlib import import_module as _import_module

from ._version import __version__
from .base.lazy import after_import as _after_import, lazy_module as _lazy_module
from .errors import FieldError, InfeasibleMissionError, InputError, SolveFailedError, StoreError

#: public name -> the module (relative to dp_hev) that defines it
_EXPORTS = {
    "Grid": "dp.grid", "load_grid": "dp.grid",
    "ParameterSet": "model.parameters", "load_parameters": "model.parameters",
    "motor_efficiency_map": "model.motor_map",
    "Route": "mission.route", "build_route": "mission.route", "load_centreline": "mission.route",
    "route_from_osm": "mission.osm", "write_route_scenario": "mission.osm",
    "Scenario": "mission.scenario", "Stop": "mission.scenario", "load_scenario": "mission.scenario",
    "Action": "simulate.protocol", "Controller": "simulate.protocol",
    "ControllerBase": "simulate.protocol", "Mission": "simulate.protocol",
    "Observation": "simulate.protocol",
    "Solution": "dp.solver", "SolverSettings": "dp.solver", "solve": "dp.solver",
    "open_run": "runs.store", "open_trajectory": "runs.store", "write_run": "runs.store",
    "rollout_store": "runs.rollout",
    "open_sweep": "studies.sweep", "run_sweep": "studies.sweep",
    "open_front": "studies.front", "run_front": "studies.front",
    "Evaluation": "validate.evaluate", "evaluate": "validate.evaluate",
}

__all__ = [
    "__version__", "InputError", "FieldError", "InfeasibleMissionError", "SolveFailedError", "StoreError",
    *_EXPORTS,
]


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'dp_hev' has no attribute {name!r}")
    value = getattr(_import_module(f".{module}", __name__), name)
    globals()[name] = value          # later lookups skip this function
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))


def _register_accessor():
    _import_module(".analysis.accessor", __name__)       # Dataset.hev
    _import_module(".runs.run_tree", __name__)           # DataTree.hev (open_run(...).hev.to_netcdf)


_after_import("xarray", _register_accessor)

# ``from dp_hev.evaluate import evaluate`` was the documented 0.2.0 import path; the module now lives in
# dp_hev.validate. Registering it under its old name (executed on first use) keeps that path working while
# ``dp_hev.evaluate`` (the attribute) stays the function.
_lazy_module(__name__ + ".validate.evaluate", alias=__name__ + ".evaluate")
# the stage demand moved from dp to the simulation room (0.4); its 0.3 path stays importable the same way (a module
# in dp could not import it back: dp sits below simulate)
_lazy_module(__name__ + ".simulate.stage_demand", alias=__name__ + ".dp.stage_demand")
