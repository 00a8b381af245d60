"""``dp-hev bench``: kernel throughput against its NumPy twin, thread scaling, end-to-end solves.

Everything is measured in the same run and reported side by side, so the ratios are meaningful on
whatever machine runs it (no stored reference numbers).

*Evaluation*: one (state, control) pair of the Bellman backup whose successor SoC lies in the window:
one two-point interpolation of ``V_{k+1}``, one add, one compare (see :mod:`dp_hev.dp.bellman`).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ..base.progress import progress_bar

__all__ = ["run_benchmark", "format_benchmark"]


def _stage(scenario_name, transmission, mode, grid_name, k, parameters=None):
    from ..dp.backward import stage_table
    from ..dp.discretisation import discretise
    from ..dp.grid import load_grid
    from ..mission.scenario import load_scenario
    sc = load_scenario(scenario_name, transmission=transmission)
    if parameters is not None:
        from ..model.parameters import load_parameters
        sc = sc.with_parameters(load_parameters(parameters))
    d = discretise(sc, load_grid(grid_name), mode)
    return d, stage_table(d, k)


def _random_next_values(shape, seed=0):
    rng = np.random.default_rng(seed)
    v = np.cumsum(rng.random(shape), axis=-1)[..., ::-1] * 1e-3
    return v


#: Seconds of calls before a kernel is timed, and the shortest timed sample: a fixed-ratio stage takes only
#: ~5 ms, so single calls time the thread wake-up and the clock's ramp as much as the kernel; the benchmark
#: reports sustained throughput.
KERNEL_WARMUP_S = 0.5
KERNEL_SAMPLE_S = 0.05


def _time_kernel(fn, repeat):
    """Seconds per call of ``fn``: the best of ``repeat`` samples of back-to-back calls, each sample at least
    :data:`KERNEL_SAMPLE_S` long, after :data:`KERNEL_WARMUP_S` of warm-up calls (the first also compiles); the same
    timing as the ceiling's (:func:`dp_hev.studies.roofline.sustained_rate`)."""
    from .roofline import sustained_rate
    return 1.0 / sustained_rate(fn, 1.0, KERNEL_WARMUP_S, KERNEL_SAMPLE_S, repeat)


def kernel_benchmark(mode="fixed", parameters=None):
    """Throughput of the Bellman backup on one stage of the rural route, Numba vs NumPy twin (``parameters``: another
    parameter set, e.g. a battery table's, whose backup is then timed alone, no twin)."""
    import numba
    from ..dp import bellman as bl
    from ..dp import bellman_reference as blr
    tr = "ft" if mode == "fixed" else "cvt"
    # the kernel's throughput per evaluation does not depend on the grid; the legacy grid's whole lattice
    # is the big stage it is measured on (the banded default's windows are smaller)
    d, t = _stage("rural-6.8km", tr, mode, "legacy", 100, parameters)
    c = d.constants
    state = mode == "state"
    shape = d.value_shape[1:] if state else d.value_shape[2:]
    vn = _random_next_values(shape)
    out = np.empty_like(vn)
    counts = np.zeros(int(np.prod(shape[:-1])), np.int64)
    kern = bl.backup_ratio_state if state else bl.backup_speed

    def run():
        kern(vn, t.code, t.p_lo, t.p_hi, t.dt, t.ib_ev, d.ib_grid_A, d.pb_grid_W, d.battery_nodes, d.soc_step, 1e-3, c, out, counts)

    res = {"stage_shape": list(shape), "controls_per_transition": int(d.ib_grid_A.size + 1)}
    threads = {}
    n_max = numba.config.NUMBA_NUM_THREADS
    for n in sorted({1, n_max}):
        numba.set_num_threads(n)
        sec = _time_kernel(run, 3 if state else 10)
        threads[n] = sec
    numba.set_num_threads(n_max)
    evals = int(counts.sum())
    sec = threads[n_max]
    res.update(evaluations=evals, numba_seconds=sec, evaluations_per_second=evals / sec,
               thread_scaling={str(n): threads[1] / s for n, s in threads.items()})
    if not state and parameters is None:
        ref = blr.backup_speed
        np_sec = np.inf
        for _ in range(3):   # best of 3, like the kernel's best of N
            t0 = time.perf_counter()
            exp = ref(vn, t.code, t.p_lo, t.p_hi, t.dt, t.ib_ev, d.ib_grid_A, d.socs, 1e-3, c)
            np_sec = min(np_sec, time.perf_counter() - t0)
        fin = np.isfinite(exp)
        res.update(numpy_seconds=np_sec, speedup_vs_numpy=np_sec / sec,
                   max_abs_difference_vs_numpy=float(np.max(np.abs(out[fin] - exp[fin]))) if fin.any() else 0.0)
    return res


