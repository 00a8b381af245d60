"""Self-describing Zarr v3 stores of DP runs, written atomically.

Layout of a run store (one Zarr group per run)::

    STORE/                      attrs: format, format_version, dp_hev_version, complete, parameters,
                                       scenario, grid, solver, discretisation, mu_kg_per_s, summary
      value_function            (stage, [ratio,] speed, soc) float64, one chunk per stage, Blosc-zstd + shuffle;
                                (stage, engine_ratio, speed, soc) with engine start/stop (running block, stopped);
                                a banded solve (grid band_levels > 0) stores each boundary's window:
                                dims speed_window / ratio_window, and speed_offset, ratio_offset (stage,) give
                                the lattice index of each window's first node
      stage_multiplier          (segment,) time multiplier of each stage's cost, kg/s
      distance | ratio | speed | soc     coordinates
      segment_curvature, segment_speed_limit, segment_sin_grade   (segment,) stage geometry
      search_ratio, battery_current_grid, rollout_current_grid    control grids
      route_distance, route_curvature                             the route as the DP saw it
      trajectory/               the rolled-out trajectory (xarray Dataset, see dp_hev.dp.trajectory)

Route value functions are stored as float64 with a byte-shuffle Blosc-zstd codec: two thirds of 0.2.0's
plain zstd size on a rate-limited CVT run (measured: 64 vs 96 MB). float32 was measured and rejected: it
halves that again, but rounding the value functions flips near-tied rollout decisions, and on the rural
route the fuel rolled out from a float32 store moved by up to 3.4e-4 relative (1e-6 was the bar). Readers
convert to float64 (:func:`read_value_function`); stores of 0.2.0 read the same way.

Atomicity: a store is built under a temporary name beside its destination and renamed into place
only after its last byte is written, with ``complete = true`` set last; :func:`open_run` refuses a
store without it. A group added later (``trajectory``) is written under a temporary name inside
the store and renamed likewise.
"""

from __future__ import annotations

import shutil
from functools import partial
from pathlib import Path

import numpy as np
import xarray as xr
import zarr

from .._version import __version__
from ..base.identity import cycle_key, run_key
from ..base.zarr_io import (check_destination, json_safe, replace_atomically, temporary_sibling,
                            write_group_atomically, write_groups_atomically)
from ..errors import StoreError

__all__ = ["FORMAT", "FORMAT_VERSION", "READABLE_FORMAT_VERSIONS", "REFERENCE_FORMAT", "VALUE_DTYPE", "read_value_function",
           "write_run", "open_run", "open_run_group", "open_trajectory", "write_cycle_run", "write_reference"]

FORMAT = "dp_hev.run"
#: Version 2 (0.3.0): a banded solve's value functions hold per-boundary windows (``speed_offset``,
#: ``ratio_offset``); version 1 stores (0.2.0 and earlier 0.3 development stores, whole lattice) read unchanged.
FORMAT_VERSION = 2
#: A continuous reference store (``dp-hev compare``): trajectories on a mesh of their own, beside a run store.
REFERENCE_FORMAT = "dp_hev.continuous_reference"
READABLE_FORMAT_VERSIONS = (1, 2)

#: dtype of stored value functions: float64, so a rollout from the store reproduces the solve exactly
#: (float32 moved the rural route's rolled-out fuel by up to 3.4e-4 relative, measured).
VALUE_DTYPE = "float64"


def _value_codec():
    from zarr.codecs import BloscCodec
    return BloscCodec(cname="zstd", clevel=5, shuffle="shuffle")


def read_value_function(root: zarr.Group) -> np.ndarray:
    """The stored value functions of an open run store as float64 (whatever dtype they were stored in)."""
    return np.asarray(root["value_function"][...], dtype=np.float64)


def _add_array(root: zarr.Group, name: str, data, dim: str | tuple[str, ...], units: str, long_name: str) -> None:
    """An array with its dimension name(s), ``units`` and ``long_name`` in a store being built."""
    data = np.asarray(data)
    a = root.create_array(name, shape=data.shape, dtype=data.dtype,
                          dimension_names=(dim,) if isinstance(dim, str) else dim)
    a[...] = data
    a.attrs.update(units=units, long_name=long_name)


