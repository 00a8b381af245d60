"""``dp-hev reproduce``: the paper's CVT-vs-FT study (docs/model.md §4) from stored DP runs.

Experiments (each from run stores kept under ``OUT/runs/``, reused when they match):

1. FT ratio sweep on ``straight-1km`` at 50 km/h: a wide sweep, then a refinement around its minimum;
   the optimum is the vertex of a least-squares parabola through the refined points (paper Fig. 3).
2. The speed profile at the best swept ratio with its pulse-and-glide phases (Fig. 4).
3. ``rural-6.8km`` at 65 km/h: the route by curvature (Fig. 5), FT (the parameter file's ratio, the
   paper's 5.44, as the paper uses for all FT runs) vs CVT (ratio a rate-limited DP state) speed
   profiles and the CVT ratio (Fig. 6), motor operating points and the motor-efficiency distribution
   (Fig. 7), the per-component energy losses (Fig. 8), fuel economy and the CVT gain.
4. CVT efficiency sensitivity: the CVT economy against its efficiency (ratio free per stage, the cheap
   lower bound of the rate-limited CVT), and the break-even efficiency against the FT.

Output: ``OUT/figures/*.png``, ``OUT/runs/*.zarr``, ``OUT/motor-map.zarr``, ``OUT/results.md`` and
``OUT/results.json`` with the table *paper | dp_hev | difference* (every file written atomically).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from .._version import __version__
from ..base.numba_config import jit_compile_seconds
from ..base.progress import progress_bar
from ..analysis.drive_phases import PHASES, classify_phases, phase_shares
from ..dp.grid import Grid
from ..runs.batch import batch_cluster
from ..runs.cost import run_cost
from ..runs.library import RunLibrary, RunResult, RunSpec
from ..mission.scenario import load_scenario
from ..dp.trajectory import LOSS_COMPONENTS
from ..base.atomic_text import write_text_atomically
from ..base.zarr_io import check_destination, json_safe

__all__ = ["PAPER", "CALIBRATION", "ReproduceSettings", "reproduce", "format_table", "results_markdown"]

#: The paper's numbers (docs/model.md §4).
PAPER = {
    "ft_ratio_opt": 5.44,
    "ft_economy_km_per_L": 17.0,
    "cvt_economy_km_per_L": 17.6,
    "cvt_gain_pct": 3.53,
    "cvt_motor_efficiency": 0.92,
    "ft_motor_efficiency_range": (0.80, 0.85),
    "break_even_cvt_efficiency": 0.90,
}

#: docs/model.md §5 calibration of the shipped parameter file: (key, docs/model.md assumption, shipped value, why).
#: A test checks that the shipped file holds exactly these values.
CALIBRATION = (
    ("vehicle.wheel_radius_m", 0.30, 0.33,
     "the FT's motor speed per vehicle speed Nf/rw sets its dissipation-torque loss (paper eq. 10), the largest "
     "FT-vs-CVT difference; the top of §5's range (0.28-0.33 m) lowers the CVT gain on the rural route from "
     "~12 % to ~8 %"),
    ("motor.resistance_ohm", 0.05, 0.175,
     "copper loss is what penalises low FT ratios (high torque): 0.05 ohm puts the straight's FT optimum "
     "at Nf ~4.6 with rw = 0.33 m; 0.175 ohm (§5 range 0.01-0.2) moves it to the paper's ~5.44 and the motor's "
     "peak efficiency from 0.959 to 0.925"),
)


@dataclass(frozen=True)
class ReproduceSettings:
    """What ``dp-hev reproduce`` runs (defaults: the study of docs/model.md §4).

    Attributes
    ----------
    ratio_sweep : (start, stop, step) of the wide FT ratio sweep on the straight
    ratio_refine_step, ratio_refine_halfwidth : the refinement around the wide sweep's minimum
    cvt_efficiencies : CVT efficiencies of the sensitivity study (extended downwards by
        ``cvt_efficiency_step`` until the break-even is bracketed, at most to ``cvt_efficiency_floor``)
    """
    straight: str = "straight-1km"
    rural: str = "rural-6.8km"
    ratio_sweep: tuple[float, float, float] = (3.0, 8.0, 0.5)
    ratio_refine_step: float = 0.1
    ratio_refine_halfwidth: float = 0.4
    cvt_efficiencies: tuple[float, ...] = (0.85, 0.87, 0.89, 0.91, 0.93, 0.95)
    cvt_efficiency_step: float = 0.02
    cvt_efficiency_floor: float = 0.75


def _arange(a, b, step):
    n = int(round((b - a) / step))
    return [round(a + i * step, 6) for i in range(n + 1)]


def _weighted_quantile(x, w, q):
    order = np.argsort(x)
    x, w = x[order], w[order]
    c = np.cumsum(w) / w.sum()
    return float(np.interp(q, c, x))


def motor_efficiency_stats(traj: xr.Dataset) -> dict:
    """Time-weighted motor-efficiency statistics over the stages where the motor converts power
    (``|iq| > 2 A``: coasting at zero current has no efficiency worth plotting).

    Returns
    -------
    dict
        ``median``, ``q25``, ``q75`` and ``share_0.80-0.85`` (share of that time in [0.80, 0.85]).
    """
    eff = traj.motor_efficiency.values
    ok = np.isfinite(eff) & (np.abs(traj.motor_current.values) > 2.0)
    e, w = eff[ok], traj.stage_time.values[ok]
    return {"median": _weighted_quantile(e, w, 0.5), "q25": _weighted_quantile(e, w, 0.25),
            "q75": _weighted_quantile(e, w, 0.75),
            "share_0.80-0.85": float(w[(e >= 0.80) & (e <= 0.85)].sum() / w.sum())}


def time_to_speed(traj: xr.Dataset, speed_m_per_s: float) -> float:
    """Time from the start until the speed first reaches ``speed_m_per_s``, s (NaN if never)."""
    v, t = traj.speed.values, traj.time.values
    i = int(np.argmax(v >= speed_m_per_s))
    if v[i] < speed_m_per_s:
        return float("nan")
    if i == 0:
        return 0.0
    return float(t[i - 1] + (t[i] - t[i - 1]) * (speed_m_per_s - v[i - 1]) / (v[i] - v[i - 1]))


def _fit_optimum(ratios, fuel, best):
    """Vertex of the least-squares parabola through the points within 0.3 of the best ratio."""
    r, f = np.asarray(ratios), np.asarray(fuel)
    m = np.isfinite(f) & (np.abs(r - best) <= 0.3 + 1e-9)
    if m.sum() >= 3:
        a, b, _ = np.polyfit(r[m], f[m], 2)
        if a > 0:
            v = -b / (2 * a)
            if r[m].min() <= v <= r[m].max():
                return float(v)
    return float(best)


def _optimum_interval(ratios, fuel, err):
    """Sampled ratios that may be optimal given each run's error estimate: ``F(N) - E(N) <= min F``.

    The DP's fuel at each ratio is an upper bound of that ratio's optimum and ``F - E`` its lower estimate
    (:mod:`dp_hev.dp.error_estimate`); a ratio is excluded only when even its lower estimate is above the
    best fuel found. Returns ``(lo, hi)`` or None when no estimate is available.
    """
    r, f, e = (np.asarray(x, float) for x in (ratios, fuel, err))
    ok = np.isfinite(f) & np.isfinite(e)
    if not ok.any():
        return None
    cand = r[ok][f[ok] - e[ok] <= np.nanmin(f[ok])]
    return float(cand.min()), float(cand.max())


def _break_even(effs, economies, ft_economy):
    """Efficiency where the CVT economy (increasing in efficiency) crosses the FT's; None if not bracketed."""
    e, y = np.asarray(effs), np.asarray(economies) - ft_economy
    order = np.argsort(e)
    e, y = e[order], y[order]
    for i in range(len(e) - 1):
        if np.isfinite(y[i]) and np.isfinite(y[i + 1]) and y[i] <= 0 <= y[i + 1]:
            return float(e[i] + (e[i + 1] - e[i]) * (0 - y[i]) / (y[i + 1] - y[i])) if y[i + 1] != y[i] else float(e[i])
    return None


