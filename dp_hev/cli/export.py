"""``dp-hev export``: a run's trajectory and summary as CSV, Parquet, netCDF or a MATLAB file."""

from __future__ import annotations

import json

from .options import common

__all__ = ["add_parser", "run"]

_FORMATS = ("csv", "parquet", "netcdf", "mat")     # dp_hev.runs.export.FORMATS (not imported: a fast --help)


def add_parser(sub) -> None:
    s = sub.add_parser("export", help="write a run's trajectory and summary as CSV, Parquet, netCDF or MATLAB",
                       parents=common("json", "overwrite"))
    s.add_argument("store", help="run store written by 'dp-hev solve' (or compare, sweep's runs)")
    s.add_argument("--format", required=True, choices=_FORMATS,
                   help="csv (+ PATH.summary.json), parquet (needs pyarrow), netcdf (CF attributes), mat")
    s.add_argument("--out", default=None, help="output file (default: the store's path with the format's suffix)")
    s.add_argument("--group", default="trajectory",
                   help="which trajectory: trajectory (the DP's, default) or continuous_dp_stages (after compare); "
                        "all: the whole run, every group, as one netCDF-4 file (--format netcdf; needs h5netcdf)")
    s.set_defaults(func=run)


def run(args) -> int:
    from ..runs.export import export_run
    files = export_run(args.store, args.format, args.out, group=args.group, overwrite=args.overwrite)
    if args.json:
        print(json.dumps({"store": str(args.store), "format": args.format, "files": [str(f) for f in files]}))
    else:
        print(f"exported {args.store} ({args.group}) as {args.format}: {', '.join(str(f) for f in files)}")
    return 0
