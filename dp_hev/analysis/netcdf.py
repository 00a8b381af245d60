"""netCDF-ready copies of dp_hev Datasets: nested attributes as JSON text, CF global attributes, ``standard_name``.

netCDF attributes hold numbers, strings and flat arrays only; a dp_hev trajectory carries nested ones (the
parameter set, the grid). :func:`netcdf_ready` encodes them as JSON text (``json.loads`` gives them back) and adds
the CF global attributes ``title``, ``source``, ``history`` and ``Conventions``. Used by ``dp-hev export``,
``traj.hev.to_netcdf`` and ``dp_hev.open_run(...).hev.to_netcdf`` (a whole run tree, :mod:`dp_hev.runs.run_tree`).
"""

from __future__ import annotations

import json
from datetime import datetime, timezone

import xarray as xr

__all__ = ["STANDARD_NAMES", "netcdf_ready"]

#: CF standard names of the trajectory variables that have one.
STANDARD_NAMES = {"time": "time", "speed": "platform_speed_wrt_ground", "distance": "platform_distance"}


def netcdf_ready(ds: xr.Dataset, summary: dict | None = None, source: str = "",
                 title: str = "dp_hev trajectory") -> xr.Dataset:
    """A copy of ``ds`` that netCDF can hold: nested attributes as JSON text, booleans as 0/1, CF global attributes,
    ``standard_name`` where CF has one; ``summary`` (optional) as global attributes (scalars) plus ``summary_json``.

    The storage encodings ``ds`` was read with (Zarr chunks and codecs) are dropped: a netCDF writer chooses its
    own. ``title`` is followed by the scenario's name when ``ds`` names one."""
    from .._version import __version__
    from ..base.zarr_io import json_safe     # here: this module loads when xarray does (the accessors), zarr_io imports xarray
    out = ds.copy()

    def encode(attrs):
        enc = {}
        for k, v in attrs.items():
            v = json_safe(v)
            if isinstance(v, bool):
                enc[k] = int(v)
            elif isinstance(v, (dict, list)) or v is None:
                enc[k] = json.dumps(v)
            else:
                enc[k] = v
        return enc

    for name in out.variables:
        out.variables[name].encoding = {}
        out[name].attrs = encode(out[name].attrs)
        if name in STANDARD_NAMES:
            out[name].attrs.setdefault("standard_name", STANDARD_NAMES[name])
    attrs = encode(out.attrs)
    if summary is not None:
        s = json_safe(summary)
        for k, v in s.items():
            if isinstance(v, bool):
                attrs[f"summary_{k}"] = int(v)
            elif isinstance(v, (int, float, str)):
                attrs[f"summary_{k}"] = v
        attrs["summary_json"] = json.dumps(s)
    name = ds.attrs.get("scenario")              # a trajectory names it; a run's root holds the whole record
    name = str(name.get("name", "")) if isinstance(name, dict) else str(name or "")
    stamp = datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    attrs.update({"Conventions": "CF-1.10", "title": f"{title}{': ' + name if name else ''}",
                  "source": f"dp_hev {__version__}" + (f" ({source})" if source else ""),
                  "history": f"{stamp} exported by dp_hev {__version__}"})
    out.attrs = attrs
    return out