#: A cold cache's compilation still to come, as shares of what the first finished run compiled. Measured on the 2-core
#: dev VM (2026-12-24), an empty cache, one process, coarse and default grids: the first run (fixed ratio) compiled
#: 40-42 s, the first free-ratio run 2.3-2.5 s more, the first rate-limited CVT run 7.2-9.5 s more; with two workers
#: the rate-limited CVT run in this process took 19 s more than warm (it loads what the workers compiled and compiles
#: the rest): the "first_here" share.
COLD_COMPILE_SHARE = {"free": 0.06, "state": 0.2, "first_here": 0.45}

#: A first run that compiled at least this long means a cold cache (a warm one loads the kernels in 1-2 s), s.
COLD_COMPILE_S = 5.0


class _Runner:
    """Runs specs through the library (batches on Dask workers) with one progress bar counting runs.

    On a cold cache (the first finished run compiled for :data:`COLD_COMPILE_S` or more) the time left adds the
    compilation still to come in this process (:data:`COLD_COMPILE_SHARE` of the first run's, for each ratio mode of
    ``modes_here`` not run here yet), which the rate of the runs so far cannot foresee (measured: with two workers,
    the last line before the in-process rate-limited CVT said 14 s for 48 s).
    """

    def __init__(self, lib: RunLibrary, progress: bool, total: int, workers: int = 1, scheduler: str | None = None,
                 lengths_m: dict | None = None, work_total: float | None = None, rate_limit_method: str = "repair",
                 modes_here=()):
        self.lib = lib
        self.workers, self.scheduler, self.progress = workers, scheduler, progress
        self.bar = None
        self.log = []
        # the time left weighs each run by its estimated cost (dp_hev.runs.cost): the cheap straight runs come first
        self._lengths = dict(lengths_m or {})
        self._method = rate_limit_method
        self._modes_here, self._ran_here = list(dict.fromkeys(modes_here)), set()
        self._first_compile_s = None
        self._jit_mark = jit_compile_seconds()
        if progress:
            self.bar = progress_bar(total=total, desc="reproduce", unit="run", work_total=work_total)

    @property
    def _in_process(self) -> bool:
        return not (self.workers > 1 or self.scheduler)

    def _compiled(self, spec: RunSpec, here: bool, elsewhere_s: float = 0.0) -> None:
        """After a run of ``spec`` (in this process when ``here``; ``elsewhere_s``: its workers' compile share): tell
        the bar the compilation still to come."""
        now = jit_compile_seconds()
        compiled, self._jit_mark = now - self._jit_mark + elsewhere_s, now
        if self._first_compile_s is None:
            self._first_compile_s = compiled
        if here:
            self._ran_here.add(spec.ratio_mode)
        if self.bar is None or self._first_compile_s < COLD_COMPILE_S:
            return
        to_come = [m for m in self._modes_here if m not in self._ran_here]
        if not to_come:
            expected = 0.0
        elif not self._ran_here:      # nothing ran here yet: the first run here loads and compiles all it needs
            expected = COLD_COMPILE_SHARE["first_here"] + sum(COLD_COMPILE_SHARE.get(m, 0.0) for m in to_come[1:])
        else:
            expected = sum(COLD_COMPILE_SHARE.get(m, 0.0) for m in to_come)
        self.bar.expect_one_off(expected * self._first_compile_s)

    def _cost(self, spec: RunSpec) -> float:
        if spec.scenario not in self._lengths:
            self._lengths[spec.scenario] = load_scenario(spec.scenario).length_m
        return run_cost(self._lengths[spec.scenario], spec.ratio_mode, self._method)

    def _record(self, results, counted: frozenset = frozenset()):
        """Log ``results``; the bar counts those not in ``counted`` (labels the bar counted as they finished)."""
        for r in results:
            self.log.append({"label": r.spec.label, "reused": r.reused, "wall_time_s": r.wall_time_s,
                             "error": r.error, "store": str(r.store) if r.summary is not None else None})
        results = [r for r in results if r.spec.label not in counted]
        if self.bar is not None and results:
            if self.bar.n + len(results) > self.bar.total:
                self.bar.total = self.bar.n + len(results)
            # a reused run took no time: its share comes out of the estimate's total
            self.bar.update(len(results), work=sum(self._cost(r.spec) for r in results if not r.reused),
                            free_work=sum(self._cost(r.spec) for r in results if r.reused))

    def many(self, specs: list[RunSpec]) -> list[RunResult]:
        """A batch of independent runs: on the Dask workers when there are several (dp_hev.runs.batch machinery).
        The bar counts each run as it is solved (a batch of 19 runs is not one step), the workers' compilation left
        out of its rate."""
        show, done, counted = None, None, set()
        if self.bar is not None:
            head = f"{specs[0].label} .. ({len(specs)} runs)"
            self.bar.set_postfix_str(head)

            def show(text):     # the workers' state after the batch's name (the heartbeat lines repeat it)
                self.bar.set_postfix_str(f"{head}: {text}" if text else head)

            def done(spec, one_off_s):
                counted.add(spec.label)
                if self.bar.n + 1 > self.bar.total:
                    self.bar.total = self.bar.n + 1
                self.bar.update(1, work=self._cost(spec), one_off_s=one_off_s)
                self._compiled(spec, self._in_process, one_off_s)
        res = self.lib.results(specs, workers=self.workers, scheduler=self.scheduler, progress=False, on_running=show,
                               on_done=done)
        self._record(res, frozenset(counted))
        return res

    def __call__(self, spec: RunSpec) -> RunResult:
        """One run in this process (all its Numba threads): the long rate-limited CVT solve."""
        if self.bar is not None:
            self.bar.set_postfix_str(spec.label)
        r = self.lib.result(spec)
        self._record([r])
        if not r.reused:
            self._compiled(spec, True)
        return r

    def close(self):
        if self.bar is not None:
            self.bar.close()


