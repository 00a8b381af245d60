"""``dp-hev compare``: the DP run against the continuous optimum of the same OCP, on a mesh of its own.

The DP run is read from its store when one matching the scenario, parameters, grid and solver settings
exists (else solved and written). The reference is the continuous optimum at the scenario's **target** trip
time on meshes independent of the DP's stages, refined until converged
(:func:`dp_hev.continuous.reference.reference_optimum`): the DP's error bar is checked against it. Beside it, and
labelled as such, the continuous optimum on the DP's own stages (same target trip time): the gap to that one is
the DP's quantisation error alone, the rest is the stage-length error. The ``paper`` formulation is solved on the
reference's finest mesh (its cost of smoothness). Each continuous solution's exact-model re-simulation is
written: the one on the DP's stages into the DP store as group ``continuous_dp_stages``, the reference (and the
paper formulation) into ``STORE_STEM_reference.zarr`` beside it, groups ``relaxed`` (and ``paper``): their stages
are not the DP's, and a Zarr tree aligns its groups' dimensions. :func:`dp_hev.open_trajectory` reads both.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from .nlp import ContinuousSettings, check_nlp_model, solve_continuous
from .reference import MAX_MESHES, MESH_RTOL, reference_mesh_grid, reference_optimum, resample_trajectory
from ..dp.discretisation import discretise
from ..dp.ratio_treatment import ratio_treatment
from ..errors import SolveFailedError
from ..dp.grid import Grid
from ..runs.library import RunLibrary, RunSpec
from ..runs.store import write_reference
from ..mission.scenario import load_scenario
from ..base.progress import progress_bar
from ..base.zarr_io import json_safe, temporary_sibling, write_group_atomically

__all__ = ["compare", "format_comparison"]


def compare(scenario: str, grid: Grid, transmission: str | None = None, ratio_mode: str | None = None,
            formulation: str = "relaxed", store: str | Path | None = None, figure: bool = True,
            progress: bool = False, mesh_rtol: float = MESH_RTOL, max_meshes: int = MAX_MESHES) -> dict:
    """Solve (or read) the DP, solve the continuous reference, write both and return the comparison.

    Parameters
    ----------
    scenario : str
        Scenario name or path.
    grid : Grid
    transmission, ratio_mode : str, optional
        Overrides, as for ``dp-hev solve``.
    formulation : {"relaxed", "paper"}
        ``paper`` also solves the paper's smoothed formulation (on the reference's finest mesh).
    progress : bool
        Report the DP solve, every reference mesh and every continuous smoothing step on stderr (bar or lines).
    store : path, optional
        The DP run store (default ``SCENARIO_TRANSMISSION_MODE_GRID.zarr``); the comparison table
        (``STORE_STEM_compare.json``/``.md``) and figure (``.png``) are written beside it.
    mesh_rtol, max_meshes : float, int
        The reference's convergence tolerance and its meshes at most (:func:`reference_optimum`).

    Returns
    -------
    dict
        ``dp`` (summary, wall time, whether it was read from the store), ``reference_store``, ``reference`` (the mesh-converged
        continuous optimum: fuel, change, extrapolation, meshes, ...), ``continuous`` (``relaxed``: the reference's
        finest solution; ``dp_stages``: on the DP's stages; ``paper``: summary and violations each), ``gap``
        (the DP against the reference, and whether its bracket contains it), ``store``, ``figure``, ``table``.
    """
    sc = load_scenario(scenario, transmission=transmission)
    check_nlp_model(sc.parameters)     # before the DP: its time would be wasted
    tr = sc.transmission
    mode = ratio_treatment(tr, ratio_mode).mode
    path = Path(store) if store else Path(f"{sc.name}_{tr}_{mode}_{grid.name}.zarr")
    lib = RunLibrary(path.parent, grid, progress=progress)
    label = path.name.removesuffix(".zarr")       # the library stores run LABEL as LABEL.zarr
    run = lib.result(RunSpec(label, scenario, tr, mode))
    if run.summary is None:
        raise SolveFailedError(f"{sc.name}: the DP solve failed: {run.error}")
    path = run.store
    dp = run.summary
    bars = progress_bar if progress else None
    ref = reference_optimum(sc, run.trajectory, mode, ContinuousSettings(formulation="relaxed"), rtol=mesh_rtol,
                            max_meshes=max_meshes, progress=bars)
    solutions = {"relaxed": ref.solution}
    # the same problem on the DP's own stages (a graded grid's stages are a function of the scenario and the grid)
    disc = discretise(sc, grid, mode)
    solutions["dp_stages"] = solve_continuous(sc, disc, run.trajectory, ContinuousSettings(formulation="relaxed"),
                                              trip_time_s=sc.trip_time_s, progress=bars)
    if formulation == "paper":
        finest = ref.solution.trajectory
        pdisc = discretise(sc, _finest_grid(ref), mode)
        solutions["paper"] = solve_continuous(sc, pdisc, resample_trajectory(finest, pdisc.edges_m),
                                              ContinuousSettings(formulation="paper"), trip_time_s=sc.trip_time_s,
                                              progress=bars)
    cont, reference_groups = {}, {}
    for f, cs in solutions.items():
        ds = cs.trajectory.copy()
        ds.attrs["summary"] = json.dumps(json_safe(cs.summary))
        ds.attrs["violations"] = json.dumps(json_safe(cs.violations))
        if f == "dp_stages":
            write_group_atomically(path, "continuous_dp_stages", ds)      # the DP's stages: a group of its store
        else:
            reference_groups[f] = ds
        cont[f] = {"summary": json_safe(cs.summary), "violations": json_safe(cs.violations)}
    ref_store = path.parent / f"{label}_reference.zarr"
    write_reference(ref_store, reference_groups, {"scenario": sc.name, "transmission": tr, "ratio_mode": mode,
                                                  "run_store": path.name, "reference": ref.summary()})
    res = {"scenario": sc.name, "transmission": tr, "ratio_mode": mode, "grid": grid.name, "store": str(path),
           "reference_store": str(ref_store),
           "target_trip_time_s": sc.trip_time_s,
           "dp": {"summary": dp, "wall_time_s": run.wall_time_s, "read_from_store": run.reused},
           "reference": json_safe(ref.summary()), "continuous": cont, "gap": gap_to_reference(dp, ref.summary())}
    res["table"] = comparison_rows(res)
    stem = path.parent / label
    if figure:
        import matplotlib
        matplotlib.use("Agg")
        from ..analysis.plotting import plot_trajectories, save_figure
        fig = plot_trajectories({"DP": run.trajectory, "continuous reference (own mesh)": ref.solution.trajectory,
                                 **({"continuous (paper)": solutions["paper"].trajectory} if "paper" in solutions
                                    else {})},
                                title=f"{sc.name}, {tr.upper()} ({mode}), grid {grid.name}: DP vs continuous optimum")
        png = save_figure(fig, Path(f"{stem}_compare.png"), dpi=110)
        res["figure"] = str(png)
    for suffix, text in ((".json", json.dumps(res, indent=2) + "\n"), (".md", format_comparison(res, markdown=True) + "\n")):
        out = Path(f"{stem}_compare{suffix}")
        tmp = temporary_sibling(out)
        tmp.write_text(text)
        os.replace(tmp, out)
    return res


def _finest_grid(ref):
    """The grid of the reference's finest mesh."""
    return reference_mesh_grid(len(ref.meshes) - 1)


def gap_to_reference(dp: dict, ref: dict) -> dict:
    """The DP against the reference: relative gaps of its fuel and of its fuel at the target trip time, and whether
    its bracket ``[fuel_lower_estimate_g, fuel_g]`` holds the reference (and the reference's extrapolation)."""
    f_ref = ref["fuel_g"]
    lower = dp.get("fuel_lower_estimate_g")
    at_target = dp.get("fuel_at_target_trip_time_g", dp["fuel_g"])
    low_ref = min(f_ref, ref["extrapolated_fuel_g"]) if ref.get("extrapolated_fuel_g") is not None else f_ref
    return {"fuel_pct": (dp["fuel_g"] / f_ref - 1) * 100, "fuel_at_target_trip_time_pct": (at_target / f_ref - 1) * 100,
            "lower_estimate_below_reference": None if lower is None else bool(lower <= low_ref),
            "reference_lower_end_g": low_ref}


def comparison_rows(res: dict) -> list[list[str]]:
    """Rows ``[quantity, DP, continuous reference (own mesh), on the DP's stages[, paper formulation]]``."""
    dp = res["dp"]["summary"]
    ref = res["reference"]
    cs = res["continuous"]
    cols = [("relaxed", "continuous reference (own mesh)"), ("dp_stages", "continuous on the DP's stages")]
    if "paper" in cs:
        cols.append(("paper", "paper formulation (reference's finest mesh)"))
    keys = [k for k, _ in cols]
    summ = [cs[k]["summary"] for k in keys]
    e = dp.get("fuel_error_estimate_g")
    rows = [["quantity", "DP"] + [name for _, name in cols]]
    rows.append(["fuel [g]", f"{dp['fuel_g']:.3f}"] + [f"{c['fuel_g']:.3f}" for c in summ])
    rows.append([f"fuel at the target trip time {res['target_trip_time_s']:.2f} s [g]",
                 f"{dp.get('fuel_at_target_trip_time_g', dp['fuel_g']):.3f}"] + [f"{c['fuel_g']:.3f}" for c in summ])
    rows.append(["DP error estimate E [g] and bracket", "-" if e is None else
                 f"{e:.3f} ([{dp['fuel_lower_estimate_g']:.3f}, {dp['fuel_g']:.3f}])"] + [""] * len(cols))
    rows.append(["DP gap [%] (DP / continuous - 1)", ""] + [f"{(dp['fuel_g'] / c['fuel_g'] - 1) * 100:+.3f}" for c in summ])
    g = res["gap"]
    rows.append(["bracket holds the reference", "" if g["lower_estimate_below_reference"] is None else
                 ("yes" if g["lower_estimate_below_reference"] else "NO")] + [""] * len(cols))
    meshes = ref["meshes"]
    rows.append(["reference meshes (stages: fuel g)", ""] + [", ".join(f"{m['stages']}: {m['fuel_g']:.3f}" for m in meshes)]
                + [""] * (len(cols) - 1))
    ch = ref["change_g"]
    rows.append(["reference: last mesh's change, extrapolation [g]", ""]
                + ["-" if ch is None else f"{-ch:+.4f} ({'converged' if ref['converged'] else 'NOT converged'}: "
                                          f"tolerance {ref['rtol']:.2%}), {ref['extrapolated_fuel_g']:.3f}"]
                + [""] * (len(cols) - 1))
    rows.append(["stages (shortest-longest [m])", f"{dp.get('stages', '')}"]
                + [f"{meshes[-1]['stages']} ({meshes[-1]['stage_length_min_m']:.3g}-{meshes[-1]['stage_length_max_m']:.3g})"]
                + [str(c.get("stages", "")) for c in summ[1:]])
    rows.append(["fuel of the smoothed NLP [g]", ""] + [f"{c['nlp_fuel_g']:.3f}" for c in summ])
    rows.append(["economy [km/L]", f"{dp['fuel_economy_km_per_L']:.3f}"] + [f"{c['fuel_economy_km_per_L']:.3f}"
                                                                            for c in summ])
    rows.append(["trip time [s] (target {:.2f})".format(dp["target_trip_time_s"]), f"{dp['trip_time_s']:.2f}"]
                + [f"{c['trip_time_s']:.2f}" for c in summ])
    rows.append(["final SoC (initial {:.4f})".format(dp["soc_initial"]), f"{dp['soc_final']:.5f}"]
                + [f"{c['soc_final']:.5f}" for c in summ])
    rows.append(["largest violation (exact re-simulation)", "-"]
                + [f"{c['max_violation']['constraint']} {c['max_violation']['value']:.3g} {c['max_violation']['unit']}"
                   f" ({c['max_violation']['relative_to_tolerance']:.2f} x tol)" for c in summ])
    rows.append(["IPOPT status", "-"] + [c["ipopt_status"] for c in summ])
    rows.append(["IPOPT iterations", f"{dp['backward_passes']} backward passes"] + [str(c["ipopt_iterations"])
                                                                                   for c in summ])
    rows.append(["wall time [s]", f"{dp['wall_time_s']:.1f}" + (" (read from store)" if res["dp"]["read_from_store"]
                                                                 else "")]
                + [f"{sum(m['wall_time_s'] for m in meshes):.1f} ({len(meshes)} meshes)"]
                + [f"{c['wall_time_s']:.1f}" for c in summ[1:]])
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
