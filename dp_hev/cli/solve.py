"""``dp-hev solve``: a mission (or a drive cycle) by DP; the value functions and the trajectory in a run store."""

from __future__ import annotations

import json
import sys

from ..errors import InputError, SolveFailedError
from .options import common, default_store_name, estimate_line, parameters_arg, peak_rss_bytes

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    s = sub.add_parser("solve", help="solve a mission (or a drive cycle) by DP and store value functions and trajectory",
                       description="Solve a mission by DP (or, with --cycle, a prescribed drive cycle: with --cycle the "
                                   "parameter set is series-hev unless --parameters names another).",
                       parents=common("transmission", "parameters", "ratio_mode", "overwrite", "json", "quiet",
                                      grid="default"))
    s.add_argument("scenario", nargs="?", help="shipped scenario name or path to a scenario .toml")
    s.add_argument("--cycle", help="instead of a scenario: a drive cycle (wltc3 = wltc3b, wltc3a, nedc, or a CSV "
                                   "time_s,speed_m_per_s|speed_km_per_h|speed_mph[,grade]); the speed is prescribed, "
                                   "the split optimised")
    s.add_argument("--until-s", type=float, help="with --cycle: only its first seconds (e.g. 1477: WLTC low+medium+high)")
    s.add_argument("--out", help="output Zarr store (default SCENARIO_TRANSMISSION_MODE_GRID.zarr)")
    s.add_argument("--rtol", type=float, help="refine the grid (all steps halved per level) until the fuel's error "
                   "estimate is at most RTOL x fuel, e.g. 0.005")
    s.add_argument("--max-time", type=float, default=3600.0,
                   help="with --rtol: time limit in seconds; a level predicted to overrun it is not started (default 3600)")
    s.add_argument("--resume", action="store_true",
                   help="continue an interrupted solve of the same problem from its checkpoint (bit-identical result)")
    s.set_defaults(func=run)


def run(args) -> int:
    if (args.scenario is None) == (args.cycle is None):
        raise InputError("solve: give a SCENARIO or --cycle CYCLE (one of them)")
    if args.cycle is not None:
        return _solve_cycle(args)
    if args.until_s is not None:
        raise InputError("--until-s applies to --cycle only")
    from ..base.locks import store_lock
    from ..base.zarr_io import check_destination
    from ..dp.grid import load_grid
    from ..dp.ratio_treatment import ratio_treatment
    from ..dp.solver import SolverSettings
    from ..mission.scenario import load_scenario
    sc = load_scenario(args.scenario, transmission=args.transmission, parameters=parameters_arg(args))
    grid = load_grid(args.grid)
    mode = ratio_treatment(sc.transmission, args.ratio_mode, grid).mode
    out = check_destination(args.out or default_store_name(sc, mode, grid), args.overwrite)
    settings = SolverSettings(ratio_mode=mode)
    with store_lock(out):                  # one writer per store: a second one is told who is writing it
        sol = _solve_into(args, sc, grid, settings, out)
    s = dict(sol.summary)
    s["store"] = str(out)
    s["peak_memory_bytes"] = peak_rss_bytes()
    if args.json:
        print(json.dumps(s, indent=2))
    else:
        _print_summary(s, sc, mode, sol.grid.name, out)
    return 0


def _solve_into(args, sc, grid, settings, out):
    """The solve of ``solve SCENARIO`` and its store (the caller holds the store's lock)."""
    from ..dp.solver import solve
    from ..runs.store import write_run
    if args.rtol is not None:
        sol = _solve_rtol(args, sc, grid, settings, out)
    elif grid.band_levels:
        # a banded solve is a chain of short levels: no checkpoint (those are for one long plain-DP solve)
        if args.resume:
            print(f"dp-hev: grid {grid.name} is banded (band_levels = {grid.band_levels}): checkpoints cover "
                  f"plain-DP grids only; solving from the start", file=sys.stderr)
        sol = solve(sc, grid, settings, progress=not args.quiet)
        write_run(out, sol, overwrite=args.overwrite)
    else:
        ck = _open_checkpoint(args, out, sc, grid, settings)
        sol = solve(sc, grid, settings, progress=not args.quiet, checkpoint=ck)
        write_run(out, sol, overwrite=args.overwrite)
        ck.remove()
    return sol