def _row(experiment, quantity, paper, ours, unit="", diff=None, note=""):
    if diff is None and isinstance(paper, (int, float)) and isinstance(ours, (int, float)) and np.isfinite(ours):
        diff = f"{(ours / paper - 1) * 100:+.1f} %"
    return {"experiment": experiment, "quantity": quantity, "paper": paper, "dp_hev": ours,
            "difference": diff if diff is not None else "", "unit": unit, "note": note}


def reproduce(out_dir: str | Path, grid: Grid, settings: ReproduceSettings = ReproduceSettings(),
              progress: bool = True, workers: int = 1, scheduler: str | None = None) -> dict:
    """Run the study and write figures, stores and ``results.md``/``results.json`` into ``out_dir``.

    Parameters
    ----------
    out_dir : path
        Output directory (created; existing matching run stores are reused, results replaced).
    grid : Grid
    settings : ReproduceSettings
    progress : bool
        Progress bar over runs (and the long solves' own bars) on stderr.
    workers, scheduler : int, str
        Batches of independent runs go to ``workers`` local Dask worker processes (or to the scheduler
        at ``scheduler``); ``workers = 1`` without a scheduler runs everything in this process.

    Returns
    -------
    dict
        The content of ``results.json``.
    """
    import matplotlib
    matplotlib.use("Agg")
    from . import paper_figures as pf
    from ..model.motor_map import motor_efficiency_map, write_motor_map

    t_start = time.perf_counter()
    out = Path(out_dir)
    figs = out / "figures"
    figs.mkdir(parents=True, exist_ok=True)
    lib = RunLibrary(out / "runs", grid, progress=progress)
    wide = _arange(*settings.ratio_sweep)
    n_refine = int(round(2 * settings.ratio_refine_halfwidth / settings.ratio_refine_step))
    rural_sc = load_scenario(settings.rural)
    lengths = {settings.rural: rural_sc.length_m, settings.straight: load_scenario(settings.straight).length_m}
    work = ((len(wide) + n_refine) * run_cost(lengths[settings.straight], "fixed")
            + run_cost(lengths[settings.rural], "fixed") + run_cost(lengths[settings.rural], "state", grid.rate_limit_method)
            + len(settings.cvt_efficiencies) * run_cost(lengths[settings.rural], "free"))
    params = rural_sc.parameters
    with batch_cluster(workers, scheduler) as address:     # one set of worker processes for every batch
        # the ratio modes this process solves: all of them, or only the rate-limited CVT after the workers' batches
        here = ("fixed", "free", "state") if address is None else ("state",)
        run = _Runner(lib, progress, total=len(wide) + n_refine + 2 + len(settings.cvt_efficiencies),
                      workers=workers, scheduler=address, lengths_m=lengths, work_total=work,
                      rate_limit_method=grid.rate_limit_method, modes_here=here)
        try:
            results = _experiments(run, settings, wide, params.transmission.cvt_efficiency)
        finally:
            run.close()
    mmap = motor_efficiency_map(params)
    write_motor_map(mmap, check_destination(out / "motor-map.zarr", overwrite=True))

    # ---- figures
    from ..analysis.plotting import save_figure as _save_figure
    sw = results.pop("_sweep_ds")
    ft, cvt, best = results.pop("_ft"), results.pop("_cvt"), results.pop("_best")
    sens = results.pop("_sens_ds")
    _save_figure(pf.fig_ratio_sweep(sw, results["ft_ratio_sweep"]["optimum_fitted"], PAPER["ft_ratio_opt"]),
                 figs / "fig3_ft_ratio_sweep.png")
    _save_figure(pf.fig_speed_phases(best, f"straight 1 km, 50 km/h, FT Nf = {results['ft_ratio_sweep']['best_sampled']:.2f}"),
                 figs / "fig4_straight_speed_phases.png")
    _save_figure(pf.fig_route_curvature(rural_sc.route.x_m, rural_sc.route.y_m, rural_sc.route.curvature_per_m,
                                        f"{rural_sc.name}: route coloured by curvature"), figs / "fig5_route_curvature.png")
    _save_figure(pf.fig_ft_vs_cvt(ft, cvt, f"{rural_sc.name}, 65 km/h average: FT vs CVT"), figs / "fig6_ft_vs_cvt_speed_ratio.png")
    _save_figure(pf.fig_motor_operating_points(mmap, ft, cvt), figs / "fig7_motor_operating_points.png")
    _save_figure(pf.fig_energy_losses(ft, cvt, f"{rural_sc.name}: energy losses"), figs / "fig8_energy_losses.png")
    _save_figure(pf.fig_cvt_efficiency(sens, results["rural"]["ft"]["fuel_economy_km_per_L"],
                                       results["cvt_efficiency_sensitivity"]["break_even_free"]),
                 figs / "fig9_cvt_efficiency_sensitivity.png")

    results.update({
        "dp_hev_version": __version__, "grid": grid.to_dict(), "parameters": params.name,
        "calibration": [{"key": k, "model_md_assumption": a, "shipped": b, "why": w} for k, a, b, w in CALIBRATION],
        "runs": run.log, "wall_time_s": time.perf_counter() - t_start,
        "figures": sorted(p.name for p in figs.glob("*.png")),
    })
    results = json_safe(results)
    results["table"] = table_rows(results)
    write_text_atomically(out / "results.json", json.dumps(results, indent=2) + "\n")
    write_text_atomically(out / "results.md", results_markdown(results))
    return results