def _child(args, env=None):
    """Run ``python -m dp_hev ARGS`` in a fresh process; returns (json output, wall s)."""
    t = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "dp_hev", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env={**os.environ, **(env or {})}, text=True)
    out, err = proc.communicate()
    wall = time.perf_counter() - t
    if proc.returncode != 0:
        raise RuntimeError(f"dp-hev {' '.join(args)} failed: {err.strip().splitlines()[-1] if err.strip() else proc.returncode}")
    return json.loads(out), wall


#: The previous default grid (0.3.0.dev0): four banded levels down to 0.0625 m/s on equal 20 m stages, the curvature of a
#: stage held at both its ends; solved in the same run as the graded default to compare their times.
EQUAL_STAGES_GRID = """name = "equal-stages"
description = "the previous default: banded, equal 20 m stages"
distance_step_m = 20.0
soc_step = 0.00025
speed_step_m_per_s = 0.0625
ratio_step = 0.5
ratio_search_step = 0.05
battery_current_points = 25
rollout_current_points = 481
rollout_speed_subdivisions = 10
band_levels = 4
band_half_width_steps = 2.5
band_ratio_half_width_steps = 1.0
band_max_widenings = 3
rate_limit_method = "repair"
"""


def end_to_end(cases, workdir, grid="default", label=None, extra=()):
    """Solve each ``(scenario, transmission, ratio mode)`` of ``cases`` in a fresh ``dp-hev solve`` process; a
    scenario is a shipped name or a TOML path (its row named by the file's stem)."""
    rows = []
    label = label or grid
    for scen, tr, mode in cases:
        name = Path(scen).stem if scen.endswith(".toml") else scen
        store = os.path.join(workdir, f"{name}-{tr}-{mode}-{label}.zarr")
        s, wall = _child(["solve", scen, "--grid", grid, "--transmission", tr, "--ratio-mode", mode,
                                "--out", store, "--overwrite", "--json", "--quiet", *extra])
        levels = s.get("banded_levels") or []
        rows.append({"scenario": name, "transmission": tr, "ratio_mode": mode, "grid": label, "stages": s.get("stages"),
                     "solve_wall_time_s": s["wall_time_s"], "process_wall_time_s": wall,
                     "fuel_economy_km_per_L": s["fuel_economy_km_per_L"], "backward_passes": s["backward_passes"],
                     "peak_memory_bytes": s["peak_memory_bytes"],
                     "coarse_level_wall_time_s": s.get("coarse_level_wall_time_s"),
                     "fuel_g": s["fuel_g"], "fuel_error_estimate_g": s.get("fuel_error_estimate_g"),
                     "store_bytes": _tree_bytes(store),
                     # multi-level refinement: time per level and the share of the lattice's transitions each
                     # level's band pruned (the global pass prunes none)
                     "levels": [{"level": lv["level"], "ratio_mode": lv["ratio_mode"],
                                 "speed_step_m_per_s": lv["speed_step_m_per_s"],
                                 "wall_time_s": lv["wall_time_s"], "backward_passes": lv["backward_passes"],
                                 "band_widenings": lv["band_widenings"],
                                 "pruned_transition_fraction": 1.0 - lv["transition_fraction_kept"]} for lv in levels],
                     "band_bound": s.get("band_bound")})
    return rows