def _complete(tmp: Path, path: Path, root: zarr.Group, trajectory: xr.Dataset) -> None:
    """Last steps of building a run store under ``tmp``: its trajectory, ``complete = true``, rename to ``path``."""
    write_group_atomically(tmp, "trajectory", trajectory)
    root.attrs["complete"] = True
    replace_atomically(tmp, path)


def write_run(path: str | Path, solution, overwrite: bool = False) -> Path:
    """Write a :class:`~dp_hev.dp.solver.Solution` as a run store (see the module docstring)."""
    import dataclasses
    path = check_destination(path, overwrite)
    disc = solution.disc
    sc = solution.scenario
    tmp = temporary_sibling(path)
    try:
        root = zarr.open_group(tmp, mode="w", zarr_format=3)
        state = disc.ratio_mode == "state"
        # a banded solve stores each boundary's window of the lattice (offsets in speed_offset/ratio_offset)
        sp, ra = ("speed_window", "ratio_window") if disc.band is not None else ("speed", "ratio")
        if disc.n_engine == 2:
            # start/stop: the second axis is engine-running ratio nodes, then engine-stopped ones
            dims, values = ("stage", "engine_" + ra, sp, "soc"), solution.values
        else:
            dims = ("stage", ra, sp, "soc") if state else ("stage", sp, "soc")
            values = solution.values if state else solution.values[:, 0]
        arr = root.create_array("value_function", shape=values.shape, dtype=VALUE_DTYPE,
                                chunks=(1,) + values.shape[1:], dimension_names=dims, fill_value=np.nan,
                                compressors=_value_codec())
        arr[...] = values
        arr.attrs.update(units="kg", long_name="value function: optimal cost-to-go (fuel + mu * time)")
        if disc.n_engine == 2:
            arr.attrs.update(engine_states=["running", "stopped"],
                             engine_ratio="index = engine_state * n_ratio + ratio node")

        add = partial(_add_array, root)
        add("stage", disc.edges_m, "stage", "m", "stage boundary distance")
        add("speed", disc.speeds_m_per_s, "speed", "m/s", "speed node")
        add("soc", disc.socs, "soc", "1", "state-of-charge node")
        if state:
            add("ratio", disc.ratios, "ratio", "1", "CVT ratio node")
        if disc.band is not None:
            add("speed_offset", disc.band.speed_offset, "stage", "1",
                "lattice index of the first speed node of each boundary's window")
            add("ratio_offset", disc.band.ratio_offset, "stage", "1",
                "lattice index of the first ratio node of each boundary's window")
        add("stage_multiplier", solution.stage_mu, "segment", "kg/s", "time multiplier of the stage cost")
        add("segment_curvature", disc.curvature_per_m, "segment", "1/m", "largest |curvature| over the stage")
        _add_array(root, "segment_curvature_points", disc.curvature_points_per_m, ("segment", "curvature_point"), "1/m",
                   "|curvature| bound at equally spaced points of the stage, where the acceleration diamond is checked")
        add("segment_speed_limit", disc.speed_limit_m_per_s, "segment", "m/s", "lowest speed limit over the stage")
        add("segment_sin_grade", disc.sin_grade, "segment", "1", "mean sin(grade) over the stage")
        add("search_ratio", disc.search_ratios, "search_ratio", "1", "ratios searched per transition (free mode)")
        add("battery_current_grid", disc.ib_grid_A, "control", "A", "backward-pass battery-current controls")
        add("rollout_current_grid", disc.ib_fine_A, "rollout_control", "A", "rollout battery-current controls")
        add("route_distance", sc.route.s_m, "route_sample", "m", "route sample distance")
        add("route_curvature", sc.route.curvature_per_m, "route_sample", "1/m", "route curvature (smoothed)")
        root.attrs.update(json_safe({
            "format": FORMAT, "format_version": FORMAT_VERSION, "dp_hev_version": __version__, "complete": False,
            # the run's identity (dp_hev.base.identity): what the run library matches a stored run on
            "run_key": run_key(sc, solution.grid, solution.settings),
            "parameters": sc.parameters.to_dict(),
            "scenario": {**sc.summary(), "source": sc.source, "speed_limit": dataclasses.asdict(sc.speed_limit)},
            "grid": solution.grid.to_dict(),
            "solver": dataclasses.asdict(solution.settings),
            "discretisation": {"ratio_mode": disc.ratio_mode, "soc_index0": disc.soc_index0,
                               # the stage boundaries themselves are the array "stage" (graded stages differ)
                               "stage_length_min_m": float(disc.stage_length_m.min()),
                               "stage_length_max_m": float(disc.stage_length_m.max()),
                               "rollout_speed_sub": disc.rollout_speed_sub, "n_stages": disc.n_stages,
                               "stop_edges": disc.stop_edges.tolist(), "stop_dwell_s": disc.stop_dwell_s.tolist(),
                               # state mode by relaxation and repair: the free-ratio value functions, whose
                               # rollout is repaired onto the rate limit (dp_hev.dp.rate_repair)
                               "rate_limit_repair": (solution.summary.get("rate_limit") or {}).get("method") == "repair"},
            "mu_kg_per_s": solution.mu,
            "multiplier_iterations": solution.iterations,
            "summary": solution.summary,
        }))
        _complete(tmp, path, root, solution.trajectory)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return path


