"""A whole run store as one netCDF-4 file: the ``.hev`` accessor of the ``xarray.DataTree`` that :func:`open_run`
returns.

``dp_hev.open_run(path).hev.to_netcdf("run.nc")`` writes every group (the root's value functions and grids,
``/trajectory``, ``/continuous_dp_stages`` once compared) with every attribute encoded for netCDF
(:func:`dp_hev.analysis.netcdf.netcdf_ready`: the parameter set, the grid and the summary as JSON text, CF global
attributes). Groups need netCDF-4, i.e. ``h5netcdf`` or ``netCDF4`` (the ``export`` extra installs h5netcdf); a
single trajectory needs neither (``traj.hev.to_netcdf``, ``dp-hev export --format netcdf``). ``xarray.open_datatree``
reads the file back; ``json.loads`` gives the nested attributes back.
"""

from __future__ import annotations

from pathlib import Path

import xarray as xr

from ..errors import InputError

# registered when xarray is imported (dp_hev.base.lazy.after_import), perhaps by a module of dp_hev half-way through
# its own import: so nothing of dp_hev but the errors at import time

__all__ = ["RunTreeAccessor", "netcdf4_engine", "tree_to_netcdf"]


def netcdf4_engine() -> str:
    """The installed xarray engine that writes netCDF-4 groups: ``h5netcdf``, else ``netcdf4``.

    Raises
    ------
    InputError
        Neither is installed.
    """
    from importlib.util import find_spec
    if find_spec("h5netcdf") is not None and find_spec("h5py") is not None:
        return "h5netcdf"
    if find_spec("netCDF4") is not None:
        return "netcdf4"
    raise InputError("a run tree has groups, which need netCDF-4: pip install h5netcdf (or dp_hev[export]); "
                     "a single trajectory needs none (--group trajectory)")


def netcdf_tree(tree: xr.DataTree, source: str = "") -> xr.DataTree:
    """A copy of ``tree`` whose every node is :func:`netcdf_ready` (the root titled a run, the others trajectories)."""
    from ..analysis.netcdf import netcdf_ready
    nodes = {}
    for node in tree.subtree:
        ds = node.to_dataset(inherit=False)    # a node's own variables: the root's coordinates would shadow others
        root = node.path == "/"
        nodes[node.path] = netcdf_ready(ds, source=source if root else "",
                                        title="dp_hev run" if root else f"dp_hev trajectory ({node.name})")
    return xr.DataTree.from_dict(nodes)


def tree_to_netcdf(tree: xr.DataTree, path: str | Path, engine: str | None = None, source: str = "") -> None:
    """Write ``tree`` (a run store's :func:`~dp_hev.runs.store.open_run`) as one netCDF-4 file at ``path``
    (``engine``: default :func:`netcdf4_engine`)."""
    netcdf_tree(tree, source).to_netcdf(path, engine=engine or netcdf4_engine())


@xr.register_datatree_accessor("hev")
class RunTreeAccessor:
    """``tree.hev.to_netcdf(path)`` on the tree of :func:`dp_hev.open_run`."""

    def __init__(self, tree: xr.DataTree):
        self._tree = tree

    def to_netcdf(self, path: str | Path, engine: str | None = None) -> None:
        """Write every group of the run as one netCDF-4 file, attributes encoded (:func:`tree_to_netcdf`)."""
        tree_to_netcdf(self._tree, path, engine)
