"""The scored suite: standard cases, their DP baselines of record (cached by content hash), a leaderboard.

``dp-hev suite list`` shows the cases; ``dp-hev score MODULE:ATTR`` runs a controller on every case of a
suite in closed loop (:func:`dp_hev.closed_loop.episode.run_episode`) and scores it against the case's DP
baseline with that baseline's error estimate. A failing controller (it raises, returns NaN or a wrong
shape) fails that case with a one-line reason; the other cases still run.
"""

from __future__ import annotations

import importlib
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._version import __version__
from ..base.identity import baseline_label, cycle_key, run_key
from ..base.records import read_toml
from ..base.resources import resolve_named_file, shipped_names
from ..base.zarr_io import json_safe
from ..errors import InputError
from ..dp.grid import Grid, load_grid
from .episode import ControllerError, run_episode
from ..simulate.stepper import CycleStepper, RouteStepper

__all__ = ["Case", "SUITES", "suite_cases", "Baseline", "baseline_of_record", "make_stepper", "load_controller",
           "score", "format_leaderboard", "write_score_outputs"]


@dataclass(frozen=True)
class Case:
    """One case: a shipped scenario (``kind = "route"``) or drive cycle (``"cycle"``) and a transmission."""
    name: str
    kind: str
    source: str
    transmission: str
    until_s: float | None = None
    description: str = ""


def _load_suite(name: str, seen: tuple[str, ...] = ()) -> tuple[Case, ...]:
    """The cases of the shipped suite ``name``: its ``[[cases]]``, or (``extends``) those of another, ``only`` kept."""
    path = resolve_named_file(name, "suites")
    table = read_toml(path, "suite")
    if "extends" in table:
        if table["extends"] in seen + (name,):
            raise InputError(f"{path}: suite {name!r} extends itself (through {' -> '.join(seen + (name,))})")
        cases = _load_suite(table["extends"], seen + (name,))
        only = table.get("only")
        if only is not None:
            missing = sorted(set(only) - {c.name for c in cases})
            if missing:
                raise InputError(f"{path}: only = {missing}: not cases of suite {table['extends']!r}")
            cases = tuple(c for c in cases if c.name in only)
        return cases
    try:
        return tuple(Case(**case) for case in table["cases"])
    except (KeyError, TypeError) as err:
        raise InputError(f"{path}: a suite needs [[cases]] tables of name, kind, source, transmission "
                         f"[, until_s, description] ({err})") from None


#: the scored suites, ``scenarios/suites/*.toml`` (:mod:`dp_hev.base.resources`): name -> its cases in order; the
#: standard suite first (``dp-hev suite list`` and the leaderboards list it first)
SUITES: dict[str, tuple[Case, ...]] = {name: _load_suite(name) for name in
                                       sorted(shipped_names("suites"), key=lambda k: (k != "standard", k))}


def suite_cases(suite: str, only: list[str] | None = None) -> tuple[Case, ...]:
    if suite not in SUITES:
        raise InputError(f"--suite {suite!r}: allowed {', '.join(SUITES)}")
    cases = SUITES[suite]
    if only:
        names = [c.name for c in cases]
        bad = [n for n in only if n not in names]
        if bad:
            raise InputError(f"--cases {','.join(bad)}: not in suite {suite!r}; allowed {', '.join(names)}")
        cases = tuple(c for c in cases if c.name in only)
    return cases


@dataclass
class Baseline:
    """A case's DP baseline: ``summary`` (with ``fuel_error_estimate_g``), ``trajectory``, ``store``."""
    case: Case
    summary: dict
    trajectory: object
    store: Path


def _cache_root() -> Path:
    return Path(os.environ.get("DP_HEV_BASELINE_CACHE", ".dp_hev_baselines"))


def _load_case(case: Case):
    from ..mission.drive_cycle import load_cycle
    from ..mission.scenario import load_scenario
    from ..model.parameters import load_parameters
    if case.kind == "route":
        return load_scenario(case.source, transmission=case.transmission), None
    cyc = load_cycle(case.source)
    if case.until_s is not None:
        cyc = cyc.until(case.until_s)
    return cyc, load_parameters("series-hev")