def cycle_benchmark(workdir, repeat: int = 3) -> dict:
    """Where a drive-cycle solve's time goes: WLTC 3b 0-1022 s, FT, default grid (ETH DPM's comparison case,
    docs/performance.md), estimate included. A fresh ``dp-hev solve --cycle`` process (its solve time includes the
    first calls' loading of the cached Numba kernels), then ``repeat`` solves in this process, warm, with the phases
    of the fastest (stage demand, backward pass, rollout, trajectory, the estimate's two coarser levels)."""
    from ..dp.cycle_solver import solve_cycle
    from ..dp.grid import load_grid
    from ..mission.drive_cycle import load_cycle
    from ..model.parameters import load_parameters
    store = os.path.join(workdir, "wltc3b-ft.zarr")
    s, wall = _child(["solve", "--cycle", "wltc3b", "--until-s", "1022", "--transmission", "ft", "--out", store,
                      "--overwrite", "--json", "--quiet"])
    cyc, p, g = load_cycle("wltc3b").until(1022), load_parameters("series-hev"), load_grid("default")
    solve_cycle(cyc, p, "ft", load_grid("coarse"), error_estimate=False)      # this process's first calls
    best = None
    for _ in range(repeat):
        t = time.perf_counter()
        summary = solve_cycle(cyc, p, "ft", g).summary
        sec = time.perf_counter() - t
        if best is None or sec < best[0]:
            best = (sec, summary)
    return {"case": "wltc3b 0-1022 s FT, default grid", "fresh_process_solve_s": s["wall_time_s"],
            "fresh_process_wall_s": wall, "warm_solve_s": best[0], "phases_s": best[1]["phase_times_s"],
            "fuel_g": best[1]["fuel_g"], "fuel_error_estimate_g": best[1].get("fuel_error_estimate_g")}


def cycle_table(repeat: int = 2) -> list[dict]:
    """Every shipped drive cycle, FT (the paper's motor, and with field weakening) and CVT, on the default grid,
    estimate included: fuel +- estimate and the warm solve time (the best of ``repeat`` in this process, after one
    solve of each that loads the kernels); a case the car cannot drive is a row with its one-line reason."""
    from ..base.resources import shipped_names
    from ..dp.cycle_solver import solve_cycle
    from ..dp.grid import load_grid
    from ..mission.drive_cycle import load_cycle
    from ..model.parameters import load_parameters
    from ..errors import InfeasibleMissionError
    p, g = load_parameters("series-hev"), load_grid("default")
    # the paper's motor runs at id = 0: the FT tops out near 110 km/h, below the full WLTC's and NEDC's top speeds,
    # so the FT also runs with the field-weakening extension (docs/model.md §6), which reaches them
    fw = p.replace(**{"motor.field_weakening": True})
    rows = []
    for name in shipped_names("cycles"):
        cyc = load_cycle(name)
        for tr, params, label in (("ft", p, "FT"), ("ft", fw, "FT+FW"), ("cvt", p, "CVT")):
            best = None
            try:
                for _ in range(repeat + 1):         # the first loads this transmission's kernels
                    t = time.perf_counter()
                    summary = solve_cycle(cyc, params, tr, g).summary
                    sec = time.perf_counter() - t
                    best = sec if best is None else min(best, sec)
            except InfeasibleMissionError as err:    # e.g. a trace faster than the car (the paper's FT tops out
                rows.append({"cycle": name, "transmission": label, "infeasible": str(err)})   # near 110 km/h)
                continue
            rows.append({"cycle": name, "transmission": label, "duration_s": summary["duration_s"],
                         "distance_m": summary["distance_m"], "fuel_g": summary["fuel_g"],
                         "fuel_error_estimate_g": summary.get("fuel_error_estimate_g"),
                         "fuel_economy_km_per_L": summary["fuel_economy_km_per_L"], "warm_solve_s": best})
    return rows


