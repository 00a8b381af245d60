"""``dp-hev sweep``: a Cartesian-product sweep of settings (and of scenarios: many routes at once) on
dask.distributed, into one shared Zarr store."""

from __future__ import annotations

import json

from .options import common, workers

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    s = sub.add_parser("sweep", help="Cartesian-product sweep of settings on dask.distributed, one shared Zarr store",
                       parents=common("cluster", "json", "quiet", "retry_failed", grid="default"))
    s.add_argument("scenario", nargs="?", help="shipped scenario name or path to a scenario .toml (or --scenarios)")
    s.add_argument("--scenarios", metavar="SPEC",
                   help="many scenarios at once, a run each (instead of SCENARIO): a directory of scenario .toml "
                        "files, a glob pattern ('routes/*.toml') or names and paths separated by commas; one that "
                        "cannot be loaded or solved is recorded with its reason and the others run")
    s.add_argument("--set", action="append", default=[], metavar="KEY=VALUES",
                   help="swept key (section.key of the parameter file, average_speed_km_per_h, trip_time_s, "
                        "transmission, ratio_mode) and values V1,V2,... or START:STOP:STEP; repeat for more axes")
    s.add_argument("--out", required=True, help="sweep store (completed runs there are reused)")
    s.set_defaults(func=run)


def run(args) -> int:
    from ..dp.grid import load_grid
    from ..mission.scenario import load_scenario
    from ..errors import InputError
    from ..studies.sweep import parse_set, run_sweep, scenario_axis
    if (args.scenario is None) == (args.scenarios is None):
        raise InputError("sweep: give one SCENARIO or --scenarios SPEC (a directory, a glob or names separated by "
                         "commas)")
    axes = [parse_set(s) for s in args.set]
    if args.scenarios is not None:
        # each file is loaded by its own run: a broken one is that run's recorded failure, not the sweep's
        axes.insert(0, scenario_axis(args.scenarios))
        if any(a.key == "scenario" for a in axes[1:]):
            raise InputError("--set scenario=... and --scenarios: give the scenarios once")
    else:
        load_scenario(args.scenario)            # fail fast on a bad scenario, before starting a cluster
        if not axes:
            raise InputError("sweep: nothing to sweep; give --set KEY=VALUES (or --scenarios SPEC)")
    n = workers(args)
    grid = load_grid(args.grid)
    ds = run_sweep(args.scenario if args.scenarios is None else args.scenarios, axes, grid, args.out, workers=n,
                   scheduler=args.scheduler, progress=not args.quiet, retry_failed=args.retry_failed)
    n_failed = int((ds.status == 1).sum())
    errors = json.loads(ds.attrs["errors"])
    if args.json:
        print(json.dumps({"store": args.out, "runs_total": ds.attrs["runs_total"],
                          "runs_solved_now": ds.attrs["runs_solved_now"], "runs_failed": n_failed,
                          "errors": errors,
                          "failures": [{"point": point, "error": errors[rid]} for point, rid in _failed_points(ds)]},
                         indent=2))
        return 0
    print(_table(ds))
    print(f"\n{ds.attrs['runs_total']} runs ({ds.attrs['runs_solved_now']} solved now, {n_failed} failed) in "
          f"{args.out}; open with dp_hev.open_sweep({str(args.out)!r})")
    for point, rid in _failed_points(ds):
        print(f"  failed {point}: {errors[rid]}")
    return 0


def _table(ds) -> str:
    """One row per run: fuel, its estimate, economy and status (ok or failed)."""
    cols = ds[["fuel_g", "fuel_error_estimate_g", "fuel_economy_km_per_L"]].to_dataframe()
    cols["status"] = ["ok" if v == 0 else "failed" for v in ds.status.values.ravel()]
    return cols.to_string(float_format=lambda x: f"{x:.3f}")


def _failed_points(ds):
    """``(point, run id)`` of every failed run, the point in words (``scenario=routes/a.toml, ...``)."""
    import numpy as np
    for idx in zip(*np.nonzero(ds.status.values == 1)):
        sel = {d: ds[d].values[i] for d, i in zip(ds.status.dims, idx)}
        point = ", ".join(f"{d}={v}" for d, v in sel.items())
        yield point, f"{int(ds.run_id.values[idx]):016x}"
