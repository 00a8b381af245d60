"""The ``.hev`` xarray accessor: domain helpers on trajectories and sweep summaries.

Importing :mod:`dp_hev` registers it once xarray is imported (:func:`dp_hev.base.lazy.after_import`)::

    traj = dp_hev.open_run("run.zarr")["trajectory"].ds
    traj.hev.economy_km_per_L, traj.hev.losses(), traj.hev.plot(), traj.hev.to_netcdf("traj.nc")
    sw = dp_hev.open_sweep("sweep.zarr")
    sw.hev.optimum("transmission.ft_ratio"), sw.hev.heatmap("transmission.ft_ratio", "average_speed_km_per_h")
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from .drive_phases import phase_shares

__all__ = ["HevAccessor"]

#: Fuel density used for km/L when a Dataset does not state one (the shipped parameter file's value).
_DEFAULT_FUEL_DENSITY_KG_PER_L = 0.75


@xr.register_dataset_accessor("hev")
class HevAccessor:
    """Helpers for dp_hev Datasets: a trajectory (``distance``/``segment`` dims) or a sweep summary."""

    def __init__(self, ds: xr.Dataset):
        self._ds = ds

    # ---- trajectories
    def _need(self, *names):
        missing = [n for n in names if n not in self._ds]
        if missing:
            raise ValueError(f"not a dp_hev trajectory: missing {', '.join(missing)}")

    @property
    def fuel_g(self) -> float:
        """Fuel over the trip, g."""
        self._need("fuel_mass")
        return float(self._ds.fuel_mass[-1]) * 1e3

    @property
    def economy_km_per_L(self) -> float:
        """Fuel economy, km/L (density from the attribute ``fuel_density_kg_per_L`` or 0.75 kg/L)."""
        self._need("fuel_mass")
        rho = float(self._ds.attrs.get("fuel_density_kg_per_L", _DEFAULT_FUEL_DENSITY_KG_PER_L))
        length_km = float(self._ds.distance[-1] - self._ds.distance[0]) / 1e3
        return length_km / (float(self._ds.fuel_mass[-1]) / rho)

    def to_dataframe(self):
        """The trajectory as a ``pandas.DataFrame``, one row per point, columns ``name [units]``
        (:func:`dp_hev.analysis.table.trajectory_table`)."""
        from .table import trajectory_table
        return trajectory_table(self._ds)

    def to_netcdf(self, path, engine: str = "scipy", **kwargs) -> None:
        """Write the Dataset as netCDF with its attributes encoded (:func:`dp_hev.analysis.netcdf.netcdf_ready`:
        nested ones as JSON text, CF global attributes). ``engine``: ``"scipy"`` (netCDF-3, no netCDF library
        needed) or any xarray engine that writes; ``kwargs`` go to ``xarray.Dataset.to_netcdf``."""
        from .netcdf import netcdf_ready
        netcdf_ready(self._ds).to_netcdf(path, engine=engine, **kwargs)

    def losses(self) -> xr.Dataset:
        """Energy loss per component over the trip: ``energy_kJ`` and ``share`` (of all losses) by component."""
        from ..dp.trajectory import LOSS_COMPONENTS   # here, not at import: registering needs xarray only
        self._need(*(f"loss_{c}" for c in LOSS_COMPONENTS))
        e = np.array([float(self._ds[f"loss_{c}"].sum()) / 1e3 for c in LOSS_COMPONENTS])
        return xr.Dataset({"energy_kJ": ("component", e, {"units": "kJ", "long_name": "energy loss over the trip"}),
                           "share": ("component", e / e.sum(), {"units": "1", "long_name": "share of all losses"})},
                          coords={"component": list(LOSS_COMPONENTS)})

    def phases(self) -> dict:
        """Distance and time shares of accelerate / cruise / coast / brake (:mod:`dp_hev.analysis.drive_phases`)."""
        return phase_shares(self._ds)

    def plot(self, label: str = "trajectory", others: dict | None = None, title: str = ""):
        """Speed, SoC, ratio and powers along the route, optionally overlaid with ``others`` ({label: Dataset})."""
        from .plotting import plot_trajectories
        return plot_trajectories({label: self._ds, **(others or {})}, title=title)

    # ---- sweep summaries
    def optimum(self, dim: str, variable: str = "fuel_g") -> xr.DataArray:
        """The value of ``dim`` that minimises ``variable`` (per combination of the other swept keys)."""
        if dim not in self._ds.dims:
            raise ValueError(f"{dim!r} is not a swept key; dims are {', '.join(map(str, self._ds.dims))}")
        v = self._ds[variable]
        ok = v.notnull().any(dim)
        best = v.fillna(np.inf).idxmin(dim)
        return best.where(ok)

    def heatmap(self, x: str, y: str, variable: str = "fuel_economy_km_per_L", ax=None):
        """Heatmap of ``variable`` over two swept keys (failed runs blank); returns the Axes."""
        import matplotlib.pyplot as plt
        if ax is None:
            _, ax = plt.subplots(figsize=(6.5, 4.5), constrained_layout=True)
        da = self._ds[variable].transpose(y, x)
        da.plot(ax=ax, x=x, y=y, cmap="viridis", cbar_kwargs={"label": f"{da.attrs.get('long_name', variable)} "
                                                                        f"[{da.attrs.get('units', '')}]"})
        return ax