def long_route_scenario(workdir, copies: int = 8) -> str:
    """A scenario of the rural route driven ``copies`` times end to end (8: 54.4 km), each copy turned so that it
    starts in the heading the one before ends in; the same limit and average speed. Written into ``workdir``
    (a CSV centre line and its TOML), for the time and memory scaling in route length (issue #29)."""
    from ..base.resources import data_dir
    from ..mission.route import load_centreline
    line = load_centreline(data_dir("scenarios") / "routes" / "rural-6.8km.gpx")
    x0, y0 = line.x_m - line.x_m[0], line.y_m - line.y_m[0]
    h_start = np.arctan2(y0[5] - y0[0], x0[5] - x0[0])
    h_end = np.arctan2(y0[-1] - y0[-6], x0[-1] - x0[-6])
    xs, ys = [x0], [y0]
    end = np.array([x0[-1], y0[-1]])
    for copy in range(1, copies):
        turn = copy * (h_end - h_start)       # this copy starts where and in the heading the last one ends
        cs, sn = np.cos(turn), np.sin(turn)
        x = end[0] + cs * x0[1:] - sn * y0[1:]
        y = end[1] + sn * x0[1:] + cs * y0[1:]
        xs.append(x)
        ys.append(y)
        end = np.array([x[-1], y[-1]])
    x, y = np.concatenate(xs), np.concatenate(ys)
    csv_path = os.path.join(workdir, f"rural-x{copies}.csv")
    np.savetxt(csv_path, np.column_stack([x, y]), delimiter=",", header="x_m,y_m", comments="", fmt="%.3f")
    toml_path = os.path.join(workdir, f"rural-x{copies}.toml")
    with open(toml_path, "w") as fh:
        fh.write(f'name = "rural-x{copies}"\ndescription = "the rural route {copies} times end to end"\n'
                 'parameters = "series-hev"\ntransmission = "ft"\naverage_speed_km_per_h = 65.0\n\n'
                 f'[route]\nfile = "{os.path.basename(csv_path)}"\nsmoothing_m = 5.0\n\n'
                 '[speed_limit]\nkm_per_h = 80.0\n')
    return toml_path


def _tree_bytes(path) -> int:
    """Bytes of the files under ``path`` (a Zarr store)."""
    total = 0
    for root, _, files in os.walk(path):
        total += sum(os.path.getsize(os.path.join(root, f)) for f in files)
    return total


def motor_map_set(workdir) -> str:
    """The paper's set with its d-q motor sampled as a loss map (at most every 2.5 rad/s and 2 N m, as the tests check it
    within 0.1 % of the d-q fuel), written to ``workdir``: the parameter file's path."""
    from ..model.map_tables import write_map_csv
    from ..model.parameters import load_parameters
    from ..model.traction_maps import traction_map_from_dq
    write_map_csv(traction_map_from_dq(load_parameters("series-hev"), 2.5, 2.0), os.path.join(workdir, "dq-motor.csv"))
    path = os.path.join(workdir, "series-hev-motor-map.toml")
    with open(path, "w") as fh:
        fh.write('extends = "series-hev"\n[motor]\nmodel = "map"\n[motor.map]\nfile = "dq-motor.csv"\n')
    return path


def route_kernels_cached() -> int | None:
    """How many of the route solve's main kernels (stage tables, backup, rollout, stage details) this process's Numba
    cache holds, as Numba reads its index (a stale source stamp reads as empty), of 4; None where the index cannot be
    read so (another Numba version's layout: then :func:`cold_warm` keeps to a private cache, as it always may)."""
    from ..dp.bellman import backup_speed
    from ..dp.rollout_kernels import rollout_path, stage_details
    from ..dp.stage_tables import stage_table_fixed
    try:
        return sum(bool(d._cache._cache_file._load_index()) for d in (stage_table_fixed, backup_speed, rollout_path,
                                                                      stage_details))
    except Exception:
        return None


def cold_warm(workdir):
    """Process wall time of the straight FT solve with an empty Numba cache (compile) and then warm.

    Where this process's own cache holds none of the route kernels (a fresh install) the cold solve compiles into it:
    the start-up measured is the same, and the parts after it load what it compiled instead of compiling it all again
    (measured on a fresh install, 2-core dev VM: the private cache's second compilation was ~30 s of the bench).
    Otherwise (some or all cached: a cold start there would be partly warm) an empty private cache. ``cache`` says
    which.
    """
    own = route_kernels_cached() == 0
    env = {} if own else {"NUMBA_CACHE_DIR": tempfile.mkdtemp(prefix="numba-cache-", dir=workdir)}
    out = {"cache": "this installation's (empty)" if own else "a private empty one"}
    for label in ("cold", "warm"):
        store = os.path.join(workdir, f"cold-warm-{label}.zarr")
        _, wall = _child(["solve", "straight-1km", "--grid", "default", "--out", store, "--overwrite", "--json",
                             "--quiet"], env)
        out[f"{label}_process_wall_time_s"] = wall
    return out


