"""``dp-hev compare``: the DP run against the continuous optimum of the same OCP.

The DP run is read from its store when one matching the scenario, parameters, grid and solver settings
exists (else solved and written); the continuous problem is solved on the DP's stages, warm-started
from its rollout, with the DP trajectory's trip time and final SoC imposed (the same problem), and its
exact-model re-simulation is written into the DP store as group ``continuous_FORMULATION``. The
``paper`` formulation is always reported beside the ``relaxed`` one (its cost of smoothness).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from .nlp import ContinuousSettings, check_nlp_model, solve_continuous
from ..dp.discretisation import default_ratio_mode, discretise
from ..errors import SolveFailedError
from ..dp.grid import Grid
from ..runs.library import RunLibrary, RunSpec
from ..mission.scenario import load_scenario
from ..base.progress import progress_bar
from ..base.zarr_io import json_safe, temporary_sibling, write_group_atomically

__all__ = ["compare", "format_comparison"]


def compare(scenario: str, grid: Grid, transmission: str | None = None, ratio_mode: str | None = None,
            formulation: str = "relaxed", store: str | Path | None = None, figure: bool = True,
            progress: bool = False) -> dict:
    """Solve (or read) the DP, solve the continuous optimum, write both and return the comparison.

    Parameters
    ----------
    scenario : str
        Scenario name or path.
    grid : Grid
    transmission, ratio_mode : str, optional
        Overrides, as for ``dp-hev solve``.
    formulation : {"relaxed", "paper"}
        ``paper`` solves both formulations.
    progress : bool
        Report the DP solve and every continuous smoothing step on stderr (bar or timestamped lines).
    store : path, optional
        The DP run store (default ``SCENARIO_TRANSMISSION_MODE_GRID.zarr``); the comparison table
        (``STORE_STEM_compare.json``/``.md``) and figure (``.png``) are written beside it.

    Returns
    -------
    dict
        ``dp`` (summary, wall time, whether it was read from the store), ``continuous`` (one entry per
        formulation: summary and violations), ``store``, ``figure``, ``table``.
    """
    sc = load_scenario(scenario, transmission=transmission)
    check_nlp_model(sc.parameters)     # before the DP: its time would be wasted
    tr = sc.transmission
    mode = ratio_mode or default_ratio_mode(tr)
    path = Path(store) if store else Path(f"{sc.name}_{tr}_{mode}_{grid.name}.zarr")
    lib = RunLibrary(path.parent, grid, progress=progress)
    label = path.name.removesuffix(".zarr")       # the library stores run LABEL as LABEL.zarr
    run = lib.result(RunSpec(label, scenario, tr, mode))
    if run.summary is None:
        raise SolveFailedError(f"{sc.name}: the DP solve failed: {run.error}")
    path = run.store
    disc = discretise(sc, grid, mode)
    dp = run.summary
    forms = ["relaxed", "paper"] if formulation == "paper" else ["relaxed"]
    cont = {}
    for f in forms:
        cs = solve_continuous(sc, disc, run.trajectory, ContinuousSettings(formulation=f),
                              trip_time_s=dp["trip_time_s"], soc_final=dp["soc_final"],
                              progress=progress_bar if progress else None)
        ds = cs.trajectory.copy()
        ds.attrs["summary"] = json.dumps(json_safe(cs.summary))
        ds.attrs["violations"] = json.dumps(json_safe(cs.violations))
        write_group_atomically(path, f"continuous_{f}", ds)
        cont[f] = {"summary": json_safe(cs.summary), "violations": json_safe(cs.violations),
                   "trajectory": cs.trajectory}
    res = {"scenario": sc.name, "transmission": tr, "ratio_mode": mode, "grid": grid.name, "store": str(path),
           "dp": {"summary": dp, "wall_time_s": run.wall_time_s, "read_from_store": run.reused},
           "continuous": {f: {k: v for k, v in c.items() if k != "trajectory"} for f, c in cont.items()}}
    res["table"] = comparison_rows(res)
    stem = path.parent / label
    if figure:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from ..analysis.plotting import plot_trajectories
        fig = plot_trajectories({"DP": run.trajectory, **{f"continuous ({f})": c["trajectory"] for f, c in cont.items()}},
                                title=f"{sc.name}, {tr.upper()} ({mode}), grid {grid.name}: DP vs continuous optimum")
        png = Path(f"{stem}_compare.png")
        tmp = temporary_sibling(png).with_suffix(".png")
        fig.savefig(tmp, dpi=110)
        plt.close(fig)
        os.replace(tmp, png)
        res["figure"] = str(png)
    for suffix, text in ((".json", json.dumps(res, indent=2) + "\n"), (".md", format_comparison(res, markdown=True) + "\n")):
        out = Path(f"{stem}_compare{suffix}")
        tmp = temporary_sibling(out)
        tmp.write_text(text)
        os.replace(tmp, out)
    return res


def comparison_rows(res: dict) -> list[list[str]]:
    """Rows ``[quantity, DP, continuous (relaxed)[, continuous (paper)]]`` of the comparison table."""
    dp = res["dp"]["summary"]
    cs = {f: c["summary"] for f, c in res["continuous"].items()}
    rows = [["quantity", "DP"] + [f"continuous ({f})" for f in cs]]
    rows.append(["fuel [g]", f"{dp['fuel_g']:.3f}"] + [f"{c['fuel_g']:.3f}" for c in cs.values()])
    rows.append(["DP gap [%] (DP / continuous - 1)", ""] + [f"{(dp['fuel_g'] / c['fuel_g'] - 1) * 100:+.3f}"
                                                           for c in cs.values()])
    rows.append(["fuel of the smoothed NLP [g]", ""] + [f"{c['nlp_fuel_g']:.3f}" for c in cs.values()])
    rows.append(["economy [km/L]", f"{dp['fuel_economy_km_per_L']:.3f}"] + [f"{c['fuel_economy_km_per_L']:.3f}"
                                                                            for c in cs.values()])
    rows.append(["trip time [s] (target {:.2f})".format(dp["target_trip_time_s"]), f"{dp['trip_time_s']:.2f}"]
                + [f"{c['trip_time_s']:.2f}" for c in cs.values()])
    rows.append(["final SoC (initial {:.4f})".format(dp["soc_initial"]), f"{dp['soc_final']:.5f}"]
                + [f"{c['soc_final']:.5f}" for c in cs.values()])
    rows.append(["largest violation (exact re-simulation)", "-"]
                + [f"{c['max_violation']['constraint']} {c['max_violation']['value']:.3g} {c['max_violation']['unit']}"
                   f" ({c['max_violation']['relative_to_tolerance']:.2f} x tol)" for c in cs.values()])
    rows.append(["IPOPT status", "-"] + [c["ipopt_status"] for c in cs.values()])
    rows.append(["IPOPT iterations", f"{dp['backward_passes']} backward passes"] + [str(c["ipopt_iterations"])
                                                                                   for c in cs.values()])
    rows.append(["wall time [s]", f"{dp['wall_time_s']:.1f}" + (" (read from store)" if res["dp"]["read_from_store"]
                                                                 else "")] + [f"{c['wall_time_s']:.1f}" for c in cs.values()])
    return rows


def format_comparison(res: dict, markdown: bool = False) -> str:
    """The comparison table as text (or Markdown)."""
    rows = res["table"]
    head = f"{res['scenario']}  {res['transmission'].upper()} ({res['ratio_mode']}), grid {res['grid']}"
    if markdown:
        lines = [f"# {head}", "", "| " + " | ".join(rows[0]) + " |", "|" + "---|" * len(rows[0])]
        lines += ["| " + " | ".join(r) + " |" for r in rows[1:]]
        return "\n".join(lines)
    w = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return "\n".join([head] + ["  ".join(c.ljust(w[i]) for i, c in enumerate(r)).rstrip() for r in rows])
