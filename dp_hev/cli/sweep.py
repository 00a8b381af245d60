"""``dp-hev sweep``: a Cartesian-product sweep of settings on dask.distributed, into one shared Zarr store."""

from __future__ import annotations

import json

from .options import common, workers

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    s = sub.add_parser("sweep", help="Cartesian-product sweep of settings on dask.distributed, one shared Zarr store",
                       parents=common("scenario", "cluster", "json", "quiet", "retry_failed", grid="default"))
    s.add_argument("--set", action="append", required=True, metavar="KEY=VALUES",
                   help="swept key (section.key of the parameter file, average_speed_km_per_h, trip_time_s, "
                        "transmission, ratio_mode) and values V1,V2,... or START:STOP:STEP; repeat for more axes")
    s.add_argument("--out", required=True, help="sweep store (completed runs there are reused)")
    s.set_defaults(func=run)


def run(args) -> int:
    from ..dp.grid import load_grid
    from ..mission.scenario import load_scenario
    from ..studies.sweep import parse_set, run_sweep
    load_scenario(args.scenario)            # fail fast on a bad scenario, before starting a cluster
    axes = [parse_set(s) for s in args.set]
    n = workers(args)
    grid = load_grid(args.grid)
    ds = run_sweep(args.scenario, axes, grid, args.out, workers=n, scheduler=args.scheduler,
                   progress=not args.quiet, retry_failed=args.retry_failed)
    n_failed = int((ds.status == 1).sum())
    if args.json:
        print(json.dumps({"store": args.out, "runs_total": ds.attrs["runs_total"],
                          "runs_solved_now": ds.attrs["runs_solved_now"], "runs_failed": n_failed,
                          "errors": json.loads(ds.attrs["errors"])}, indent=2))
        return 0
    print(ds.fuel_economy_km_per_L.to_dataframe().to_string() if ds.fuel_economy_km_per_L.ndim else ds)
    print(f"\n{ds.attrs['runs_total']} runs ({ds.attrs['runs_solved_now']} solved now, {n_failed} failed) in "
          f"{args.out}; open with dp_hev.open_sweep({str(args.out)!r})")
    for rid, msg in json.loads(ds.attrs["errors"]).items():
        print(f"  failed {rid}: {msg}")
    return 0
