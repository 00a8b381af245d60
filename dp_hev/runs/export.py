"""Results out of the tool: a run's trajectory and summary as CSV, Parquet, netCDF or a MATLAB file.

A trajectory has two dimensions: the points (``distance``, the stage boundaries of a route; ``time``, the samples of
a drive cycle) and the intervals between them (``segment``, ``step``: one fewer).
:func:`dp_hev.analysis.table.trajectory_table` lays it out
one row per point, an interval's values on the row of the point it starts at (the last row's are empty), every column
named with its unit (``speed [m/s]``). The summary (fuel, economy, error estimate, ...) travels with the file: CSV in a
JSON file beside it (``PATH.summary.json``), Parquet in the file's key-value metadata, netCDF in global attributes
(CF conventions: ``title``, ``source``, ``history``, ``Conventions``; nested entries as JSON text), MATLAB as a
``summary`` struct of scalars and a ``summary_json`` string. netCDF is written with SciPy (netCDF-3), so no netCDF
library is needed.
"""

from __future__ import annotations

import json
from pathlib import Path

from ..analysis.netcdf import netcdf_ready
from ..analysis.table import trajectory_table
from ..base.zarr_io import json_safe
from ..errors import InputError

__all__ = ["FORMATS", "SUFFIXES", "export_run", "netcdf_ready"]   # netcdf_ready: its 0.3 import path

FORMATS = ("csv", "parquet", "netcdf", "mat")
SUFFIXES = {"csv": ".csv", "parquet": ".parquet", "netcdf": ".nc", "mat": ".mat"}

def export_run(store: str | Path, fmt: str, out: str | Path | None = None, group: str = "trajectory",
               overwrite: bool = False) -> list[Path]:
    """Write a run store's trajectory (``group``) and summary as ``fmt`` (:data:`FORMATS`); returns the files written.

    ``group="all"`` (netCDF only): the whole run, every group, as one netCDF-4 file (:mod:`dp_hev.runs.run_tree`).

    ``out``: the file (default: the store's path with the format's suffix). Each file is written to a temporary
    sibling and renamed, so an interrupted export leaves no half-written file.

    Raises
    ------
    InputError
        An unknown format, an existing file without ``overwrite``, or Parquet without ``pyarrow`` installed.
    StoreError
        The store is missing, incomplete or has no such group.
    """
    from .store import open_run_group, open_trajectory
    if fmt not in FORMATS:
        raise InputError(f"--format {fmt!r}: allowed {', '.join(FORMATS)}")
    if group == "all" and fmt != "netcdf":
        raise InputError(f"--group all: only --format netcdf holds a whole run (its groups); {fmt} takes one "
                         "trajectory (--group trajectory or continuous_dp_stages)")
    store = Path(store)
    root = open_run_group(store)
    if group == "all":
        from .run_tree import netcdf4_engine, tree_to_netcdf
        from .store import open_run
        out = Path(out) if out is not None else store.with_suffix(SUFFIXES[fmt])
        if out.exists() and not overwrite:
            raise InputError(f"{out}: exists; use --overwrite to replace it")
        engine = netcdf4_engine()                 # before writing anything: a missing library is a one-line error
        _atomic(out, lambda p: tree_to_netcdf(open_run(store), p, engine=engine, source=store.name))
        return [out]
    summary = dict(root.attrs.get("summary") or {})
    traj = open_trajectory(store, group).load()
    out = Path(out) if out is not None else store.with_suffix(SUFFIXES[fmt])
    targets = [out] + ([out.with_name(out.name + ".summary.json")] if fmt == "csv" else [])
    for t in targets:
        if t.exists() and not overwrite:
            raise InputError(f"{t}: exists; use --overwrite to replace it")
    written = []
    if fmt == "csv":
        df = trajectory_table(traj)
        _atomic(out, lambda p: df.to_csv(p, index=False))
        _atomic(targets[1], lambda p: Path(p).write_text(json.dumps(json_safe(summary), indent=1)))
        written = targets
    elif fmt == "parquet":
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise InputError("--format parquet needs pyarrow: pip install pyarrow (or dp_hev[export])") from None
        df = trajectory_table(traj)
        meta = {"units": df.attrs["units"], "summary": json_safe(summary)}
        df.attrs = {}

        def write(p):
            import pyarrow as pa
            import pyarrow.parquet as pq
            table = pa.Table.from_pandas(df, preserve_index=False)
            table = table.replace_schema_metadata({**(table.schema.metadata or {}),
                                                   b"dp_hev": json.dumps(meta).encode()})
            pq.write_table(table, p)
        _atomic(out, write)
        written = [out]
    elif fmt == "netcdf":
        ds = netcdf_ready(traj, summary, source=store.name)
        _atomic(out, lambda p: ds.to_netcdf(p, engine="scipy"))
        written = [out]
    else:
        from scipy.io import savemat
        df = trajectory_table(traj)
        names = {c: c.split(" [")[0] for c in df.columns}
        data = {names[c]: df[c].to_numpy() for c in df.columns}
        data["units"] = {names[c]: (u or "") for c, u in df.attrs["units"].items()}
        data["summary"] = {k: v for k, v in json_safe(summary).items() if isinstance(v, (int, float, str))}
        data["summary_json"] = json.dumps(json_safe(summary))
        _atomic(out, lambda p: savemat(p, data, long_field_names=True))
        written = [out]
    return written


def _atomic(path: Path, write) -> None:
    """``write(tmp)`` then rename onto ``path`` (the temporary file is removed if writing fails)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp{path.suffix}")
    try:
        write(tmp)
        tmp.replace(path)
    finally:
        if tmp.exists():
            tmp.unlink()