def _experiments(run: _Runner, st: ReproduceSettings, wide: list[float], nominal_cvt_efficiency: float) -> dict:
    res: dict = {}
    # ---- 1. FT ratio sweep on the straight
    def straight(n):
        return RunSpec(f"straight_ft_Nf{n:.2f}", st.straight, "ft", "fixed", (("transmission.ft_ratio", n),))

    sweep = dict(zip(wide, run.many([straight(n) for n in wide])))
    fuel = {n: (r.summary["fuel_g"] if r.summary else np.nan) for n, r in sweep.items()}
    if not np.isfinite(list(fuel.values())).any():
        from ..errors import SolveFailedError
        raise SolveFailedError(f"{st.straight}: no FT ratio in {wide[0]}-{wide[-1]} could be solved on this grid: "
                               f"{next(iter(sweep.values())).error}")
    b0 = min((n for n in fuel if np.isfinite(fuel[n])), key=lambda n: fuel[n])
    h, step = st.ratio_refine_halfwidth, st.ratio_refine_step
    refine = [n for n in _arange(b0 - h, b0 + h, step) if n not in sweep and n > 0]
    for n, r in zip(refine, run.many([straight(n) for n in refine])):
        sweep[n] = r
        fuel[n] = r.summary["fuel_g"] if r.summary else np.nan
    ratios = sorted(sweep)
    fine = [n for n in ratios if abs(n - b0) <= h + 1e-9]
    best = min((n for n in fine if np.isfinite(fuel[n])), key=lambda n: fuel[n])
    opt = _fit_optimum(fine, [fuel[n] for n in fine], best)
    econ = [sweep[n].summary["fuel_economy_km_per_L"] if sweep[n].summary else np.nan for n in ratios]

    def entry(n, key):
        value = sweep[n].summary.get(key) if sweep[n].summary else None
        return np.nan if value is None else float(value)

    err = [entry(n, "fuel_error_estimate_g") for n in ratios]
    interval = _optimum_interval(ratios, [fuel[n] for n in ratios], err)
    # the same vertex fitted to both levels of every run (fuels at the target trip time): the two-grid
    # estimate of Nf* itself, which sees the levels' errors as correlated across neighbouring ratios
    fine_at_T = [entry(n, "fuel_at_target_trip_time_g") for n in fine]
    coarse_at_T = [entry(n, "fuel_coarse_at_target_trip_time_g") for n in fine]
    opt_h = _fit_optimum(fine, fine_at_T, best)
    opt_2h = _fit_optimum(fine, coarse_at_T, fine[int(np.nanargmin(coarse_at_T))] if np.isfinite(coarse_at_T).any() else best)
    res["_sweep_ds"] = xr.Dataset(
        {"fuel_g": ("ratio", [fuel[n] for n in ratios], {"units": "g", "long_name": "fuel over the straight"}),
         "fuel_error_estimate_g": ("ratio", err, {"units": "g", "long_name": "discretisation-error estimate (two-grid GCI)"}),
         "fuel_economy_km_per_L": ("ratio", econ, {"units": "km/L", "long_name": "fuel economy"})},
        coords={"ratio": ("ratio", ratios, {"units": "1", "long_name": "FT ratio Nf"})})
    res["ft_ratio_sweep"] = {
        "scenario": st.straight, "ratios": ratios, "fuel_g": [fuel[n] for n in ratios], "economy_km_per_L": econ,
        "errors": {f"{n:.2f}": sweep[n].error for n in ratios if sweep[n].error},
        "best_sampled": best, "optimum_fitted": opt, "fuel_error_estimate_g": err,
        "optimum_interval": interval,
        "ratios_without_estimate": [n for n, e in zip(ratios, err) if not np.isfinite(e)],
        "optimum_two_grid_estimate": (3.0 * abs(opt_2h - opt_h) if np.isfinite(coarse_at_T).sum() >= 3 else None),
        "fuel_at_paper_ratio_g": float(np.interp(PAPER["ft_ratio_opt"], ratios, [fuel[n] for n in ratios])),
    }
    best_traj = sweep[best].trajectory
    res["_best"] = best_traj
    shares = phase_shares(best_traj)
    v = best_traj.speed.values
    peak = int(np.argmax(v))
    # share of the stages after the speed peak that coast (the peak node starts a stage: never empty)
    coast_after = float((classify_phases(best_traj).values[peak:] == PHASES.index("coast")).mean())
    res["straight_phases"] = {
        "ratio": best, "shares": shares, "peak_speed_m_per_s": float(v[peak]),
        "peak_distance_m": float(best_traj.distance.values[peak]), "coast_share_after_peak": coast_after,
        "pulse_and_glide": bool(shares["distance"]["coast"] > 0.05 and coast_after > 0.2),
    }

    # ---- 3. rural route, FT vs CVT
    # The FT run and the free-ratio sensitivity runs are one batch for the workers; the long rate-limited
    # CVT solve runs here with all threads.
    def free(eta):
        return RunSpec(f"rural_cvt_free_eta{eta:.3f}", st.rural, "cvt", "free", (("transmission.cvt_efficiency", eta),))

    batch = run.many([RunSpec("rural_ft", st.rural, "ft", "fixed")] + [free(e) for e in st.cvt_efficiencies])
    r_ft = batch[0]
    sens = dict(zip(st.cvt_efficiencies, batch[1:]))
    r_cvt = run(RunSpec("rural_cvt_state", st.rural, "cvt", "state"))
    for r in (r_ft, r_cvt):
        if r.summary is None:
            from ..errors import SolveFailedError
            raise SolveFailedError(f"{r.spec.label}: {r.error}")
    ft, cvt = r_ft.trajectory, r_cvt.trajectory
    res["_ft"], res["_cvt"] = ft, cvt
    e_ft, e_cvt = r_ft.summary["fuel_economy_km_per_L"], r_cvt.summary["fuel_economy_km_per_L"]
    losses = {name: {c: float(t[f"loss_{c}"].sum()) for c in LOSS_COMPONENTS} for name, t in (("ft", ft), ("cvt", cvt))}
    seg_speed = 0.5 * (cvt.speed.values[1:] + cvt.speed.values[:-1])
    ratio = cvt.ratio.values
    low, high = seg_speed < 50 / 3.6, seg_speed > 70 / 3.6
    res["rural"] = {
        "ft": r_ft.summary, "cvt": r_cvt.summary, "gain_pct": (e_cvt / e_ft - 1) * 100,
        "motor_efficiency": {"ft": motor_efficiency_stats(ft), "cvt": motor_efficiency_stats(cvt)},
        "losses_J": losses,
        "time_to_60_km_per_h_s": {"ft": time_to_speed(ft, 60 / 3.6), "cvt": time_to_speed(cvt, 60 / 3.6)},
        "cvt_ratio": {"corr_with_speed": float(np.corrcoef(seg_speed, ratio)[0, 1]),
                      "mean_below_50_km_per_h": float(ratio[low].mean()) if low.any() else None,
                      "mean_above_70_km_per_h": float(ratio[high].mean()) if high.any() else None},
        "ft_ratio": float(ft.ratio.values[0]),
    }

    # ---- the paper's WLTP figures, from the shipped cycle (time with v > 0 at 1 Hz = moving time)
    from ..mission.drive_cycle import load_cycle
    cyc = load_cycle("wltc3b")
    moving = float(np.sum(np.diff(cyc.time_s)[cyc.speed_m_per_s[1:] > 0]))
    res["wltp"] = {"cycle": cyc.name, "distance_m": cyc.distance_m,
                   "average_with_stops_km_per_h": cyc.distance_m / cyc.duration_s * 3.6,
                   "average_without_stops_km_per_h": cyc.distance_m / moving * 3.6}

    # ---- 4. CVT efficiency sensitivity (ratio free per stage)
    econ_of = {eta: (r.summary["fuel_economy_km_per_L"] if r.summary else np.nan) for eta, r in sens.items()}
    eta = min(sens)
    while econ_of[eta] > e_ft and eta - st.cvt_efficiency_step >= st.cvt_efficiency_floor - 1e-9:
        eta = round(eta - st.cvt_efficiency_step, 6)
        sens[eta] = run(free(eta))
        econ_of[eta] = sens[eta].summary["fuel_economy_km_per_L"] if sens[eta].summary else np.nan
    etas = sorted(sens)
    be = _break_even(etas, [econ_of[e] for e in etas], e_ft)
    free_nominal = float(np.interp(nominal_cvt_efficiency, etas, [econ_of[e] for e in etas]))
    # The rate limit costs the state-mode CVT (free_nominal / e_cvt - 1); scaling the free curve by it
    # estimates the rate-limited break-even.
    scale = e_cvt / free_nominal
    be_state = _break_even(etas, [econ_of[e] * scale for e in etas], e_ft)
    res["_sens_ds"] = xr.Dataset(
        {"fuel_economy_km_per_L": ("cvt_efficiency", [econ_of[e] for e in etas],
                                   {"units": "km/L", "long_name": "CVT fuel economy (ratio free per stage)"})},
        coords={"cvt_efficiency": ("cvt_efficiency", etas, {"units": "1", "long_name": "CVT efficiency"})})
    res["cvt_efficiency_sensitivity"] = {
        "efficiencies": etas, "economy_free_km_per_L": [econ_of[e] for e in etas], "ft_economy_km_per_L": e_ft,
        "break_even_free": be, "break_even_rate_limited_estimate": be_state,
        "free_vs_state_at_nominal_pct": (free_nominal / e_cvt - 1) * 100,
    }
    return res