def baseline_of_record(case: Case, grid: Grid, root: str | Path | None = None, progress: bool = False) -> Baseline:
    """The case's DP baseline, solved once and cached as a run store named by its run identity
    (:mod:`dp_hev.base.identity`: scenario or cycle, parameters, grid, solver settings, dp_hev version), as the
    pytest plugin's are."""
    from ..dp.ratio_treatment import ratio_treatment
    from ..dp.solver import SolverSettings
    from ..runs.store import open_run_group, open_trajectory
    root = Path(root) if root is not None else _cache_root()
    root.mkdir(parents=True, exist_ok=True)
    obj, params = _load_case(case)
    if case.kind == "route":
        from ..runs.library import RunLibrary, RunSpec
        mode = ratio_treatment(case.transmission).mode
        key = run_key(obj, grid, SolverSettings(ratio_mode=mode))
        r = RunLibrary(root, grid, progress=progress).result(RunSpec(baseline_label(key), case.source, case.transmission, mode))
        if r.summary is None:
            raise InputError(f"{case.name}: its DP baseline failed on grid {grid.name}: {r.error}")
        return Baseline(case, r.summary, r.trajectory.load(), r.store)
    from ..dp.cycle_solver import solve_cycle
    from ..runs.store import write_cycle_run
    key = cycle_key(obj, params, case.transmission, grid)
    path = root / f"{baseline_label(key)}.zarr"
    if not path.exists():
        write_cycle_run(path, solve_cycle(obj, params, case.transmission, grid), overwrite=True)
    summary = dict(open_run_group(path).attrs["summary"])
    return Baseline(case, summary, open_trajectory(path).load(), path)


def make_stepper(case: Case, grid: Grid, baseline: Baseline, preview_stages: int = 50):
    """The case's stepper; a route's reference speed is its baseline's speed profile."""
    obj, params = _load_case(case)
    if case.kind == "route":
        return RouteStepper(obj, grid, baseline.trajectory.speed.values, preview_stages)
    return CycleStepper(obj, params, case.transmission, grid, preview_stages)


def load_controller(spec: str):
    """``MODULE:ATTR`` -> a controller: ATTR a class or factory (called with no arguments) or an instance."""
    if spec.count(":") != 1:
        raise InputError(f"controller {spec!r}: expected MODULE:ATTR, e.g. dp_hev.controllers:AdaptiveEcms")
    mod_name, attr = spec.split(":")
    try:
        mod = importlib.import_module(mod_name)
    except ImportError as exc:
        raise InputError(f"controller {spec!r}: cannot import module {mod_name!r} ({exc})") from None
    if not hasattr(mod, attr):
        raise InputError(f"controller {spec!r}: module {mod_name!r} has no attribute {attr!r}")
    obj = getattr(mod, attr)
    if hasattr(obj, "act") and hasattr(obj, "reset") and not isinstance(obj, type):
        return lambda: obj
    if callable(obj):
        return obj
    raise InputError(f"controller {spec!r}: expected a class, a factory or an object with reset() and act()")