def _print_summary(s: dict, sc, mode: str, grid_name: str, out) -> None:
    print(f"{sc.name}  {sc.transmission.upper()} ({mode}), grid {grid_name}")
    print(f"  fuel           {s['fuel_g']:.2f} g   economy {s['fuel_economy_km_per_L']:.2f} km/L")
    print(f"  error estimate {estimate_line(s)}")
    print(f"  trip time      {s['trip_time_s']:.2f} s  (target {s['target_trip_time_s']:.2f} s, "
          f"{(s['trip_time_s'] / s['target_trip_time_s'] - 1) * 100:+.3f} %), mu = {s['mu_kg_per_s']:.4e} kg/s")
    print(f"  SoC            {s['soc_initial']:.4f} -> {s['soc_final']:.4f}")
    if s.get("engine_starts") or s.get("engine_off_time_s"):
        print(f"  engine         {s['engine_starts']} starts, stopped {s['engine_off_time_s']:.0f} s (start/stop)")
    print(f"  distance       {s['distance_m']:.1f} m in {s['stages']} stages of {s['stage_length_min_m']:.3g}-"
          f"{s['stage_length_max_m']:.3g} m")
    if s.get("trip_time_jump_s"):
        slow, fast = s["trip_time_jump_s"]
        print(f"  trip time jump the trip time jumps from {slow:.2f} to {fast:.2f} s between two multipliers: the "
              f"faster side is returned (its fuel bounds the target's optimum from above)")
    print(f"  wall time      {s['wall_time_s']:.2f} s ({s['backward_passes']} backward passes), "
          f"peak memory {s['peak_memory_bytes'] / 2 ** 30:.2f} GiB")
    for lv in s.get("banded_levels", []):
        print(f"  level {lv['level']}        {lv['speed_step_m_per_s']:.4g} m/s, {lv['speed_nodes_per_boundary']:3d} speed"
              + (f" x {lv['ratio_nodes_per_boundary']} ratio" if lv['ratio_mode'] == 'state' else "")
              + f" nodes per boundary, fuel {lv['fuel_g']:9.3f} g, {lv['backward_passes']} passes, "
              f"{lv['band_widenings']} re-centred, kept {lv['transition_fraction_kept']:.1%} of the "
              f"transitions, {lv['wall_time_s']:.1f} s")
    for lv in s.get("refinement_levels", []):
        est = lv["fuel_error_estimate_g"]
        print(f"  level          {lv['grid']:18s} fuel {lv['fuel_g']:9.3f} g  estimate "
              f"{'-' if est is None else f'{est:.3f} g'}  {lv['wall_time_s']:.1f} s")
    rl = s.get("rate_limit")
    if rl and rl["method"] == "repair":
        print(f"  rate limit     relaxation {rl['relaxation_fuel_g']:.3f} g + repair {rl['repair_cost_g']:+.3f} g "
              f"(ratio lattice {rl['ratio_lattice_step']:.3g}, {rl['rate_limited_stages']} stages at the limit; "
              f"the ratio alone repaired {rl['ratio_repair_fuel_g']:.3f} g, then speeds and ratio together in "
              f"{len(rl['speed_ratio_rounds'])} rounds)")
    elif rl:
        print(f"  rate limit     lattice ratio state (the repair failed: {rl['repair_failed']})")
    if s.get("band_bound"):
        print("  band           a band still bound after its widenings (grid band_max_widenings): the optimum "
              "may lie outside it")
    print(f"  store          {out}")