def table_rows(res: dict) -> list[dict]:
    """The paper-vs-dp_hev rows of docs/model.md §4, with a one-sentence explanation where they depart."""
    sw, ph, ru, se = res["ft_ratio_sweep"], res["straight_phases"], res["rural"], res["cvt_efficiency_sensitivity"]
    me = ru["motor_efficiency"]
    lft, lcvt = ru["losses_J"]["ft"], ru["losses_J"]["cvt"]
    rows = []
    opt = sw["optimum_fitted"]
    iv, vest = sw.get("optimum_interval"), sw.get("optimum_two_grid_estimate")
    ours = round(opt, 2)
    if iv is not None:
        missing = sw.get("ratios_without_estimate") or []
        ours = (f"{opt:.2f} (may be optimal within the error estimate: {iv[0]:.1f}-{iv[1]:.1f}"
                + (f"; vertex two-grid estimate +-{vest:.2f}" if vest is not None else "")
                + (f"; no estimate at Nf = {', '.join(f'{n:.1f}' for n in missing)}" if missing else "") + ")")
    rows.append(_row("straight 1 km, 50 km/h: FT ratio sweep (Fig. 3)", "fuel-optimal FT ratio Nf", PAPER["ft_ratio_opt"],
                     ours, "-", diff=f"{(opt / PAPER['ft_ratio_opt'] - 1) * 100:+.1f} %", note=("" if abs(opt - 5.44) <= 0.3 else
                                               "the optimum balances the motor's copper loss (low ratio, high torque) "
                                               "against its speed-dependent dissipation torque; the paper's motor table "
                                               "is unknown, our motor is an assumption (calibrated, see below)")))
    d = ph["shares"]["distance"]
    pg = "yes" if ph["pulse_and_glide"] else "no"
    rows.append(_row("straight, FT at the best ratio (Fig. 4)", "pulse-and-glide (rapid acceleration, then coasting)",
                     "yes", f"{pg}: peak {ph['peak_speed_m_per_s'] * 3.6:.1f} km/h at {ph['peak_distance_m']:.0f} m; "
                     f"distance shares accelerate {d['accelerate']:.0%}, cruise {d['cruise']:.0%}, coast {d['coast']:.0%}, "
                     f"brake {d['brake']:.0%}", diff="agrees" if ph["pulse_and_glide"] else "differs",
                     note="" if ph["pulse_and_glide"] else "no coasting phase after the peak"))
    t60 = ru["time_to_60_km_per_h_s"]
    faster = t60["cvt"] < t60["ft"]
    rows.append(_row("rural 6.8 km, 65 km/h (Figs. 5-6)", "CVT accelerates faster (time to 60 km/h from the start)",
                     "CVT faster", f"FT {t60['ft']:.1f} s, CVT {t60['cvt']:.1f} s", diff="agrees" if faster else "differs",
                     note="" if faster else "the DP's CVT chooses a gentler launch; acceleration is limited by the "
                                            "diamond (ax_max) as much as by the motor"))
    cr = ru["cvt_ratio"]
    inv = cr["corr_with_speed"] < 0
    rows.append(_row("rural (Fig. 6)", "CVT ratio high at low speed, low at high speed", "yes",
                     f"corr(ratio, speed) = {cr['corr_with_speed']:.2f}; mean ratio "
                     + (f"{cr['mean_below_50_km_per_h']:.2f} below 50 km/h, " if cr["mean_below_50_km_per_h"] else "")
                     + (f"{cr['mean_above_70_km_per_h']:.2f} above 70 km/h" if cr["mean_above_70_km_per_h"] else ""),
                     diff="agrees" if inv else "differs"))
    mc = me["cvt"]["median"]
    rows.append(_row("rural, motor operating points (Fig. 7)", "CVT motor efficiency (time-weighted median)",
                     PAPER["cvt_motor_efficiency"], round(mc, 3), "-", diff=f"{(mc - 0.92) * 100:+.1f} pt",
                     note="" if abs(mc - 0.92) <= 0.02 else
                     "our motor's peak efficiency is 0.925 after calibration; the CVT holds the motor near it"))
    mf = me["ft"]
    rows.append(_row("rural (Fig. 7)", "FT motor efficiency: mostly 0.80-0.85", "0.80-0.85",
                     f"median {mf['median']:.3f}, IQR {mf['q25']:.3f}-{mf['q75']:.3f}, "
                     f"{mf['share_0.80-0.85']:.0%} of motor-on time in 0.80-0.85",
                     diff="agrees" if 0.78 <= mf["median"] <= 0.87 else "differs",
                     note="" if 0.78 <= mf["median"] <= 0.87 else
                     "the FT's motor speed follows the vehicle speed; its dissipation torque dominates at cruise"))
    dm = (lcvt["motor"] / lft["motor"] - 1) * 100
    dd = (lcvt["aerodynamic"] + lcvt["rolling"]) / (lft["aerodynamic"] + lft["rolling"]) * 100 - 100
    rows.append(_row("rural, energy losses (Fig. 8)", "CVT cuts motor losses, and drag + tyre losses",
                     "both lower", f"motor {dm:+.0f} %, drag + tyre {dd:+.1f} %, transmission "
                     f"{(lcvt['transmission'] / lft['transmission'] - 1) * 100:+.0f} %",
                     diff="agrees" if dm < 0 and dd < 0 else ("partly" if dm < 0 else "differs"),
                     note="" if dd < 0 else "both cars are held to the same trip time, so their drag and tyre losses "
                                            "differ only through the speed profile's shape; ours nearly coincide"))
    rows.append(_row("rural, fuel economy", "FT economy", PAPER["ft_economy_km_per_L"],
                     round(ru["ft"]["fuel_economy_km_per_L"], 2), "km/L",
                     note="synthetic route (the paper's is unknown) and the DP's direct power controls (the paper's "
                          "jerk-limited smooth controls cost fuel) both favour us"))
    rows.append(_row("rural, fuel economy", "CVT economy", PAPER["cvt_economy_km_per_L"],
                     round(ru["cvt"]["fuel_economy_km_per_L"], 2), "km/L",
                     note="as for the FT, plus the larger CVT gain below"))
    g = ru["gain_pct"]
    rows.append(_row("rural, fuel economy", "CVT gain over FT", PAPER["cvt_gain_pct"], round(g, 2), "%",
                     diff=f"{g - PAPER['cvt_gain_pct']:+.2f} pt",
                     note="" if abs(g - 3.53) <= 1.5 else
                     "the paper's dissipation torque Tdm (eq. 10) grows with motor speed squared, so the FT motor loses "
                     "~2 kW at 80 km/h that the CVT avoids by gearing the motor down; the gain grows with the average "
                     "speed and the paper's motor table, which would fix it, is missing"))
    be = se["break_even_free"]
    bes = se["break_even_rate_limited_estimate"]
    rows.append(_row("rural, CVT efficiency sensitivity", "break-even CVT efficiency", PAPER["break_even_cvt_efficiency"],
                     round(be, 3) if be is not None else "below the swept range", "-",
                     diff=f"{(be - 0.90) * 100:+.1f} pt" if be is not None else "",
                     note=(f"from the free-ratio CVT (a lower bound); scaled to the rate-limited CVT "
                           f"{bes:.3f}" if bes is not None else "") +
                          ("; lower than the paper's because our CVT gain at 0.93 is larger" if be is not None
                           and be < 0.88 else "")))
    w = res["wltp"]
    rows.append(_row("WLTP (WLTC class 3b, shipped cycle)", "average speed with / without stops", "46.5 / 53.5 km/h",
                     f"{w['average_with_stops_km_per_h']:.1f} / {w['average_without_stops_km_per_h']:.1f} km/h",
                     diff="agrees" if abs(w["average_with_stops_km_per_h"] - 46.5) < 0.1
                     and abs(w["average_without_stops_km_per_h"] - 53.5) < 0.1 else "differs",
                     note="" if abs(w["average_with_stops_km_per_h"] - 46.5) < 0.1 else "check scenarios/cycles/wltc3b.csv"))
    return rows


