"""The ``dp-hev`` command line.

Every user error (bad file, bad argument, infeasible mission, existing or incomplete store) ends with
one line ``dp-hev: error: ...`` on stderr and exit status 2; Ctrl-C ends with status 130. Nothing is
left half-written: stores are written under a temporary name and renamed into place when complete.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import warnings
from pathlib import Path

from ._version import __version__
from .errors import InputError, SolveFailedError

__all__ = ["main", "build_parser"]


def _parameters_arg(args):
    """The parameter set named by ``--parameters`` (overriding the scenario's), or None."""
    if getattr(args, "parameters", None) is None:
        return None
    from .model.parameters import load_parameters
    return load_parameters(args.parameters)


def _cmd_info(args) -> int:
    from .mission.scenario import load_scenario
    sc = load_scenario(args.scenario, transmission=args.transmission, parameters=_parameters_arg(args))
    info = {**sc.summary(), **sc.route_facts()}
    if args.json:
        print(json.dumps(info, indent=2))
    else:
        print(f"scenario        {info['name']}: {sc.description}")
        print(f"length          {info['length_m']:.1f} m")
        print(f"average speed   {info['average_speed_km_per_h']:.2f} km/h -> trip time {info['trip_time_s']:.2f} s")
        if info["stops"]:
            print(f"stops           {info['stops']} intermediate, {info['dwell_time_s']:g} s of dwell -> driving time "
                  f"{info['driving_time_s']:.2f} s")
        print(f"speed limit     max {info['speed_limit_max_m_per_s'] * 3.6:.1f} km/h"
              + (f", {info['speed_limit_segments']} segments" if info["speed_limit_segments"] else ""))
        print(f"curvature       max {info['max_curvature_per_m']:.4f} 1/m (limit {info['curvature_limit_per_m']:g}; "
              f"clipped at {info['clipped_curvature_points']} of {info['route_samples']} samples; "
              f"smoothing {info['smoothing_m']:g} m)")
        if info["has_elevation"]:
            print(f"grade           max {info['grade_max']:.2%}, 1st/99th percentile {info['grade_p01']:+.2%} / "
                  f"{info['grade_p99']:+.2%}, elevation gain {info['elevation_gain_m']:.1f} m "
                  f"(elevation smoothing {info['elevation_smoothing_m']:g} m)")
        else:
            print("grade           flat (no elevation in the route)")
        if info["dropped_points"] or info["parts_joined"] > 1:
            print(f"route file      {info['parts_joined']} track segments joined, {info['dropped_points']} repeated "
                  f"points dropped")
        print(f"transmission    {info['transmission']}   parameters {info['parameters']}")
    return 0


def _cmd_route(args) -> int:
    from .mission.osm import parse_lat_lon, route_from_osm, write_route_scenario
    origin = parse_lat_lon(args.from_, "--from")
    dest = parse_lat_lon(args.to, "--to")
    via = [parse_lat_lon(v, f"--via #{i + 1}") for i, v in enumerate(args.via or [])]
    route = route_from_osm(args.osm_file, origin, dest, via, args.weight)
    scen, geo, v_ave = write_route_scenario(route, args.out, args.route_out, args.name, args.average_speed,
                                            args.transmission, args.stops, args.signal_dwell, args.overwrite)
    facts = {"scenario": str(scen), "route_file": str(geo), "length_m": route.length_m, "average_speed_km_per_h": v_ave,
             "speed_limit_shares": {f"{k:g}": v for k, v in route.limit_shares().items()},
             "speed_limit_segments": len(route.limits), "points": {k: sum(p["kind"] == k for p in route.points)
                                                                  for k in sorted({p["kind"] for p in route.points})},
             "roads": list(route.road_names), "snap_distance_m": list(route.snap_m)}
    if args.json:
        print(json.dumps(facts, indent=2))
    else:
        shares = ", ".join(f"{k} km/h {v:.0%}" for k, v in facts["speed_limit_shares"].items())
        print(f"route           {route.length_m:.0f} m via {', '.join(route.road_names[:8])}")
        print(f"speed limits    {shares} ({len(route.limits)} segments, from maxspeed or the class default)")
        print(f"signals, signs  " + (", ".join(f"{n} {k}" for k, n in facts["points"].items()) or "none"))
        print(f"waypoints       snapped within {max(route.snap_m):.0f} m")
        print(f"wrote {geo} and {scen} (average speed {v_ave:g} km/h; edit it there)")
    return 0


def _cmd_motor_map(args) -> int:
    from .model.motor_map import motor_efficiency_map, write_motor_map
    from .model.parameters import load_parameters
    from .base.zarr_io import check_destination
    params = load_parameters(args.parameters or "series-hev")
    out = check_destination(args.out, overwrite=True) if args.out else None
    ds = motor_efficiency_map(params)
    if out is not None:
        write_motor_map(ds, out)
        print(f"wrote {out} (efficiency over {ds.sizes['speed']} speeds x {ds.sizes['torque']} torques)")
    if args.png:
        import matplotlib
        matplotlib.use("Agg")
        from .analysis.plotting import plot_motor_map
        ax = plot_motor_map(ds)
        ax.figure.savefig(args.png, dpi=130)
        print(f"wrote {args.png}")
    eff = ds.efficiency
    peak = eff.where(eff == eff.max(), drop=True)
    print(f"peak efficiency {float(eff.max()):.4f} at {float(peak.speed[0]):.0f} rad/s, {float(peak.torque[0]):.0f} N m; "
          f"torque limit {float(ds.torque_max.max()):.1f} N m")
    return 0


def _peak_rss_bytes() -> int:
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # Linux reports KiB


def _default_store_name(sc, mode, grid) -> Path:
    return Path(f"{sc.name}_{sc.transmission}_{mode}_{grid.name}.zarr")


def _open_checkpoint(args, out, sc, grid, settings):
    """The checkpoint of this solve: resumed (``--resume``), or new; refuses to clobber one silently."""
    import dataclasses
    from .dp.checkpoint import Checkpoint, checkpoint_path, fingerprint
    from .dp.discretisation import discretise
    disc = discretise(sc, grid, settings.ratio_mode)
    key = fingerprint(__version__, sc.parameters.to_dict(), sc.summary(), sc.source, dataclasses.asdict(sc.speed_limit),
                      sc.route.s_m, sc.route.curvature_per_m, sc.route.sin_grade, grid.to_dict(),
                      dataclasses.asdict(settings), list(disc.value_shape))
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


def _cmd_solve_cycle(args) -> int:
    from .dp.cycle_solver import solve_cycle
    from .mission.drive_cycle import load_cycle
    from .dp.grid import load_grid
    from .model.parameters import load_parameters
    from .base.zarr_io import check_destination
    from .runs.store import write_cycle_run
    if args.ratio_mode not in (None, "fixed" if args.transmission != "cvt" else "free"):
        raise InputError(f"--ratio-mode {args.ratio_mode} with --cycle: cycles use 'fixed' (FT) or 'free' (CVT)")
    cyc = load_cycle(args.cycle)
    if args.until_s is not None:
        cyc = cyc.until(args.until_s)
    tr = args.transmission or "ft"
    grid = load_grid(args.grid)
    params = load_parameters(args.parameters or "series-hev")
    out = check_destination(args.out or f"{cyc.name.replace('[', '_').replace(']', '')}_{tr}_{grid.name}.zarr",
                            args.overwrite)
    sol = solve_cycle(cyc, params, tr, grid)
    write_cycle_run(out, sol, overwrite=args.overwrite)
    s = {**sol.summary, "store": str(out), "peak_memory_bytes": _peak_rss_bytes()}
    if args.json:
        print(json.dumps(s, indent=2))
    else:
        print(f"cycle {cyc.name}  {tr.upper()}, grid {grid.name}")
        print(f"  fuel           {s['fuel_g']:.2f} g   economy {s['fuel_economy_km_per_L']:.2f} km/L")
        print(f"  error estimate {_estimate_line(s)}")
        print(f"  distance       {s['distance_m']:.1f} m in {s['duration_s']:.0f} s ({s['average_speed_km_per_h']:.1f} km/h)")
        print(f"  SoC            {s['soc_initial']:.4f} -> {s['soc_final']:.4f}")
        if s.get("engine_starts") or s.get("engine_off_time_s"):
            print(f"  engine         {s['engine_starts']} starts, stopped {s['engine_off_time_s']:.0f} s (start/stop)")
        print(f"  wall time      {s['wall_time_s']:.2f} s, peak memory {s['peak_memory_bytes'] / 2 ** 30:.2f} GiB")
        print(f"  store          {out}")
    return 0


def _cmd_solve(args) -> int:
    from .dp.discretisation import default_ratio_mode
    if (args.scenario is None) == (args.cycle is None):
        raise InputError("solve: give a SCENARIO or --cycle CYCLE (one of them)")
    if args.cycle is not None:
        return _cmd_solve_cycle(args)
    if args.until_s is not None:
        raise InputError("--until-s applies to --cycle only")
    from .dp.grid import load_grid
    from .mission.scenario import load_scenario
    from .dp.solver import SolverSettings, solve
    from .base.zarr_io import check_destination
    from .runs.store import write_run
    sc = load_scenario(args.scenario, transmission=args.transmission, parameters=_parameters_arg(args))
    grid = load_grid(args.grid)
    mode = args.ratio_mode or default_ratio_mode(sc.transmission)
    out = check_destination(args.out or _default_store_name(sc, mode, grid), args.overwrite)
    settings = SolverSettings(ratio_mode=mode)
    if args.rtol is not None:
        sol = _solve_rtol(args, sc, grid, settings, out)
    else:
        if grid.band_levels:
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
    s = dict(sol.summary)
    s["store"] = str(out)
    s["peak_memory_bytes"] = _peak_rss_bytes()
    if args.json:
        print(json.dumps(s, indent=2))
    else:
        print(f"{sc.name}  {sc.transmission.upper()} ({mode}), grid {sol.grid.name}")
        print(f"  fuel           {s['fuel_g']:.2f} g   economy {s['fuel_economy_km_per_L']:.2f} km/L")
        print(f"  error estimate {_estimate_line(s)}")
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
                  f"(ratio lattice {rl['ratio_lattice_step']:.3g}, {rl['rate_limited_stages']} stages at the limit)")
        elif rl:
            print(f"  rate limit     lattice ratio state (the repair failed: {rl['repair_failed']})")
        if s.get("band_bound"):
            print("  band           a band still bound after its widenings (grid band_max_widenings): the optimum "
                  "may lie outside it")
        print(f"  store          {out}")
    return 0


