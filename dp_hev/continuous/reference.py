r"""The continuous optimum on its own mesh: a reference that shares nothing with the DP's discretisation.

A DP result is checked against the continuous optimum of the same OCP. Solved on the DP's own stages, that
optimum shares the DP's stage-length error (a launch over one 20 m stage, a curve's tightest point held over a
whole stage), so it cannot reveal it. :func:`reference_optimum` therefore solves the NLP
(:func:`dp_hev.continuous.nlp.solve_continuous`) on a sequence of meshes of its own — graded stages
(:mod:`dp_hev.dp.stages`) towards every point where the speed is pinned to ``v_min`` and in curves, every length
halved from one mesh to the next — at the scenario's **target** trip time, each mesh warm-started from the one
before (the first from the given trajectory, resampled), until the fuel changes by at most ``rtol`` between two
meshes.

The mesh error is first order in the stage length where a constraint on the acceleration binds along a curve, so
the last change ``delta = F_h - F_{h/2}`` also estimates the remaining error of the finest mesh: the summary
reports ``F_{h/2}``, its change and the first-order extrapolation ``F_{h/2} - delta``.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np
import xarray as xr

from ..dp.discretisation import discretise
from ..dp.ratio_treatment import ratio_treatment
from ..dp.grid import Grid, load_grid
from ..mission.scenario import Scenario
from .nlp import ContinuousSettings, ContinuousSolution, solve_continuous

__all__ = ["REFERENCE_STAGES", "MESH_RTOL", "MAX_MESHES", "ReferenceOptimum", "reference_mesh_grid",
           "reference_optimum", "resample_trajectory"]

#: The first mesh of the reference: half the default grid's stage lengths (10 m in cruise, 0.3125 m at standstill
#: growing by 1.5, curves at 0.5 m/s of curve speed per stage, the diamond checked every 0.5 m).
REFERENCE_STAGES = {"distance_step_m": 10.0, "min_distance_step_m": 0.3125, "distance_step_growth": 1.5,
                    "curvature_step_m": 0.5, "curve_speed_step_m_per_s": 0.5}

#: The reference has converged when its fuel changes by at most this share between two meshes.
MESH_RTOL = 3e-4

#: Meshes tried at most (each halves every stage length of the one before).
MAX_MESHES = 4

_SEGMENT_VARS = ("ratio", "generator_power", "battery_current", "battery_power", "brake_power", "motor_current")


@dataclass
class ReferenceOptimum:
    """Result of :func:`reference_optimum`.

    Attributes
    ----------
    solution : ContinuousSolution
        The finest mesh's solution (its exact-model re-simulation in ``solution.trajectory``).
    meshes : list of dict
        One record per mesh: ``stages``, ``stage_length_min_m``, ``stage_length_max_m``, ``fuel_g`` (re-simulated),
        ``change_g`` (the mesh before's fuel less this one's; None for the first), ``ipopt_status``, ``all_constraints_ok``,
        ``wall_time_s``.
    converged : bool
        Whether the last change is at most ``rtol`` of the fuel.
    rtol : float
    """
    solution: ContinuousSolution
    meshes: list = field(default_factory=list)
    converged: bool = False
    rtol: float = MESH_RTOL

    @property
    def fuel_g(self) -> float:
        """The finest mesh's fuel at the target trip time, g."""
        return float(self.meshes[-1]["fuel_g"])

    @property
    def change_g(self) -> float | None:
        """``F_h - F_{h/2}``: how much the last mesh lowered the fuel, g (None with one mesh)."""
        return self.meshes[-1]["change_g"]

    @property
    def extrapolated_fuel_g(self) -> float | None:
        """First-order extrapolation to zero stage length, ``F_{h/2} - (F_h - F_{h/2})``, g."""
        return None if self.change_g is None else self.fuel_g - self.change_g

    def summary(self) -> dict:
        """JSON-ready facts: fuel, change, extrapolation, convergence and every mesh."""
        return {"fuel_g": self.fuel_g, "change_g": self.change_g, "extrapolated_fuel_g": self.extrapolated_fuel_g,
                "converged": self.converged, "rtol": self.rtol, "meshes": self.meshes,
                "trip_time_s": self.solution.summary["trip_time_s"],
                "ipopt_status": self.solution.summary["ipopt_status"],
                "all_constraints_ok": self.solution.summary["all_constraints_ok"]}


