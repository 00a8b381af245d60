"""Forward rollout from a stored run: a new process, no backward pass (docs/model.md §3).

:func:`rollout_store` opens a complete run store, rebuilds the discretisation from the arrays and
attributes stored in it (no scenario, route or grid file is read), rolls out from ``(v_min, SoC(0))``
with the stored value functions and per-stage multipliers, and writes group ``trajectory``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

from ..dp.band import Band
from ..dp.bellman import control_link_powers
from ..dp.discretisation import Discretisation
from ..errors import InfeasibleMissionError
from ..model.parameters import parameters_from_dict
from ..dp.speed_ratio_repair import rate_limited_path
from ..dp.refinement import repair_disc
from ..dp.paths import rollout_path_arrays
from .store import open_run_group, read_value_function
from ..base.zarr_io import write_group_atomically
from ..dp.trajectory import build_trajectory, summarise

__all__ = ["discretisation_from_store", "rollout_store"]


def discretisation_from_store(root) -> tuple[Discretisation, object]:
    """Rebuild the :class:`Discretisation` (and the parameter set) of a run store."""
    attrs = root.attrs
    params = parameters_from_dict(attrs["parameters"], where="store parameters")
    d = attrs["discretisation"]
    mode = d["ratio_mode"]
    c = params.kernel_constants(attrs["scenario"]["transmission"])
    arr = lambda name: np.asarray(root[name][...])  # noqa: E731
    if mode == "state":
        ratios = arr("ratio")
    elif mode == "fixed":
        ratios = np.array([params.transmission.ft_ratio])
    else:
        ratios = np.array([np.nan])
    ib_grid, ib_fine = arr("battery_current_grid"), arr("rollout_current_grid")
    band = None
    if "speed_offset" in root:
        shape = root["value_function"].shape
        n_e = 2 if c.start_stop else 1
        band = Band(arr("speed_offset").astype(np.int64), int(shape[-2]), arr("ratio_offset").astype(np.int64),
                    int(shape[1] // n_e) if mode == "state" else 1)
    disc = Discretisation(
        ratio_mode=mode, edges_m=arr("stage"), curvature_points_per_m=_curvature_points(root),
        speed_limit_m_per_s=arr("segment_speed_limit"), sin_grade=arr("segment_sin_grade"),
        speeds_m_per_s=arr("speed"), socs=arr("soc"), soc_index0=int(d["soc_index0"]), ratios=ratios,
        search_ratios=arr("search_ratio"), ib_grid_A=ib_grid, pb_grid_W=control_link_powers(ib_grid, c),
        ib_fine_A=ib_fine, pb_fine_W=control_link_powers(ib_fine, c), constants=c,
        rollout_speed_sub=int(d["rollout_speed_sub"]),
        # stores written before 0.3 have no stops
        stop_edges=np.asarray(d.get("stop_edges", []), np.int64), stop_dwell_s=np.asarray(d.get("stop_dwell_s", []), float),
        band=band)
    return disc, params


def _curvature_points(root) -> np.ndarray:
    """(K, P) the diamond's curvature points; a store written before 0.3.1 checked the largest at both ends."""
    if "segment_curvature_points" in root:
        return np.asarray(root["segment_curvature_points"][...])
    c = np.asarray(root["segment_curvature"][...])
    return np.stack([c, c], axis=1)


def rollout_store(path: str | Path, write: bool = True) -> tuple[xr.Dataset, dict]:
    """Roll out a stored run; returns ``(trajectory, summary)`` and (``write``) stores the trajectory.

    Raises
    ------
    StoreError
        If the store is missing, incomplete or incompatible.
    """
    root = open_run_group(path)
    if root.attrs.get("domain") == "time":
        return _rollout_cycle_store(path, root, write)
    disc, params = discretisation_from_store(root)
    values = read_value_function(root)
    if values.ndim == 3:
        values = values[:, None]
    mus = np.asarray(root["stage_multiplier"][...])
    p, done = rollout_path_arrays(disc, values, mus)
    name = root.attrs["scenario"]["name"]
    if done < disc.n_stages:
        raise InfeasibleMissionError(f"{name}: stored value functions admit no feasible control at stage {done} "
                                     f"({disc.edges_m[done]:.0f} m)")
    mode = disc.ratio_mode
    if root.attrs["discretisation"].get("rate_limit_repair"):
        # state mode by relaxation and repair: the free-ratio rollout, repaired onto the rate limit again
        p, _ = rate_limited_path(disc, p, disc.search_ratios, float(mus[0]))
        disc, mode = repair_disc(disc), "state"
    traj = build_trajectory(disc, p, np.asarray(root["route_distance"][...]), np.asarray(root["route_curvature"][...]),
                            params.primary_source.fuel_heating_value_J_per_kg)
    traj.attrs.update({"scenario": name, "ratio_mode": mode, "mu_kg_per_s": float(mus[0])})
    summary = summarise(traj, root.attrs["scenario"]["trip_time_s"], params.primary_source.fuel_density_kg_per_L)
    if write:
        write_group_atomically(path, "trajectory", traj)
    return traj, summary


def _rollout_cycle_store(path, root, write):
    """Roll a stored drive-cycle run out again from its value functions alone."""
    from ..dp.cycle_solver import cycle_demand, cycle_summary, cycle_trajectory, rollout_cycle
    from ..mission.drive_cycle import DriveCycle
    from ..dp.grid import grid_from_dict
    a = root.attrs
    params = parameters_from_dict(a["parameters"], where=f"{path}: parameters")
    grid = grid_from_dict(a["grid"])
    tr = a["transmission"]
    cyc = DriveCycle(a["cycle"]["name"], np.asarray(root["cycle_time"][...]), np.asarray(root["cycle_speed"][...]),
                     np.asarray(root["cycle_sin_grade"][...]), a["cycle"]["source"])
    search = grid.ratio_nodes(params.transmission.cvt_ratio_min, params.transmission.cvt_ratio_max,
                              grid.ratio_search_step)
    d = cycle_demand(cyc, params, tr, search)
    socs = np.asarray(root["soc"][...])
    V = read_value_function(root)
    soc0 = float(socs[int(round((params.mission.soc_initial - socs[0]) / grid.soc_step))])
    c = params.kernel_constants(tr)
    ib, engine_on = rollout_cycle(V, socs, d, soc0, c, grid.rollout_current_points)
    traj = cycle_trajectory(cyc, d, ib, soc0, params, tr, engine_on)
    summary = cycle_summary(traj, cyc, tr, grid.name, params.primary_source.fuel_density_kg_per_L)
    if write:
        write_group_atomically(path, "trajectory", traj)
    return traj, summary