def open_run(path: str | Path) -> xr.DataTree:
    """A run store as an ``xarray.DataTree``, lazily backed by Zarr, after :func:`open_run_group`'s checks.

    The root holds the value functions and grids, ``/trajectory`` the DP rollout, and
    ``/continuous_dp_stages`` the continuous optimum on the DP's stages once ``dp-hev compare`` ran (the reference on
    its own mesh is a store beside it, :func:`write_reference`).
    Take a trajectory out with ``tree["trajectory"].to_dataset(inherit=False)`` or :func:`open_trajectory`.
    """
    open_run_group(path)
    return xr.open_datatree(Path(path), engine="zarr", consolidated=False)


def write_cycle_run(path: str | Path, sol, overwrite: bool = False) -> Path:
    """Write a :class:`~dp_hev.dp.cycle_solver.CycleSolution` as a run store (``domain = "time"``).

    Root: ``value_function`` (dims ``step_node, soc``: row k is the fuel-to-go at the start of step k), the
    cycle (``time``, ``speed``), the per-step ``ratio`` and ``sin_grade``, the SoC nodes, and in the
    attributes the parameters, the cycle's source, grid, summary and version; group ``trajectory``.
    """
    path = check_destination(path, overwrite)
    tmp = temporary_sibling(path)
    try:
        root = zarr.open_group(tmp, mode="w", zarr_format=3)
        dims = ("step_node", "soc") if sol.values.ndim == 2 else ("step_node", "engine_state", "soc")
        arr = root.create_array("value_function", shape=sol.values.shape, dtype=VALUE_DTYPE,
                                chunks=(min(256, sol.values.shape[0]),) + sol.values.shape[1:],
                                dimension_names=dims, fill_value=np.nan, compressors=_value_codec())
        arr[...] = sol.values
        arr.attrs.update(units="kg", long_name="value function: optimal fuel-to-go")
        if sol.values.ndim == 3:
            arr.attrs.update(engine_states=["running", "stopped"])

        add = partial(_add_array, root)
        add("soc", sol.socs, "soc", "1", "state-of-charge node")
        add("cycle_time", sol.cycle.time_s, "sample", "s", "cycle time")
        add("cycle_speed", sol.cycle.speed_m_per_s, "sample", "m/s", "cycle speed")
        add("cycle_sin_grade", sol.cycle.sin_grade, "sample", "1", "sin(grade)")
        add("step_ratio", sol.demand.ratio, "step", "1", "operating ratio of each step")
        root.attrs.update(json_safe({
            "format": FORMAT, "format_version": FORMAT_VERSION, "dp_hev_version": __version__, "complete": False,
            "domain": "time", "run_key": cycle_key(sol.cycle, sol.parameters, sol.transmission, sol.grid),
            "parameters": sol.parameters.to_dict(), "transmission": sol.transmission,
            "cycle": {"name": sol.cycle.name, "source": sol.cycle.source}, "grid": sol.grid.to_dict(),
            "summary": sol.summary,
        }))
        _complete(tmp, path, root, sol.trajectory)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return path