def reference_mesh_grid(mesh: int = 0, stages: dict | None = None) -> Grid:
    """The grid of the reference's mesh number ``mesh`` (0 = the first): every stage length of ``stages`` (default
    :data:`REFERENCE_STAGES`; the cruise stage included, unlike the DP's levels) halved ``mesh`` times. Its speed,
    SoC and ratio steps are not used by the continuous solver."""
    f = 0.5 ** mesh
    g = dataclasses.replace(load_grid("default"), name=f"reference-{mesh}", band_levels=0, rate_limit_method="lattice",
                            **(stages or REFERENCE_STAGES))
    return dataclasses.replace(g.stages_scaled(f), distance_step_m=g.distance_step_m * f)


def resample_trajectory(traj: xr.Dataset, edges_m: np.ndarray) -> xr.Dataset:
    """A warm start on other stages: the states interpolated at ``edges_m``, the stage controls at their midpoints.

    Parameters
    ----------
    traj : xarray.Dataset
        A trajectory (dims ``distance``, ``segment``) with ``speed``, ``soc`` and the stage controls the NLP starts
        from (``ratio``, ``generator_power``, ``battery_current``, ``battery_power``, ``brake_power``,
        ``motor_current``; ``ratio_node`` in ``state`` mode).
    edges_m : (K+1,) the new stage boundaries, m.
    """
    d = np.asarray(traj.distance.values, float)
    seg = np.asarray(traj.segment.values, float)
    mid = 0.5 * (edges_m[:-1] + edges_m[1:])
    out = {n: ("distance", np.interp(edges_m, d, np.asarray(traj[n].values, float))) for n in ("speed", "soc")}
    if "ratio_node" in traj:
        out["ratio_node"] = ("distance", np.interp(edges_m, d, np.asarray(traj.ratio_node.values, float)))
    for n in _SEGMENT_VARS:
        if n in traj:
            out[n] = ("segment", np.interp(mid, seg, np.nan_to_num(np.asarray(traj[n].values, float))))
    return xr.Dataset(out, coords={"distance": edges_m, "segment": mid})


def reference_optimum(scenario: Scenario, warm: xr.Dataset, ratio_mode: str | None = None,
                      settings: ContinuousSettings = ContinuousSettings(), rtol: float = MESH_RTOL,
                      max_meshes: int = MAX_MESHES, stages: dict | None = None, progress=None) -> ReferenceOptimum:
    """The continuous optimum at the target trip time on meshes of its own, refined until converged.

    Parameters
    ----------
    scenario : Scenario
    warm : xarray.Dataset
        A trajectory of the mission on any stages (a DP rollout) to start the first mesh from.
    ratio_mode : {"fixed", "free", "state"}, optional
        The transmission's default if None.
    settings : ContinuousSettings
    rtol : float
        Convergence: the fuel's change between two meshes at most ``rtol`` of it.
    max_meshes : int
        Meshes tried at most (the last one is reported, converged or not).
    stages : dict, optional
        The first mesh's stage keys (default :data:`REFERENCE_STAGES`).
    progress : callable, optional
        A tqdm-like factory (:func:`dp_hev.base.progress.progress_bar`): one step per mesh.
    """
    mode = ratio_treatment(scenario.transmission, ratio_mode).mode
    meshes: list[dict] = []
    sol = None
    traj = warm
    bar = progress(total=max_meshes, desc=f"{scenario.name} continuous reference", unit="mesh") if progress else None
    converged = False
    for i in range(max_meshes):
        disc = discretise(scenario, reference_mesh_grid(i, stages), mode)
        t0 = time.perf_counter()
        sol = solve_continuous(scenario, disc, resample_trajectory(traj, disc.edges_m), settings,
                               trip_time_s=scenario.trip_time_s)
        fuel = float(sol.summary["fuel_g"])
        change = None if not meshes else meshes[-1]["fuel_g"] - fuel
        meshes.append({"stages": int(disc.n_stages), "stage_length_min_m": float(disc.stage_length_m.min()),
                       "stage_length_max_m": float(disc.stage_length_m.max()), "fuel_g": fuel, "change_g": change,
                       "ipopt_status": sol.summary["ipopt_status"],
                       "all_constraints_ok": bool(sol.summary["all_constraints_ok"]),
                       "wall_time_s": time.perf_counter() - t0})
        traj = sol.trajectory
        if bar is not None:
            bar.set_postfix_str(f"{disc.n_stages} stages: {fuel:.3f} g" + ("" if change is None else f" ({-change:+.4f} g)"))
            bar.update(1)
        if change is not None and abs(change) <= rtol * fuel:
            converged = True
            break
    if bar is not None:
        bar.close()
    return ReferenceOptimum(sol, meshes, converged, rtol)
