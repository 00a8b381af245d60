"""The scored suite: a controller on every case of a suite against the case's DP baseline, and its leaderboard.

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
from pathlib import Path

import numpy as np

from .._version import __version__
from ..base.zarr_io import json_safe
from ..errors import InputError
from ..dp.grid import Grid, load_grid
from .baselines import RECORD_GRID, Baseline, baseline_of_record, case_problem
from .cases import SUITES, Case, suite_cases
from .episode import ControllerError, run_episode
from ..simulate.stepper import CycleStepper, RouteStepper

__all__ = ["Case", "SUITES", "suite_cases", "Baseline", "baseline_of_record", "make_stepper", "load_controller",
           "score", "format_leaderboard", "write_score_outputs"]


def make_stepper(case: Case, grid: Grid, baseline: Baseline, preview_stages: int = 50):
    """The case's stepper on ``grid`` (normally the baseline's, whose stages a replayed baseline needs); a route's
    reference speed is its baseline's speed profile."""
    obj, params = case_problem(case)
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


def score(factory, suite: str = "standard", grid: Grid | str = RECORD_GRID, cases: list[str] | None = None,
          progress=None, cache: str | Path | None = None) -> dict:
    """Run a controller (``factory()`` makes a fresh one per case) on a suite; returns the results dict.

    ``grid="record"`` scores against the shipped baselines of record (:mod:`dp_hev.closed_loop.baselines`), any other
    grid against baselines solved on it (cached). Each case runs on the stages of its baseline's grid.

    Each row: fuel, the baseline's fuel and error estimate, the gap (``fuel / baseline - 1``) with the estimate as a
    share of the baseline, final SoC, the SoC-corrected gap, violated constraints, projections, wall time; or
    ``error`` when the controller failed on that case.
    """
    if not (isinstance(grid, str) and grid == RECORD_GRID):
        grid = load_grid(grid) if isinstance(grid, str) else grid
    grid_name = grid if isinstance(grid, str) else grid.name
    rows, episodes = [], {}
    chosen = suite_cases(suite, cases)
    bar = progress(total=len(chosen), desc=f"suite {suite} [{grid_name}]", unit="case") if progress else None
    for case in chosen:
        base = baseline_of_record(case, grid, cache, progress=progress is not None)
        row = {"case": case.name, "kind": case.kind, "transmission": case.transmission,
               "baseline_fuel_g": base.summary["fuel_g"], "baseline_error_g": base.summary.get("fuel_error_estimate_g"),
               "baseline_grid": base.grid.name, "baseline_source": base.source}
        t0 = time.perf_counter()
        try:
            ep = run_episode(factory(), make_stepper(case, base.grid, base), case.name)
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
    return {"suite": suite, "grid": grid_name, "dp_hev_version": __version__, "rows": rows, "_episodes": episodes}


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