def _open_checkpoint(args, out, sc, grid, settings):
    """The checkpoint of this solve: resumed (``--resume``), or new; refuses to clobber one silently."""
    from ..base.identity import run_key
    from ..dp.checkpoint import Checkpoint, checkpoint_path
    from ..dp.discretisation import discretise
    disc = discretise(sc, grid, settings.ratio_mode)
    key = run_key(sc, grid, settings, list(disc.value_shape), length=None)
    path = checkpoint_path(out)
    if path.exists():
        if args.resume:
            ck = Checkpoint.open(path, key)
            done = len(ck.progress["iterations"])
            cur = ck.progress.get("current") or {}
            print(f"dp-hev: resuming {path}: {done} backward passes done"
                  + (f", pass {done + 1} complete down to stage {cur['completed_stage']}"
                     if cur.get("completed_stage") is not None else ""), file=sys.stderr)
            return ck
        if not args.overwrite:
            raise InputError(f"{out}: an interrupted solve left a checkpoint ({path}); pass --resume to continue it "
                             f"or --overwrite to start over")
    elif args.resume:
        print(f"dp-hev: no checkpoint at {path}; solving from the start", file=sys.stderr)
    return Checkpoint.create(path, key, disc.value_shape)


def _solve_rtol(args, sc, grid, settings, out):
    """``solve --rtol``: refine until the estimate meets it; on a limit, store the finest level, then fail."""
    from ..dp.solver import ToleranceNotReached, solve_to_tolerance
    from ..runs.store import write_run
    if args.resume:
        raise InputError("--resume does not apply with --rtol (every refinement level is a new solve)")
    if not args.max_time > 0:
        raise InputError(f"--max-time {args.max_time:g}: must be a positive number of seconds")
    try:
        sol = solve_to_tolerance(sc, grid, args.rtol, settings, max_time_s=args.max_time, progress=not args.quiet)
    except ToleranceNotReached as err:
        write_run(out, err.solution, overwrite=args.overwrite)
        raise SolveFailedError(f"{err}; the finest level is stored in {out}") from None
    write_run(out, sol, overwrite=args.overwrite)
    return sol


def _solve_cycle(args) -> int:
    """``solve --cycle``: the speed is prescribed; the split (and the CVT ratio) optimised over time steps."""
    from ..base.locks import store_lock
    from ..base.zarr_io import check_destination
    from ..dp.cycle_solver import solve_cycle
    from ..dp.grid import load_grid
    from ..mission.drive_cycle import load_cycle
    from ..model.parameters import load_parameters
    from ..runs.store import write_cycle_run
    from ..dp.ratio_treatment import ratio_treatment
    ratio_treatment(args.transmission or "ft", args.ratio_mode, domain="cycle")
    cyc = load_cycle(args.cycle)
    if args.until_s is not None:
        cyc = cyc.until(args.until_s)
    tr = args.transmission or "ft"
    grid = load_grid(args.grid)
    params = load_parameters(args.parameters or "series-hev")
    out = check_destination(args.out or f"{cyc.name.replace('[', '_').replace(']', '')}_{tr}_{grid.name}.zarr",
                            args.overwrite)
    with store_lock(out):
        sol = solve_cycle(cyc, params, tr, grid)
        write_cycle_run(out, sol, overwrite=args.overwrite)
    s = {**sol.summary, "store": str(out), "peak_memory_bytes": peak_rss_bytes()}
    if args.json:
        print(json.dumps(s, indent=2))
        return 0
    print(f"cycle {cyc.name}  {tr.upper()}, grid {grid.name}")
    print(f"  fuel           {s['fuel_g']:.2f} g   economy {s['fuel_economy_km_per_L']:.2f} km/L")
    print(f"  error estimate {estimate_line(s)}")
    print(f"  distance       {s['distance_m']:.1f} m in {s['duration_s']:.0f} s ({s['average_speed_km_per_h']:.1f} km/h)")
    print(f"  SoC            {s['soc_initial']:.4f} -> {s['soc_final']:.4f}")
    if s.get("engine_starts") or s.get("engine_off_time_s"):
        print(f"  engine         {s['engine_starts']} starts, stopped {s['engine_off_time_s']:.0f} s (start/stop)")
    print(f"  wall time      {s['wall_time_s']:.2f} s, peak memory {s['peak_memory_bytes'] / 2 ** 30:.2f} GiB")
    print(f"  store          {out}")
    return 0