def score(factory, suite: str = "standard", grid: Grid | str = "coarse", cases: list[str] | None = None,
          progress=None, cache: str | Path | None = None) -> dict:
    """Run a controller (``factory()`` makes a fresh one per case) on a suite; returns the results dict.

    Each row: fuel, the baseline's fuel and error estimate, the gap (``fuel / baseline - 1``) with the estimate as a
    share of the baseline, final SoC, the SoC-corrected gap, violated constraints, projections, wall time; or
    ``error`` when the controller failed on that case.
    """
    grid = load_grid(grid) if isinstance(grid, str) else grid
    rows, episodes = [], {}
    chosen = suite_cases(suite, cases)
    bar = progress(total=len(chosen), desc=f"suite {suite} [{grid.name}]", unit="case") if progress else None
    for case in chosen:
        base = baseline_of_record(case, grid, cache, progress=progress is not None)
        row = {"case": case.name, "kind": case.kind, "transmission": case.transmission,
               "baseline_fuel_g": base.summary["fuel_g"], "baseline_error_g": base.summary.get("fuel_error_estimate_g")}
        t0 = time.perf_counter()
        try:
            ep = run_episode(factory(), make_stepper(case, grid, base), case.name)
        except ControllerError as err:
            row.update(error=str(err), wall_time_s=time.perf_counter() - t0)
        else:
            s = ep.summary
            bf = base.summary["fuel_g"]
            err_g = row["baseline_error_g"]
            row.update(fuel_g=s["fuel_g"], gap_pct=(s["fuel_g"] / bf - 1) * 100,
                       baseline_error_pct=None if err_g is None else err_g / bf * 100,
                       soc_final=s["soc_final"], fuel_soc_corrected_g=s["fuel_soc_corrected_g"],
                       soc_corrected_gap_pct=(s["fuel_soc_corrected_g"] / bf - 1) * 100,
                       trip_time_s=s["trip_time_s"],
                       violations=[k for k, v in ep.violations.items() if not v["ok"]],
                       projections=s["projections"], projections_total=s["projections_total"],
                       wall_time_s=ep.wall_time_s)
            episodes[case.name] = ep
        rows.append(row)
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    return {"suite": suite, "grid": grid.name, "dp_hev_version": __version__, "rows": rows, "_episodes": episodes}


def format_leaderboard(res: dict, controller: str = "") -> str:
    head = ("| case | fuel [g] | baseline [g] | gap [%] | baseline error [%] | final SoC | SoC-corrected gap [%] "
            "| violations | projections | wall [s] |")
    lines = [f"controller {controller} on suite {res['suite']}, grid {res['grid']}", "", head,
             "|" + "---|" * 10]
    for r in res["rows"]:
        if "error" in r:
            lines.append(f"| {r['case']} | failed: {r['error']} | {r['baseline_fuel_g']:.2f} | | | | | | | "
                         f"{r['wall_time_s']:.1f} |")
            continue
        est = "n/a" if r["baseline_error_pct"] is None else f"±{r['baseline_error_pct']:.2f}"
        lines.append(f"| {r['case']} | {r['fuel_g']:.2f} | {r['baseline_fuel_g']:.2f} | {r['gap_pct']:+.2f} | {est} "
                     f"| {r['soc_final']:.4f} | {r['soc_corrected_gap_pct']:+.2f} | "
                     f"{', '.join(r['violations']) or 'none'} | {r['projections_total']} | {r['wall_time_s']:.1f} |")
    return "\n".join(lines)


def write_score_outputs(res: dict, out: str | Path, controller: str = "") -> dict:
    """``results.json``, ``trajectories.zarr`` (a group per case) and ``gaps.png`` in ``out``."""
    from ..base.zarr_io import write_groups_atomically
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows = res["rows"]
    doc = json_safe({k: v for k, v in res.items() if not k.startswith("_")} | {"controller": controller})
    tmp = out / ".results.json.tmp"
    tmp.write_text(json.dumps(doc, indent=2))
    os.replace(tmp, out / "results.json")
    store = out / "trajectories.zarr"
    if res["_episodes"]:
        write_groups_atomically(store, {name: ep.trajectory for name, ep in res["_episodes"].items()})
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(8, 4), constrained_layout=True)
    ok = [r for r in rows if "error" not in r]
    x = np.arange(len(ok))
    ax.bar(x, [r["soc_corrected_gap_pct"] for r in ok], color="tab:blue", label="SoC-corrected gap")
    ax.errorbar(x, [0.0] * len(ok), yerr=[r["baseline_error_pct"] or 0.0 for r in ok], fmt="none", ecolor="k",
                capsize=4, label="baseline error estimate")
    ax.set_xticks(x, [r["case"] for r in ok], rotation=20)
    ax.set_ylabel("gap to the DP baseline [%]")
    ax.set_title(f"{controller}: suite {res['suite']}, grid {res['grid']}")
    ax.legend()
    fig.savefig(out / "gaps.png", dpi=110)
    plt.close(fig)
    return {"results": str(out / "results.json"), "trajectories": str(store), "figure": str(out / "gaps.png")}