def _solve_rtol(args, sc, grid, settings, out):
    """``solve --rtol``: refine until the estimate meets it; on a limit, store the finest level, then fail."""
    from .dp.solver import ToleranceNotReached, solve_to_tolerance
    from .runs.store import write_run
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


def _estimate_line(s: dict) -> str:
    """The discretisation-error estimate of a summary, in words."""
    err = s.get("fuel_error_estimate_g")
    if err is None:
        return f"none: {s.get('error_estimate_note', 'not computed')}"
    rl = s.get("rate_limit") or {}
    repair = (f" plus the rate-limit repair cost {max(rl['repair_cost_g'], 0.0):.2f} g"
              if rl.get("method") == "repair" else "")
    return (f"+-{err:.2f} g ({err / s['fuel_g']:.2%}): the optimum lies in [{s['fuel_lower_estimate_g']:.2f}, "
            f"{s['fuel_g']:.2f}] g (two-grid GCI against {s['error_estimate_grid']}{repair})")


def _cmd_rollout(args) -> int:
    from .runs.rollout import rollout_store
    t0 = time.perf_counter()
    _, s = rollout_store(args.store, write=True)
    s["wall_time_s"] = time.perf_counter() - t0
    s["store"] = str(args.store)
    if args.json:
        print(json.dumps(s, indent=2))
    else:
        when = (f"trip time {s['trip_time_s']:.2f} s (target {s['target_trip_time_s']:.2f})" if "trip_time_s" in s
                else f"cycle {s['cycle']} ({s['duration_s']:.0f} s)")
        print(f"rolled out {args.store}: fuel {s['fuel_g']:.3f} g, {s['fuel_economy_km_per_L']:.2f} km/L, "
              f"{when}, SoC {s['soc_initial']:.4f} -> {s['soc_final']:.4f}")
    return 0