def run_benchmark(quick: bool = False, progress: bool = False, full: bool = False) -> dict:
    """Run the benchmarks; ``quick`` skips the table of every shipped cycle and the slow end-to-end cases (straight CVT state, rural CVT state, the equal
    stages, the motor map, the battery table, the 54.4 km route); ``full`` adds the legacy grid's four solves (the
    0.3 default, a plain DP: its rural CVT state solve alone takes minutes); ``progress`` reports each part on stderr
    (bar or timestamped lines).

    Every comparison runs its cases in the same run, so their times compare on this machine as it is now."""
    import numba
    res = {"numba_threads": numba.config.NUMBA_NUM_THREADS, "cpu_count": os.cpu_count()}
    cases = [("straight-1km", "ft", "fixed"), ("rural-6.8km", "ft", "fixed"), ("rural-6.8km", "cvt", "free")]
    if not quick:
        cases[1:1] = [("straight-1km", "cvt", "state")]
        cases.append(("rural-6.8km", "cvt", "state"))
    # the four `dp-hev compare` cases on the legacy grid, for the default/legacy time ratios
    legacy = [] if quick or not full else [("straight-1km", "ft", "fixed"), ("straight-1km", "cvt", "state"),
                               ("rural-6.8km", "ft", "fixed"), ("rural-6.8km", "cvt", "state")]
    # the rural route on the previous default's equal stages, for the graded/equal time ratios
    equal = [] if quick else [("rural-6.8km", "ft", "fixed"), ("rural-6.8km", "cvt", "state")]
    # the same rural cases with the paper's motor as a loss map (docs/model.md §8), for the map/d-q time ratios
    motor_map = [] if quick else [("rural-6.8km", "ft", "fixed"), ("rural-6.8km", "cvt", "state")]
    # and with the battery as a table over SoC (docs/model.md §9), for the table/constant time ratios
    battery_table = [] if quick else [("rural-6.8km", "ft", "fixed"), ("rural-6.8km", "cvt", "state")]
    # the rural route driven 8 times end to end (54.4 km), FT on the default grid, for the time and memory scaling
    # in route length against the rural FT case above, same run
    long_route = not quick
    bar = progress_bar(total=6 + int(not quick) + int(long_route) + len(cases) + len(legacy) + len(equal) + len(motor_map) + len(battery_table), desc="bench",
                       unit="part") if progress else None

    def done(part):
        if bar is not None:
            bar.set_postfix_str(f"{part} done")
            bar.update(1)

    # the cold start first: on a fresh install it compiles into this installation's cache, before anything here does
    with tempfile.TemporaryDirectory(prefix="dp-hev-bench-start-") as wd:
        res["start"] = cold_warm(wd)
    done("cold/warm start")
    res["kernel_fixed"] = kernel_benchmark("fixed")
    done("kernel fixed")
    res["kernel_state"] = kernel_benchmark("state")
    done("kernel state")
    # the machine's ceiling for the kernel's inner operation, same run (docs/performance.md): the kernel as a fraction
    from .roofline import measure_ceiling
    res["ceiling"] = ceil = measure_ceiling(n_soc=res["kernel_fixed"]["stage_shape"][-1])
    for mode in ("fixed", "state"):
        res[f"kernel_{mode}"]["fraction_of_ceiling"] = (res[f"kernel_{mode}"]["evaluations_per_second"]
                                                        / ceil["ceiling_evaluations_per_second"])
    done("ceiling")
    # the battery over SoC (docs/model.md §9): the same stages' backups with the shipped illustrative table, which
    # evaluates the battery at each SoC node; its time per backup against the constant battery's, same run
    for mode in ("fixed", "state"):
        k = kernel_benchmark(mode, parameters="series-hev-battery-table")
        res[f"kernel_{mode}_battery_table"] = k
        res.setdefault("battery_table_over_constant_backup_time_ratio", {})[mode] = (
            k["numba_seconds"] / res[f"kernel_{mode}"]["numba_seconds"])
    done("kernel battery table")
    with tempfile.TemporaryDirectory(prefix="dp-hev-bench-") as wd:
        res["cycle"] = cycle_benchmark(wd)
        done("drive cycle")
        if not quick:
            res["cycle_table"] = cycle_table()
            done("every shipped cycle")
        res["end_to_end"] = []
        for case in cases:
            res["end_to_end"] += end_to_end([case], wd)
            done(" ".join(case))
        for case in legacy:
            res["end_to_end"] += end_to_end([case], wd, grid="legacy")
            done(" ".join(case) + " legacy")
        equal_grid = os.path.join(wd, "equal-stages.toml")
        with open(equal_grid, "w") as fh:
            fh.write(EQUAL_STAGES_GRID)
        for case in equal:
            res["end_to_end"] += end_to_end([case], wd, grid=equal_grid, label="equal-stages")
            done(" ".join(case) + " equal stages")
        extra = ["--parameters", motor_map_set(wd)] if motor_map else []
        for case in motor_map:
            res["end_to_end"] += end_to_end([case], wd, label="motor-map", extra=extra)
            done(" ".join(case) + " motor map")
        for case in battery_table:
            res["end_to_end"] += end_to_end([case], wd, label="battery-table",
                                            extra=["--parameters", "series-hev-battery-table"])
            done(" ".join(case) + " battery table")
        if long_route:
            res["end_to_end"] += end_to_end([(long_route_scenario(wd, 8), "ft", "fixed")], wd)
            done("rural-x8 ft fixed")
    if bar is not None:
        bar.close()
    rows = {(r["scenario"], r["transmission"], r["ratio_mode"], r["grid"]): r for r in res["end_to_end"]}
    ft, state = rows.get(("rural-6.8km", "ft", "fixed", "default")), rows.get(("rural-6.8km", "cvt", "state", "default"))
    # the rate-limited CVT against the FT, both measured in this run (the machine's speed drifts between runs)
    res["rural_state_over_ft_time_ratio"] = (state["solve_wall_time_s"] / ft["solve_wall_time_s"]
                                             if ft is not None and state is not None else None)
    # the default grid against the legacy one, same cases, same run
    res["default_over_legacy_time_ratio"] = {
        f"{sc} {tr} {mode}": rows[(sc, tr, mode, "default")]["solve_wall_time_s"] / r["solve_wall_time_s"]
        for (sc, tr, mode, g), r in rows.items() if g == "legacy" and (sc, tr, mode, "default") in rows}
    # the graded default against the previous default's equal stages, same cases, same run
    res["default_over_equal_stages_time_ratio"] = {
        f"{sc} {tr} {mode}": rows[(sc, tr, mode, "default")]["solve_wall_time_s"] / r["solve_wall_time_s"]
        for (sc, tr, mode, g), r in rows.items() if g == "equal-stages" and (sc, tr, mode, "default") in rows}
    # the motor as a map against the d-q model, same grid (default), same cases, same run
    res["motor_map_over_dq_time_ratio"] = {
        f"{sc} {tr} {mode}": r["solve_wall_time_s"] / rows[(sc, tr, mode, "default")]["solve_wall_time_s"]
        for (sc, tr, mode, g), r in rows.items() if g == "motor-map" and (sc, tr, mode, "default") in rows}
    # the battery as a table against the constant battery, likewise
    res["battery_table_over_constant_time_ratio"] = {
        f"{sc} {tr} {mode}": r["solve_wall_time_s"] / rows[(sc, tr, mode, "default")]["solve_wall_time_s"]
        for (sc, tr, mode, g), r in rows.items() if g == "battery-table" and (sc, tr, mode, "default") in rows}
    long = rows.get(("rural-x8", "ft", "fixed", "default"))
    if ft is not None and long is not None:
        res["route_length_scaling"] = {key: long[key] / ft[key] for key in
                                       ("stages", "solve_wall_time_s", "peak_memory_bytes", "store_bytes")}
    if ft is not None and ft["levels"]:
        res["pruned_transition_fraction_finest_level"] = ft["levels"][-1]["pruned_transition_fraction"]
    return res


