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
           "score", "aggregate_score", "format_aggregate", "format_leaderboard", "write_score_outputs"]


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
                       # the gap to the true optimum, which lies in [F - E, F]: at most this (one-sided)
                       soc_corrected_gap_upper_pct=(s["fuel_soc_corrected_g"] / (bf - (err_g or 0.0)) - 1) * 100,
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
    return {"suite": suite, "grid": grid_name, "dp_hev_version": __version__, "rows": rows,
            "aggregate": aggregate_score(rows), "_episodes": episodes}


def aggregate_score(rows: list[dict]) -> dict:
    """The suite's single score: the mean SoC-corrected gap over the cases that ran, with its uncertainty.

    Two uncertainties, reported apart because they mean different things. From the baselines: each case's true
    optimum lies in ``[F - E, F]``, so the controller's gap to it lies in ``[gap, gap_upper]`` (one-sided), and the
    mean gap to the true optima in ``[mean_soc_corrected_gap_pct, mean_soc_corrected_gap_upper_pct]``. Across cases:
    the standard error of the mean (``std / sqrt(n)``, ``n >= 2``), how much the score depends on which cases were
    drawn. Also the worst case, the cases that failed and the constraint violations.

    Returns
    -------
    dict
        ``cases``, ``cases_failed`` (names), ``mean_soc_corrected_gap_pct``, ``mean_soc_corrected_gap_upper_pct``,
        ``standard_error_across_cases_pct`` (None below two cases), ``worst_case``, ``worst_soc_corrected_gap_pct``,
        ``cases_with_violations`` (names); the means are None when no case ran.
    """
    ran = [r for r in rows if "error" not in r]
    out = {"cases": len(rows), "cases_failed": [r["case"] for r in rows if "error" in r],
           "cases_with_violations": [r["case"] for r in ran if r["violations"]]}
    if not ran:
        return out | {"mean_soc_corrected_gap_pct": None, "mean_soc_corrected_gap_upper_pct": None,
                      "standard_error_across_cases_pct": None, "worst_case": None, "worst_soc_corrected_gap_pct": None}
    g = np.array([r["soc_corrected_gap_pct"] for r in ran])
    u = np.array([r["soc_corrected_gap_upper_pct"] for r in ran])
    worst = ran[int(np.argmax(u))]
    return out | {"mean_soc_corrected_gap_pct": float(g.mean()), "mean_soc_corrected_gap_upper_pct": float(u.mean()),
                  "standard_error_across_cases_pct": float(g.std(ddof=1) / np.sqrt(g.size)) if g.size > 1 else None,
                  "worst_case": worst["case"], "worst_soc_corrected_gap_pct": float(worst["soc_corrected_gap_pct"])}


def format_aggregate(agg: dict) -> str:
    """The aggregate score (:func:`aggregate_score`) in one line."""
    if agg["mean_soc_corrected_gap_pct"] is None:
        return f"score: none (all {agg['cases']} cases failed)"
    se = agg["standard_error_across_cases_pct"]
    text = (f"score: mean SoC-corrected gap {agg['mean_soc_corrected_gap_pct']:+.2f} % over "
            f"{agg['cases'] - len(agg['cases_failed'])} cases (to the true optima {agg['mean_soc_corrected_gap_pct']:+.2f} "
            f"to {agg['mean_soc_corrected_gap_upper_pct']:+.2f} % given the baselines' estimates"
            f"{'' if se is None else f'; standard error across cases {se:.2f} %'}); worst {agg['worst_case']} "
            f"{agg['worst_soc_corrected_gap_pct']:+.2f} %")
    if agg["cases_failed"]:
        text += f"; FAILED: {', '.join(agg['cases_failed'])} (not in the mean)"
    if agg["cases_with_violations"]:
        text += f"; violations in {', '.join(agg['cases_with_violations'])}"
    return text


def format_leaderboard(res: dict, controller: str = "") -> str:
    head = ("| case | fuel [g] | baseline F [g] | gap [%] | baseline estimate E [% of F] | final SoC | SoC-corrected gap [%] "
            "| violations | projections | wall [s] |")
    lines = [f"controller {controller} on suite {res['suite']}, grid {res['grid']}", "", head,
             "|" + "---|" * 10]
    for r in res["rows"]:
        if "error" in r:
            lines.append(f"| {r['case']} | failed: {r['error']} | {r['baseline_fuel_g']:.2f} | | | | | | | "
                         f"{r['wall_time_s']:.1f} |")
            continue
        # one-sided: the optimum lies in [F - E, F]
        est = "n/a" if r["baseline_error_pct"] is None else f"{r['baseline_error_pct']:.2f}"
        lines.append(f"| {r['case']} | {r['fuel_g']:.2f} | {r['baseline_fuel_g']:.2f} | {r['gap_pct']:+.2f} | {est} "
                     f"| {r['soc_final']:.4f} | {r['soc_corrected_gap_pct']:+.2f} | "
                     f"{', '.join(r['violations']) or 'none'} | {r['projections_total']} | {r['wall_time_s']:.1f} |")
    if "aggregate" in res:
        lines += ["", format_aggregate(res["aggregate"])]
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
    gap = np.array([r["soc_corrected_gap_pct"] for r in ok])
    upper = np.array([r["soc_corrected_gap_upper_pct"] for r in ok])
    ax.bar(x, gap, color="tab:blue", label="SoC-corrected gap to the DP baseline F")
    # one-sided: the true optimum lies in [F - E, F], so the gap to it lies between the bar and the whisker's end
    ax.errorbar(x, gap, yerr=[np.zeros_like(gap), upper - gap], fmt="none", ecolor="k", capsize=4,
                label="whisker: the gap to the true optimum (in [F - E, F]) is up to its end")
    agg = res["aggregate"]
    if agg["mean_soc_corrected_gap_pct"] is not None:
        ax.axhline(agg["mean_soc_corrected_gap_pct"], color="tab:red", lw=1, ls="--",
                   label=f"mean {agg['mean_soc_corrected_gap_pct']:+.2f} % (to the true optima up to "
                         f"{agg['mean_soc_corrected_gap_upper_pct']:+.2f} %)")
    ax.axhline(0.0, color="0.5", lw=0.8)
    ax.set_xticks(x, [r["case"] for r in ok], rotation=20)
    ax.set_ylabel("SoC-corrected gap [%]")
    ax.set_title(f"{controller}: suite {res['suite']}, grid {res['grid']}")
    ax.legend()
    fig.savefig(out / "gaps.png", dpi=110)
    plt.close(fig)
    return {"results": str(out / "results.json"), "trajectories": str(store), "figure": str(out / "gaps.png")}