def _workers(args) -> int:
    """``--workers`` checked against ``--scheduler``; default half the CPUs (each worker then runs two Numba
    threads: on 2 cores one in-process worker was faster than two processes, README)."""
    import os
    if args.workers is not None and args.scheduler:
        raise InputError("--workers and --scheduler: give one (a scheduler brings its own workers)")
    workers = max(1, (os.cpu_count() or 2) // 2) if args.workers is None else args.workers
    if not 1 <= workers <= 256:
        raise InputError(f"--workers {workers}: allowed 1-256")
    return workers


def _cmd_reproduce(args) -> int:
    from .dp.grid import load_grid
    from .studies.reproduce import format_table, reproduce
    grid = load_grid(args.grid)
    out = Path(args.out or f"reproduce-{grid.name}")
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: exists and is not a directory; choose another --out")
    if not out.parent.exists():
        raise InputError(f"{out}: parent directory {out.parent} does not exist")
    workers = _workers(args)
    res = reproduce(out, grid, progress=not args.quiet, workers=workers, scheduler=args.scheduler)
    if args.json:
        print(json.dumps(res, indent=2))
    else:
        print(format_table(res["table"]))
        print(f"\n{len(res['runs'])} runs ({sum(r['reused'] for r in res['runs'])} reused) in "
              f"{res['wall_time_s']:.0f} s; figures, stores and results.md/json in {out}/")
    return 0


def _cmd_compare(args) -> int:
    from .continuous.compare import compare, format_comparison
    from .dp.grid import load_grid
    grid = load_grid(args.grid)
    if args.out and not Path(args.out).parent.exists():
        raise InputError(f"{args.out}: parent directory {Path(args.out).parent} does not exist")
    from .continuous.reference import MAX_MESHES, MESH_RTOL
    max_meshes = MAX_MESHES if args.max_meshes is None else args.max_meshes
    mesh_rtol = MESH_RTOL if args.mesh_rtol is None else args.mesh_rtol
    if not 1 <= max_meshes <= 6:
        raise InputError(f"--max-meshes {max_meshes}: allowed 1-6 (each mesh halves every stage of the one before)")
    if not 1e-6 <= mesh_rtol <= 0.1:
        raise InputError(f"--mesh-rtol {mesh_rtol:g}: allowed in [1e-06, 0.1]")
    res = compare(args.scenario, grid, transmission=args.transmission, ratio_mode=args.ratio_mode,
                  formulation=args.formulation, store=args.out, progress=not args.quiet,
                  mesh_rtol=mesh_rtol, max_meshes=max_meshes)
    print(json.dumps(res, indent=2) if args.json else format_comparison(res))
    return 0


def _cmd_convergence(args) -> int:
    from .continuous.convergence import convergence_study, plot_convergence
    try:
        factors = tuple(float(x) for x in args.factors.split(","))
    except ValueError:
        raise InputError(f"--factors {args.factors!r}: expected comma-separated numbers, e.g. 0.5,1,2") from None
    if not factors or any(not (0.1 <= f <= 16) for f in factors):
        raise InputError(f"--factors {args.factors!r}: each factor must be in [0.1, 16]")
    from .dp.grid import load_grid
    rows = convergence_study(args.scenario, transmission=args.transmission, ratio_mode=args.ratio_mode,
                             factors=factors, base=load_grid(args.grid), progress=not args.quiet)
    if args.png:
        import matplotlib
        matplotlib.use("Agg")
        fig = plot_convergence({f"{args.scenario} {args.transmission or ''}".strip(): rows})
        fig.savefig(args.png, dpi=120)
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        ref = rows[0]["reference"]
        meshes = ", ".join(f"{m['stages']} stages: {m['fuel_g']:.3f} g" for m in ref["meshes"])
        print(f"continuous reference (own mesh, target trip time {ref['trip_time_s']:.2f} s): {ref['fuel_g']:.3f} g "
              f"({'converged' if ref['converged'] else 'NOT converged'} at {ref['rtol']:.2%}; meshes {meshes})")
        print("| stages | speed step [m/s] | SoC step | DP fuel [g] | estimate E [g] | bracket holds | gap to reference [%] "
              "| continuous on the DP's stages [g] | DP time [s] | IPOPT |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        for r in rows:
            e = r["fuel_error_estimate_g"]
            print(f"| {r['stages']} | {r['speed_step_m_per_s']:g} | {r['soc_step']:g} | {r['dp_fuel_g']:.3f} "
                  f"| {'-' if e is None else f'{e:.3f}'} | {'-' if r['bracket_holds'] is None else ('yes' if r['bracket_holds'] else 'NO')} "
                  f"| {r['gap_pct']:+.3f} | {r['continuous_dp_stages_fuel_g']:.3f} | {r['dp_wall_s']:.1f} | {r['ipopt_status']} |")
    return 0


def _cmd_sweep(args) -> int:
    from .dp.grid import load_grid
    from .mission.scenario import load_scenario
    from .studies.sweep import parse_set, run_sweep
    load_scenario(args.scenario)            # fail fast on a bad scenario, before starting a cluster
    axes = [parse_set(s) for s in args.set]
    workers = _workers(args)
    grid = load_grid(args.grid)
    ds = run_sweep(args.scenario, axes, grid, args.out, workers=workers, scheduler=args.scheduler,
                   progress=not args.quiet, retry_failed=args.retry_failed)
    n_failed = int((ds.status == 1).sum())
    if args.json:
        print(json.dumps({"store": args.out, "runs_total": ds.attrs["runs_total"],
                          "runs_solved_now": ds.attrs["runs_solved_now"], "runs_failed": n_failed,
                          "errors": json.loads(ds.attrs["errors"])}, indent=2))
    else:
        print(ds.fuel_economy_km_per_L.to_dataframe().to_string() if ds.fuel_economy_km_per_L.ndim else ds)
        print(f"\n{ds.attrs['runs_total']} runs ({ds.attrs['runs_solved_now']} solved now, {n_failed} failed) in "
              f"{args.out}; open with dp_hev.open_sweep({str(args.out)!r})")
        for rid, msg in json.loads(ds.attrs["errors"]).items():
            print(f"  failed {rid}: {msg}")
    return 0


def _cmd_suite(args) -> int:
    from .closed_loop.suite import SUITES
    if args.json:
        print(json.dumps({name: [{"case": c.name, "kind": c.kind, "source": c.source, "transmission": c.transmission,
                                  "until_s": c.until_s, "description": c.description} for c in cases]
                          for name, cases in SUITES.items()}, indent=2))
    else:
        for name, cases in SUITES.items():
            print(f"suite {name}:")
            for c in cases:
                print(f"  {c.name:20s} {c.kind:6s} {c.source}{'' if c.until_s is None else f' (0-{c.until_s:g} s)'} "
                      f"{c.transmission.upper():4s} {c.description}")
    return 0


def _cmd_score(args) -> int:
    from .base.progress import progress_bar
    from .closed_loop.suite import format_leaderboard, load_controller, score, write_score_outputs
    factory = load_controller(args.controller)
    only = [c.strip() for c in args.cases.split(",")] if args.cases else None
    res = score(factory, args.suite, args.grid, only, progress=None if args.quiet else progress_bar)
    files = write_score_outputs(res, args.out, args.controller) if args.out else {}
    if args.json:
        from .base.zarr_io import json_safe
        print(json.dumps(json_safe({k: v for k, v in res.items() if not k.startswith("_")} | {"files": files}), indent=2))
    else:
        print(format_leaderboard(res, args.controller))
        for k, v in files.items():
            print(f"wrote {v}")
    failed = [r for r in res["rows"] if "error" in r]
    for r in failed:
        print(f"dp-hev: case {r['case']} failed: {r['error']}", file=sys.stderr)
    return 1 if failed else 0


def _cmd_bench(args) -> int:
    from .studies.bench import run_benchmark, format_benchmark
    res = run_benchmark(quick=args.quick, progress=not args.quiet)
    print(json.dumps(res, indent=2) if args.json else format_benchmark(res))
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (``dp-hev: error: ...``, exit 2) instead of usage + message."""

    def error(self, message):  # noqa: D401 - argparse API
        self.exit(2, f"dp-hev: error: {message} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="dp-hev", description="Global-optimum DP baselines for series-HEV energy "
                                "management with a fixed transmission (FT) or a CVT.")
    p.add_argument("--version", action="version", version=f"dp_hev {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_Parser)

    s = sub.add_parser("info", help="describe a scenario (length, trip time, limits, curvature)")
    s.add_argument("scenario", help="shipped scenario name or path to a scenario .toml")
    s.add_argument("--transmission", choices=("ft", "cvt"))
    s.add_argument("--parameters", help="parameter set name or path (overrides the scenario's)")
    s.add_argument("--json", action="store_true", help="print JSON")
    s.set_defaults(func=_cmd_info)

    s = sub.add_parser("route", help="a route and scenario from an OpenStreetMap extract (.osm / .osm.pbf)")
    s.add_argument("osm_file", help="OpenStreetMap extract, e.g. ../shared/data/osm/monaco-2020.osm.pbf")
    s.add_argument("--from", dest="from_", required=True, metavar="LAT,LON", help="start, degrees")
    s.add_argument("--to", required=True, metavar="LAT,LON", help="destination, degrees")
    s.add_argument("--via", action="append", metavar="LAT,LON", help="intermediate waypoint (repeat, in order)")
    s.add_argument("--out", required=True, help="scenario TOML to write (the route GeoJSON goes beside it)")
    s.add_argument("--route-out", help="route GeoJSON to write (default: --out with .geojson)")
    s.add_argument("--name", help="scenario name (default: the file name)")
    s.add_argument("--average-speed", type=float, help="km/h (default 75 %% of the harmonic-mean speed limit)")
    s.add_argument("--transmission", choices=("ft", "cvt"), default="cvt")
    s.add_argument("--weight", choices=("length", "time"), default="length",
                   help="shortest path, or fastest at the legal limits")
    s.add_argument("--stops", choices=("none", "signals"), default="none",
                   help="signals: stop at every traffic signal and stop sign (stops = \"signals\" in the scenario)")
    s.add_argument("--signal-dwell", type=float, default=0.0, help="with --stops signals: wait at each, s (default 0)")
    s.add_argument("--overwrite", action="store_true", help="replace existing files")
    s.add_argument("--json", action="store_true", help="print JSON")
    s.set_defaults(func=_cmd_route)

    s = sub.add_parser("motor-map", help="compute the PMS motor efficiency map (Zarr store and/or PNG)")
    s.add_argument("--parameters", default="series-hev", help="parameter set name or path (default series-hev)")
    s.add_argument("--out", help="Zarr store to write")
    s.add_argument("--png", help="PNG figure to write")
    s.set_defaults(func=_cmd_motor_map)

    s = sub.add_parser("solve", help="solve a mission (or a drive cycle) by DP and store value functions and trajectory")
    s.add_argument("scenario", nargs="?", help="shipped scenario name or path to a scenario .toml")
    s.add_argument("--cycle", help="instead of a scenario: a drive cycle (wltc3 = wltc3b, wltc3a, nedc, or a CSV "
                                   "time_s,speed_m_per_s[,grade]); the speed is prescribed, the split optimised")
    s.add_argument("--until-s", type=float, help="with --cycle: only its first seconds (e.g. 1477: WLTC low+medium+high)")
    s.add_argument("--parameters", help="parameter set name (series-hev, series-hev-epower) or path; overrides the "
                                        "scenario's (default: the scenario's; series-hev with --cycle)")
    s.add_argument("--grid", default="default", help="grid name (coarse, default, legacy, fine) or path (default: default)")
    s.add_argument("--transmission", choices=("ft", "cvt"), help="override the scenario's transmission")
    s.add_argument("--ratio-mode", choices=("fixed", "free", "state"),
                   help="ratio handling: fixed (FT), free (CVT, optimal per stage), state (CVT, rate-limited); "
                        "default fixed for FT, state for CVT")
    s.add_argument("--out", help="output Zarr store (default SCENARIO_TRANSMISSION_MODE_GRID.zarr)")
    s.add_argument("--overwrite", action="store_true", help="replace an existing output store (or checkpoint)")
    s.add_argument("--rtol", type=float, help="refine the grid (all steps halved per level) until the fuel's error "
                   "estimate is at most RTOL x fuel, e.g. 0.005")
    s.add_argument("--max-time", type=float, default=3600.0,
                   help="with --rtol: time limit in seconds; a level predicted to overrun it is not started (default 3600)")
    s.add_argument("--resume", action="store_true",
                   help="continue an interrupted solve of the same problem from its checkpoint (bit-identical result)")
    s.add_argument("--json", action="store_true", help="print the summary as JSON")
    s.add_argument("--quiet", action="store_true", help="no progress (bar or lines) on stderr")
    s.set_defaults(func=_cmd_solve)

    s = sub.add_parser("rollout", help="roll out a stored run again (new process, no backward pass)")
    s.add_argument("store", help="run store written by 'dp-hev solve'")
    s.add_argument("--json", action="store_true", help="print the summary as JSON")
    s.set_defaults(func=_cmd_rollout)

    s = sub.add_parser("reproduce", help="reproduce the paper's CVT-vs-FT study: figures, run stores, results.md/json")
    s.add_argument("--grid", default="default", help="grid name (coarse for a fast look, default, fine) or path")
    s.add_argument("--out", help="output directory (default reproduce-GRID); matching runs already there are reused")
    s.add_argument("--workers", type=int, help="local Dask worker processes for the batches of runs (default: half "
                                               "the CPUs; 1 = everything in this process)")
    s.add_argument("--scheduler", help="address of a running dask scheduler (instead of local workers)")
    s.add_argument("--json", action="store_true", help="print results.json instead of the table")
    s.add_argument("--quiet", action="store_true", help="no progress (bar or lines) on stderr")
    s.set_defaults(func=_cmd_reproduce)

    s = sub.add_parser("compare", help="the DP against the continuous optimum (CasADi + IPOPT) of the same OCP")
    s.add_argument("scenario", help="shipped scenario name or path to a scenario .toml")
    s.add_argument("--grid", default="default", help="grid name (coarse, default, legacy, fine) or path (default: default)")
    s.add_argument("--transmission", choices=("ft", "cvt"), help="override the scenario's transmission")
    s.add_argument("--ratio-mode", choices=("fixed", "free", "state"), help="as for solve")
    s.add_argument("--formulation", choices=("relaxed", "paper"), default="relaxed",
                   help="relaxed (what the DP solves) or paper (jerk-limited forces; also solves relaxed)")
    s.add_argument("--out", help="DP run store (default SCENARIO_TRANSMISSION_MODE_GRID.zarr; reused when it matches)")
    s.add_argument("--mesh-rtol", type=float,
                   help="the continuous reference is refined until its fuel changes by at most this share between two "
                        "meshes (default 3e-4, dp_hev.continuous.reference.MESH_RTOL)")
    s.add_argument("--max-meshes", type=int,
                   help="meshes of the continuous reference at most, each halving every stage of the one before "
                        "(default 4)")
    s.add_argument("--json", action="store_true", help="print the comparison as JSON")
    s.add_argument("--quiet", action="store_true", help="no progress (bar or lines) on stderr")
    s.set_defaults(func=_cmd_compare)

    s = sub.add_parser("convergence", help="DP fuel on refined grids against the continuous optimum")
    s.add_argument("scenario", help="shipped scenario name or path to a scenario .toml")
    s.add_argument("--transmission", choices=("ft", "cvt"), help="override the scenario's transmission")
    s.add_argument("--ratio-mode", choices=("fixed", "free", "state"), help="as for solve")
    s.add_argument("--grid", default="legacy",
                   help="grid whose speed and SoC steps are refined (default: legacy, the plain DP; a banded grid "
                        "keeps its number of levels)")
    s.add_argument("--factors", default="0.5,1,2", help="refinement factors of the grid's speed and SoC steps")
    s.add_argument("--png", help="write the log-log plot of the gap here")
    s.add_argument("--json", action="store_true", help="print JSON rows")
    s.add_argument("--quiet", action="store_true", help="no progress (bar or lines) on stderr")
    s.set_defaults(func=_cmd_convergence)

    s = sub.add_parser("sweep", help="Cartesian-product sweep of settings on dask.distributed, one shared Zarr store")
    s.add_argument("scenario", help="shipped scenario name or path to a scenario .toml")
    s.add_argument("--set", action="append", required=True, metavar="KEY=VALUES",
                   help="swept key (section.key of the parameter file, average_speed_km_per_h, transmission, "
                        "ratio_mode) and values V1,V2,... or START:STOP:STEP; repeat for more axes")
    s.add_argument("--grid", default="default", help="grid name or path (default: default)")
    s.add_argument("--workers", type=int, help="local worker processes (default: half the CPUs, at least 1)")
    s.add_argument("--scheduler", help="address of a running dask scheduler (instead of local workers)")
    s.add_argument("--out", required=True, help="sweep store (completed runs there are reused)")
    s.add_argument("--retry-failed", action="store_true", help="solve recorded failures again")
    s.add_argument("--json", action="store_true", help="print a JSON summary")
    s.add_argument("--quiet", action="store_true", help="no progress (bar or lines) on stderr")
    s.set_defaults(func=_cmd_sweep)

    s = sub.add_parser("suite", help="the scored suites of controller cases (list)")
    s.add_argument("action", choices=("list",), help="list the suites and their cases")
    s.add_argument("--json", action="store_true", help="print JSON")
    s.set_defaults(func=_cmd_suite)

    s = sub.add_parser("score", help="run a closed-loop controller on a suite and score it against the DP baselines")
    s.add_argument("controller", help="MODULE:ATTR of a controller class, factory or object, e.g. "
                                      "dp_hev.controllers:AdaptiveEcms")
    s.add_argument("--suite", default="standard", help="suite name (dp-hev suite list; default standard)")
    s.add_argument("--cases", help="only these cases of the suite, comma-separated")
    s.add_argument("--grid", default="coarse", help="grid of the baselines and stages (default coarse)")
    s.add_argument("--out", help="directory for results.json, trajectories.zarr and gaps.png")
    s.add_argument("--json", action="store_true", help="print the results as JSON")
    s.add_argument("--quiet", action="store_true", help="no progress (bar or lines) on stderr")
    s.set_defaults(func=_cmd_score)

    s = sub.add_parser("bench", help="benchmark the Bellman kernel and end-to-end solves")
    s.add_argument("--json", action="store_true", help="print JSON")
    s.add_argument("--quick", action="store_true", help="kernel benchmark and the straight only")
    s.add_argument("--quiet", action="store_true", help="no progress (bar or lines) on stderr")
    s.set_defaults(func=_cmd_bench)
    return p


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    """Our warnings (a suspicious route, ...) as one ``dp-hev: warning:`` line; others as Python prints them."""
    from .mission.route import RouteWarning
    if issubclass(category, RouteWarning):
        print(f"dp-hev: warning: {message}", file=sys.stderr)
    else:
        sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    warnings.showwarning = _one_line_warning
    try:
        rc = args.func(args)
        sys.stdout.flush()     # inside the try: a closed pipe surfaces here, not at interpreter exit
        return rc
    except InputError as err:
        print(f"dp-hev: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("dp-hev: interrupted; no incomplete store was left behind (an interrupted solve continues with "
              "--resume)", file=sys.stderr)
        return 130
    except MemoryError:
        print("dp-hev: error: out of memory; use a coarser grid", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # the reader went away (`dp-hev info ... | head`): stop quietly, as the Python docs advise
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