def _num(value) -> float:
    """A summary number that may be None (no estimate): NaN then, so it prints as ``nan``."""
    return float("nan") if value is None else float(value)


def _cycle_lines(cy) -> list[str]:
    if not cy:
        return []
    ph = cy["phases_s"]
    return [f"Drive cycle ({cy['case']}; {cy['fuel_g']:.2f} +- {_num(cy['fuel_error_estimate_g']):.2f} g): warm solve "
            f"{cy['warm_solve_s']:.3f} s = demand {ph['demand']:.3f} + backward {ph['backward']:.3f} + rollout "
            f"{ph['rollout']:.3f} + trajectory {ph['trajectory']:.3f} + the estimate's two coarser levels "
            f"{ph.get('estimate_levels', float('nan')):.3f} s; in a fresh process the solve reports "
            f"{cy['fresh_process_solve_s']:.2f} s (its first calls load the cached kernels, and xarray imports dask.array with "
            f"its first Dataset), the process "
            f"{cy['fresh_process_wall_s']:.1f} s", ""]


def format_benchmark(res: dict) -> str:
    k = res["kernel_fixed"]
    ks = res["kernel_state"]
    lines = [f"dp-hev bench  ({res['numba_threads']} Numba threads, {res['cpu_count']} CPUs)", "",
             "Bellman backup, one stage of rural-6.8km on the legacy grid's whole lattice (evaluation = one "
             "state-control pair):",
             f"  fixed ratio (FT)   {k['evaluations_per_second'] / 1e9:6.2f} G evaluations/s   "
             f"NumPy twin {k['evaluations'] / k['numpy_seconds'] / 1e9:6.3f} G/s   speed-up x{k['speedup_vs_numpy']:.0f}   "
             f"(max |diff| {k['max_abs_difference_vs_numpy']:.1e} kg)",
             f"  ratio state (CVT)  {ks['evaluations_per_second'] / 1e9:6.2f} G evaluations/s",
             "  thread scaling     " + ", ".join(f"{n} threads x{s:.2f}" for n, s in k["thread_scaling"].items()),
             *_ceiling_lines(res),
             "  battery table (voltage and resistances over SoC, evaluated per node): "
             + ", ".join(f"{m} x{r:.2f}" for m, r in (res.get("battery_table_over_constant_backup_time_ratio") or {}).items())
             + " the constant battery's time per backup",
             "",
             f"Start-up (straight-1km FT, default grid, whole process): cold (compile) {res['start']['cold_process_wall_time_s']:.1f} s, "
             f"warm (cached) {res['start']['warm_process_wall_time_s']:.1f} s (the cold one compiled into "
             f"{res['start']['cache']} Numba cache)", "",
             *_cycle_lines(res.get("cycle")),
             *_cycle_table_lines(res.get("cycle_table")),
             "End-to-end solves (default grid = banded multi-level refinement on graded stages; legacy = the plain DP, "
             "the default before multi-level refinement; equal-stages = the previous default, banded on equal 20 m "
             "stages; motor-map = the default grid with the paper's d-q motor sampled as a loss map; battery-table = the default grid "
             "with the illustrative battery table, series-hev-battery-table):"]
    for r in res["end_to_end"]:
        est = (f"the error estimate's coarse level {_num(r['coarse_level_wall_time_s']):.1f} s; "
               if r["coarse_level_wall_time_s"] is not None else "")
        lines.append(f"  {r['scenario']:13s} {r['transmission'].upper():3s} {r['ratio_mode']:6s} {r['grid']:12s} "
                     f"{r['stages'] or '':>4} stages  "
                     f"solve {r['solve_wall_time_s']:7.1f} s  process {r['process_wall_time_s']:7.1f} s  "
                     f"{r['fuel_economy_km_per_L']:6.2f} km/L  {r['backward_passes']} passes  "
                     f"peak memory {r['peak_memory_bytes'] / 2 ** 30:.2f} GiB  store {r['store_bytes'] / 2 ** 20:.1f} MiB  "
                     f"({est}fuel {r['fuel_g']:.2f} +- {_num(r['fuel_error_estimate_g']):.2f} g)")
        for lv in r["levels"]:
            lines.append(f"      level {lv['level']} ({lv['ratio_mode']}, {lv['speed_step_m_per_s']:.4g} m/s): "
                         f"{lv['wall_time_s']:6.1f} s, {lv['backward_passes']} passes, {lv['band_widenings']} re-centred, "
                         f"pruned {lv['pruned_transition_fraction']:.1%} of the lattice's transitions")
    if res.get("rural_state_over_ft_time_ratio") is not None:
        lines.append(f"  rural CVT state / rural FT solve time (default grid, this run): "
                     f"x{res['rural_state_over_ft_time_ratio']:.1f}")
    for case, ratio in (res.get("default_over_legacy_time_ratio") or {}).items():
        lines.append(f"  {case}: default / legacy solve time (this run): x{ratio:.2f}")
    for case, ratio in (res.get("default_over_equal_stages_time_ratio") or {}).items():
        lines.append(f"  {case}: default (graded stages) / equal-stages (the previous default) solve time (this run): "
                     f"x{ratio:.2f}")
    for case, ratio in (res.get("motor_map_over_dq_time_ratio") or {}).items():
        lines.append(f"  {case}: the paper's motor as a loss map / its d-q model, default grid, solve time (this run): "
                     f"x{ratio:.2f}")
    for case, ratio in (res.get("battery_table_over_constant_time_ratio") or {}).items():
        lines.append(f"  {case}: the illustrative battery table / the constant battery, default grid, solve time (this "
                     f"run): x{ratio:.2f}")
    lines += _length_lines(res.get("route_length_scaling"))
    return "\n".join(lines)


