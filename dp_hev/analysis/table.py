"""A trajectory as a table: one row per point, every column with its unit (``traj.hev.to_dataframe()``).

A trajectory has two dimensions: the points (``distance``, a route's stage boundaries; ``time``, a drive cycle's
samples) and the intervals between them (``segment``, ``step``: one fewer). ``Dataset.to_dataframe()`` would cross
the two (K x (K+1) rows); :func:`trajectory_table` puts an interval's values on the row of the point it starts at.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from ..errors import InputError

__all__ = ["trajectory_table", "column_name", "trajectory_dims"]


def column_name(name: str, units: str | None) -> str:
    """``name [units]`` (dimensionless ``1`` included, so every column says what it is)."""
    return f"{name} [{units}]" if units else name


def trajectory_dims(traj: xr.Dataset) -> tuple[str, str]:
    """(point dimension, interval dimension) of a trajectory."""
    sizes = dict(traj.sizes)
    for point, interval in (("distance", "segment"), ("time", "step")):
        if point in sizes and interval in sizes:
            return point, interval
    raise InputError(f"not a dp_hev trajectory: dimensions {sorted(sizes)}; expected distance/segment or time/step")


def trajectory_table(traj: xr.Dataset):
    """A trajectory as a ``pandas.DataFrame``, one row per point (module docstring).

    Returns
    -------
    pandas.DataFrame
        Columns ``name [units]``: the point coordinate first, then every variable over the points, then every
        variable over the intervals (the last row NaN there). ``df.attrs["units"]`` maps each column to its unit.
    """
    import pandas as pd
    point, interval = trajectory_dims(traj)
    n = traj.sizes[point]
    cols, units = {}, {}

    def add(name, var, values):
        u = var.attrs.get("units")
        key = column_name(name, u)
        cols[key] = values
        units[key] = u

    add(point, traj[point], np.asarray(traj[point].values, float))
    for name, var in traj.variables.items():
        if name == point or var.dims != (point,):
            continue
        add(name, var, np.asarray(var.values, float))
    for name, var in traj.variables.items():
        if name == interval or var.dims != (interval,):
            continue
        col = np.full(n, np.nan)
        col[: n - 1] = np.asarray(var.values, float)
        add(name, var, col)
    df = pd.DataFrame(cols)
    df.attrs["units"] = units
    return df
