"""What identifies a run: one content key for every cache and store that asks "was this problem solved?".

A run is identified by everything its result depends on: the mission (the scenario's summary, source, route
geometry, parameter set, speed-limit model) or the drive cycle (its samples, parameter set, transmission), the
grid, the solver settings and the dp_hev version. :func:`run_key` hashes exactly that; the checkpoint of a long
solve, the run library, the scored suite's baselines, the pytest plugin's baselines and a sweep's run ids all
use it (a sweep point is keyed by :func:`content_key` of its settings, the way 0.3 named its run groups).

Canonical form: :func:`json_safe` plain JSON (sorted keys) for values, the raw bytes (with dtype and shape) for
arrays, so two problems that differ in one route sample get different keys.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json

import numpy as np

__all__ = ["json_safe", "content_key", "run_key", "cycle_key", "baseline_label"]


def _plain(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.integer):
        return int(o)
    return str(o)


def json_safe(obj):
    """``obj`` as plain JSON types (arrays to lists, NumPy scalars to Python numbers, the rest to str)."""
    return json.loads(json.dumps(obj, default=_plain))


def content_key(*parts, length: int | None = None) -> str:
    """SHA-256 hex digest of ``parts`` (first ``length`` digits): arrays by dtype, shape and bytes, anything else
    as sorted-key JSON of its :func:`json_safe` form."""
    h = hashlib.sha256()
    for p in parts:
        if isinstance(p, np.ndarray):
            a = np.ascontiguousarray(p)
            h.update(f"{a.dtype.str}{a.shape}".encode())
            h.update(a.tobytes())
        else:
            h.update(json.dumps(json_safe(p), sort_keys=True).encode())
    digest = h.hexdigest()
    return digest if length is None else digest[:length]


def _version() -> str:
    from .._version import __version__
    return __version__


def run_key(scenario, grid, settings, *extra, length: int | None = 20) -> str:
    """The content key of solving ``scenario`` on ``grid`` with ``settings`` (a ``SolverSettings``).

    Parameters
    ----------
    scenario : dp_hev.mission.scenario.Scenario
    grid : dp_hev.dp.grid.Grid
    settings : dp_hev.dp.settings.SolverSettings
    *extra
        Further parts the caller's result depends on (e.g. a checkpoint's value-function shape).
    length : int or None
        Hex digits kept (None: all 64).
    """
    route = scenario.route
    return content_key({"kind": "route", "scenario": scenario.summary(), "source": scenario.source,
                        "parameters": scenario.parameters.to_dict(),
                        "speed_limit": dataclasses.asdict(scenario.speed_limit),
                        "grid": grid.to_dict(), "settings": dataclasses.asdict(settings), "version": _version()},
                       np.asarray(route.s_m), np.asarray(route.curvature_per_m), np.asarray(route.sin_grade),
                       *extra, length=length)


def cycle_key(cycle, parameters, transmission: str, grid, length: int | None = 20) -> str:
    """The content key of solving the drive ``cycle`` with ``parameters`` and ``transmission`` on ``grid``."""
    return content_key({"kind": "cycle", "cycle": cycle.name, "parameters": parameters.to_dict(),
                        "transmission": transmission, "grid": grid.to_dict(), "version": _version()},
                       np.asarray(cycle.time_s), np.asarray(cycle.speed_m_per_s),
                       np.asarray(cycle.sin_grade), length=length)


def baseline_label(key: str) -> str:
    """The name of a cached DP baseline's store, from its run key: one name for the suite's baselines of record and
    the pytest plugin's, so the same solve (e.g. the suite's ``rural-cvt`` and a test's ``rural-6.8km`` CVT on the
    same grid) is solved once and shared through the cache."""
    return f"baseline-{key}"