def open_trajectory(path: str | Path, group: str = "trajectory") -> xr.Dataset:
    """A trajectory of a run store (``trajectory``, ``continuous_dp_stages``) or of a continuous reference store
    (``relaxed``, ``paper``; :func:`write_reference`) as a lazily loaded ``xarray.Dataset``.

    A route trajectory's ``time`` (s, at each stage boundary) is a non-index coordinate along ``distance``, so
    ``traj.speed.plot(x="time")`` draws against time.

    (In the :func:`open_run` tree use ``tree[group].to_dataset(inherit=False)``: the root's node
    coordinates, e.g. ``speed``, would otherwise shadow the trajectory's variables of the same name.)
    """
    root = zarr.open_group(path, mode="r") if Path(path).exists() else None
    if root is not None and root.attrs.get("format") == REFERENCE_FORMAT:
        if root.attrs.get("complete") is not True:
            raise StoreError(f"{path}: reference store is incomplete; run dp-hev compare again")
    else:
        open_run_group(path)
    if not (Path(path) / group / "zarr.json").exists():
        raise StoreError(f"{path}: has no group {group!r}")
    ds = xr.open_zarr(Path(path), group=group, consolidated=False)
    if "time" in ds.data_vars and ds["time"].dims == ("distance",):
        # stores before 0.3.0.dev1 hold a route trajectory's time as a variable; it is a coordinate now
        ds = ds.set_coords("time")
    return ds


def write_reference(path: str | Path, trajectories: dict, attrs: dict) -> Path:
    """Write a continuous reference store: one group per trajectory (``{name: Dataset}``), ``attrs`` at the root.

    The reference's stages are not the DP's, so its trajectories cannot be groups of the run store (a Zarr tree
    aligns its groups' dimensions); the store is built under a temporary name and renamed into place, replacing an
    existing one (:func:`dp_hev.base.zarr_io.write_groups_atomically`)."""
    return write_groups_atomically(path, trajectories, json_safe({"format": REFERENCE_FORMAT, "format_version": 1,
                                                                  "dp_hev_version": __version__, "complete": True,
                                                                  **attrs}))


def open_run_group(path: str | Path) -> zarr.Group:
    """Open a run store read-only as a Zarr group after checking it is complete and of a compatible format.

    Raises
    ------
    StoreError
        Missing, not a dp_hev run store, incomplete, or from an incompatible format version.
    """
    path = Path(path)
    if not path.exists():
        raise StoreError(f"{path}: store not found")
    try:
        root = zarr.open_group(path, mode="r")
    except Exception as exc:  # zarr raises several types for non-stores
        raise StoreError(f"{path}: not a Zarr store ({type(exc).__name__})") from None
    attrs = root.attrs
    if attrs.get("format") != FORMAT:
        raise StoreError(f"{path}: not a dp_hev run store (format {attrs.get('format')!r}, expected {FORMAT!r})")
    if attrs.get("format_version") not in READABLE_FORMAT_VERSIONS:
        raise StoreError(f"{path}: store format version {attrs.get('format_version')!r} is incompatible with this "
                         f"dp_hev {__version__} (reads versions {', '.join(map(str, READABLE_FORMAT_VERSIONS))})")
    if attrs.get("complete") is not True:
        raise StoreError(f"{path}: store is incomplete (interrupted run); re-run the solve")
    return root