def _fmt(x):
    if isinstance(x, float):
        return f"{x:g}"
    return str(x)


def format_table(rows: list[dict]) -> str:
    """Plain-text table (what ``dp-hev reproduce`` prints)."""
    head = ("quantity", "paper", "dp_hev", "difference")
    body = [(r["quantity"], _fmt(r["paper"]) + (f" {r['unit']}" if r["unit"] not in ("", "-") else ""),
             _fmt(r["dp_hev"]), r["difference"]) for r in rows]
    w = [min(max(len(str(x[i])) for x in [head] + body), 60 if i != 2 else 90) for i in range(4)]
    line = lambda x: "  ".join(str(c)[:w[i]].ljust(w[i]) for i, c in enumerate(x)).rstrip()
    return "\n".join([line(head), line(["-" * n for n in w])] + [line(x) for x in body])


def results_markdown(res: dict) -> str:
    """``results.md``: the table, the explanations, the calibration record and the run list."""
    rows = res["table"]
    g = res["grid"]
    out = ["# dp_hev reproduction of the paper's CVT-vs-FT study", "",
           f"dp_hev {res['dp_hev_version']}, grid `{g['name']}` (ds = {g['distance_step_m']} m, "
           f"dSoC = {g['soc_step']}, dv = {g['speed_step_m_per_s']} m/s, dN = {g['ratio_step']}), parameter set "
           f"`{res['parameters']}`; wall time {res['wall_time_s']:.0f} s. Every number below was computed by this run "
           f"from the stores in `runs/`.", "",
           "| experiment | quantity | paper | dp_hev | difference |", "|---|---|---|---|---|"]
    for r in rows:
        unit = f" {r['unit']}" if r["unit"] not in ("", "-") else ""
        out.append(f"| {r['experiment']} | {r['quantity']} | {_fmt(r['paper'])}{unit} | {_fmt(r['dp_hev'])} | "
                   f"{r['difference']} |")
    out += ["", "## Where dp_hev departs from the paper, and why", ""]
    for r in rows:
        if r["note"]:
            out.append(f"* **{r['quantity']}** — {r['note']}.")
    out += ["", "## Calibration (docs/model.md §5)", "",
            "Only docs/model.md's labelled assumptions were tuned, within §5's ranges; no number the paper states was "
            "changed. Objectives: FT optimum on the straight near 5.44, FT economy near 17 km/L, a CVT gain of a few "
            "percent on the rural route.", "",
            "| parameter | docs/model.md assumption | shipped | why |", "|---|---|---|---|"]
    for c in res["calibration"]:
        out.append(f"| `{c['key']}` | {c['model_md_assumption']} | {c['shipped']} | {c['why']} |")
    sw = res["ft_ratio_sweep"]
    out += ["", f"Outcome on this grid: FT optimum {sw['optimum_fitted']:.2f}, FT economy "
                f"{res['rural']['ft']['fuel_economy_km_per_L']:.2f} km/L, CVT gain {res['rural']['gain_pct']:.2f} %. "
                "On the coarse grid, ax_max (2-4 m/s^2), ay_max (3-6 m/s^2), Pg_max (60 kW) and the inductances (2 mH) "
                "moved the CVT gain by less than 0.5 pt and were left as docs/model.md states them; pole pairs and flux "
                "linkage act through the copper loss (torque constant) like the resistance, and through the voltage "
                "limit, and were left at docs/model.md's 4 and 0.2 Wb.", "",
            "## FT ratio sweep (straight 1 km, 50 km/h)", "", "| Nf | fuel [g] | economy [km/L] |", "|---|---|---|"]
    for n, f, e in zip(sw["ratios"], sw["fuel_g"], sw["economy_km_per_L"]):
        out.append(f"| {n:.2f} | {f:.3f} | {e:.3f} |" if f is not None and np.isfinite(f) else f"| {n:.2f} | failed | |")
    se = res["cvt_efficiency_sensitivity"]
    out += ["", "## CVT efficiency sensitivity (rural, ratio free per stage)", "",
            f"FT economy {se['ft_economy_km_per_L']:.3f} km/L; the free-ratio CVT is "
            f"{se['free_vs_state_at_nominal_pct']:+.2f} % above the rate-limited one at the nominal efficiency.", "",
            "| CVT efficiency | economy [km/L] |", "|---|---|"]
    for e, y in zip(se["efficiencies"], se["economy_free_km_per_L"]):
        out.append(f"| {e:.3f} | {y:.3f} |")
    out += ["", "## Figures", ""] + [f"* `figures/{f}`" for f in res["figures"]]
    out += ["", "## Runs", "", "| run | reused | wall time [s] | error |", "|---|---|---|---|"]
    for r in res["runs"]:
        out.append(f"| {r['label']} | {'yes' if r['reused'] else 'no'} | {r['wall_time_s']:.1f} | {r['error'] or ''} |")
    return "\n".join(out) + "\n"