def _cycle_table_lines(rows) -> list[str]:
    """Every shipped cycle, FT and CVT: fuel +- estimate, economy, warm solve time."""
    if not rows:
        return []
    out = ["Every shipped drive cycle (default grid, estimate included, warm, in this process):"]
    for r in rows:
        if "infeasible" in r:
            out.append(f"  {r['cycle']:8s} {r['transmission']:5s} infeasible: {r['infeasible']}")
            continue
        out.append(f"  {r['cycle']:8s} {r['transmission']:5s} {r['duration_s']:6.0f} s {r['distance_m'] / 1e3:6.2f} km  "
                   f"{r['fuel_g']:8.2f} +- {_num(r['fuel_error_estimate_g']):5.2f} g  {r['fuel_economy_km_per_L']:6.2f} km/L  "
                   f"solve {r['warm_solve_s']:6.3f} s")
    return out + [""]


def _ceiling_lines(res) -> list[str]:
    """The roofline lines: the inner operation's measured ceiling, the DRAM bandwidth, the kernels' fractions."""
    ce = res.get("ceiling")
    if not ce:
        return []
    k, ks = res["kernel_fixed"], res["kernel_state"]
    return [f"  ceiling            {ce['ceiling_evaluations_per_second'] / 1e9:6.2f} G evaluations/s = "
            f"{ce['ceiling_flops_per_second'] / 1e9:.1f} GFLOP/s: the inner operation alone ({ce['flops_per_evaluation']} "
            f"flops, {ce['bytes_per_evaluation']} bytes an evaluation; {ce['threads']} threads, rows of {ce['soc_nodes']} "
            f"nodes in cache, {ce['vector_width_bits']}-bit vectors)",
            f"  kernel / ceiling   fixed {k['fraction_of_ceiling']:.0%}, state {ks['fraction_of_ceiling']:.0%}   "
            f"(the kernel's SoC loop: {ce['kernel_vector_width_bits']}-bit vectors)",
            f"  DRAM bandwidth     {ce['memory_bandwidth_bytes_per_second'] / 1e9:6.1f} GB/s (triad): "
            f"{ce['bandwidth_bound_evaluations_per_second'] / 1e9:.2f} G evaluations/s if the rows streamed from memory "
            f"(they stay in cache: a stage's successor rows are {k['stage_shape'][-1] * 8 * k['stage_shape'][0] / 1024:.0f} KiB)"]


def _length_lines(sc) -> list[str]:
    """The route-length line: the 54.4 km route's stages, solve time, peak memory and store over the 6.8 km's."""
    if not sc:
        return []
    return [f"  rural-x8 / rural-6.8km FT (the route 8 times end to end, default grid, this run): x{sc['stages']:.2f} "
            f"stages, solve time x{sc['solve_wall_time_s']:.2f} ({sc['solve_wall_time_s'] / sc['stages']:.2f} of "
            f"linear in stages), peak memory x{sc['peak_memory_bytes']:.2f}, store x{sc['store_bytes']:.2f}"]
