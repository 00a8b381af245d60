"""One grid level of a solve: the search of the time multiplier ``mu`` over backward passes, then the rollout.

The stage cost is ``fuel + mu * dt``; ``mu`` (kg/s) is searched (bracketing, then Illinois false position) until
the rolled-out trip time is within the settings' tolerance of the target (:func:`search_multiplier`). Each
iterate is a full backward pass and rollout. Plain grids (:mod:`.plain`) and banded refinement
(:mod:`.refinement`) are built from :func:`solve_level`.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from .backward import BackwardStats, backward_pass, table_bytes
from .diagnosis import binding_summary, infeasibility_error
from .discretisation import Discretisation, discretise
from ..errors import InfeasibleMissionError, InputError, SolveFailedError
from .grid import Grid
from ..base.progress import progress_bar
from .paths import path_fuel_kg, rollout_path_arrays, trajectory_from_path
from ..mission.scenario import Scenario
from .settings import Solution, SolverSettings
from .trajectory import summarise

__all__ = ["multiplier_scale_kg_per_s", "TIME_AIM_FRACTION", "Iterate", "solve_level", "search_multiplier", "slope_from", "memory_estimate_bytes",
           "available_memory_bytes"]


#: The multiplier search aims at this share of the trip-time tolerance: the reported fuel is at the rolled-out trip
#: time, and on the rural route the 0.2 % tolerance alone is worth up to 0.28 % of fuel (``mu dT``); where the trip
#: time jumps across the aim, the nearer side within the whole tolerance is accepted (:func:`search_multiplier`).
TIME_AIM_FRACTION = 0.25


@dataclass
class Iterate:
    mu: float
    gap_s: float          # rolled-out trip time minus target
    path: dict
    value_kg: float       # V_0 at the start state: the backward pass's estimate of fuel + mu T




def solve_level(scenario: Scenario, grid: Grid, settings: SolverSettings, progress: bool, checkpoint,
                 warm: tuple[float, float | None] | None, disc: Discretisation | None = None,
                 aim: float = TIME_AIM_FRACTION) -> Solution:
    """One grid level of :func:`solve`: the multiplier search and the rollout (no error estimate).

    ``aim``: the share of the trip-time tolerance the search aims at (:func:`search_multiplier`; 1 for the banded levels below
    the result, whose fuels enter the error estimate moved to the target trip time).
    ``warm``: ``(mu0, dT/dmu)`` to start the search from (the coarse level's), or None. ``disc``: the
    discretisation to solve (a banded pass's), instead of ``grid``'s whole lattice.
    """
    t_start = time.perf_counter()
    ck = checkpoint
    banded = disc is not None and disc.band is not None
    if disc is None:
        disc = discretise(scenario, grid, settings.ratio_mode)
    K = disc.n_stages
    mu0 = 0.0 if settings.initial_multiplier_kg_per_s is None else settings.initial_multiplier_kg_per_s
    slope = None
    if ck is not None and ck.progress.get("warm_start"):
        mu0, slope = ck.progress["warm_start"]["mu0"], ck.progress["warm_start"]["slope"]
    elif disc.ratio_mode == "state" and settings.warm_start and not banded:
        # The free-ratio problem on the same grid is a cheap relaxation with nearly the same multiplier
        # (measured: a much closer start than the coarse level's state solve, whose ratio grid is coarser;
        # each state pass costs ~1 min on the rural route): start there, and start it from ``warm``.
        pre = solve_level(scenario, grid, dataclasses.replace(settings, ratio_mode="free"), progress, None, warm)
        mu0, slope = pre.mu, slope_from(pre.iterations, scenario.driving_time_s)
        del pre
        if ck is not None:
            ck.set_warm_start(mu0, slope)
    elif warm is not None:
        mu0, slope = warm
        if ck is not None:
            ck.set_warm_start(mu0, slope)
    need = memory_estimate_bytes(disc, settings)
    avail = available_memory_bytes()
    if avail is not None and need > avail:
        raise InputError(f"grid {grid.name}: the solve needs about {need / 2 ** 30:.1f} GiB "
                         f"(value functions {disc.value_shape}) but {avail / 2 ** 30:.1f} GiB are available; "
                         f"use a coarser grid")
    # One buffer: only the accepted iterate's value functions are kept (each pass overwrites them).
    V = np.empty(disc.value_shape)
    # the search meets the driving time (trip time less the dwell at stops); the iterations record it
    target = scenario.driving_time_s
    tol = settings.time_tolerance * scenario.trip_time_s
    stats = BackwardStats()
    iterations = []
    bars = progress_bar if progress else None
    # no total: the search usually needs a few of its max_multiplier_iterations passes
    outer = bars(total=None, desc=f"{scenario.name} [{grid.name}] time multiplier", unit="pass") if bars else None
    # Stage tables do not depend on mu: keep them across passes when they fit the cache budget.
    tables = [None] * K if table_bytes(disc) * K <= settings.table_cache_bytes else None

    latest: list[Iterate] = []        # the last iterate evaluated: V holds its values

    def f(mu) -> Iterate:
        e = _evaluate(mu)
        latest[:] = [e]
        return e

    def _evaluate(mu) -> Iterate:
        if len(iterations) >= settings.max_multiplier_iterations:
            raise SolveFailedError(f"{scenario.name}: time multiplier search did not meet the trip time within "
                             f"{settings.time_tolerance:.2%} in {settings.max_multiplier_iterations} backward passes; "
                             f"refine the grid's speed step or raise time_tolerance")
        n = len(iterations)
        if ck is not None and n < len(ck.progress["iterations"]):
            # replay a pass the interrupted solve finished: the search is deterministic
            rec = ck.progress["iterations"][n]
            if rec["mu"] != mu:
                raise InputError(f"{ck.path}: checkpoint does not match this solve (multiplier {mu!r} vs "
                                 f"{rec['mu']!r}); start over with --overwrite")
            iterations.append(rec)
            if outer is not None:
                outer.update(1)
            return Iterate(mu, rec["trip_time_s"] - target, None, rec["value_g"] * 1e-3)
        start = ck.resumable_stage(n, mu) if ck is not None else None
        if start is not None:
            ck.load_values(V, start)
        elif ck is not None:
            ck.begin_pass(n, mu)
        bar = bars(total=K, initial=K - (start if start is not None else K), desc=f"backward pass {n + 1} mu={mu:.3e}",
                   leave=False, unit="stage") if bars else None
        try:
            _, st = backward_pass(disc, mu, settings.terminal_penalty_kg, out=V, progress=bar, tables=tables,
                                  on_stage=ck.stage_done if ck is not None else None, start_stage=start)
        finally:
            if bar is not None:
                bar.close()
        stats.evaluations += st.evaluations
        stats.table_seconds += st.table_seconds
        stats.backup_seconds += st.backup_seconds
        start_vals = V[0, :, 0, disc.soc_index0]
        if not np.isfinite(start_vals).any():
            raise infeasibility_error(disc, scenario)
        path, done = rollout_path_arrays(disc, V, np.full(K, mu))
        if done < K:
            raise infeasibility_error(disc, scenario)
        t = float(np.sum(path["dt"]))
        e = Iterate(mu, t - target, path, float(start_vals.min()))
        record = {"mu": mu, "trip_time_s": t, "fuel_g": path_fuel_kg(disc, path) * 1e3, "value_g": e.value_kg * 1e3}
        iterations.append(record)
        if ck is not None:
            ck.end_pass(record)
        if outer is not None:
            outer.update(1)
            outer.set_postfix(mu=f"{mu:.3e}", T=f"{t:.2f}/{target:.2f}s")
        return e

    try:
        result = search_multiplier(f, tol, target, scenario, mu0, slope,
                         multiplier_scale_kg_per_s(disc.constants), aim=aim,
                         describe=lambda path: binding_summary(disc, path) if path is not None else None)
        jump = None
        if not isinstance(result, Iterate):
            # T jumps across the whole tolerance band (two rolled-out profile shapes): the faster side arrives early,
            # and F*(T) does not increase with T, so its fuel still bounds the target's optimum from above (the
            # error estimate moves it to the target with dF/dT = -mu); evaluated again unless it was the last pass
            slow, fast = result
            jump = [target + slow.gap_s + scenario.dwell_time_s, target + fast.gap_s + scenario.dwell_time_s]
            result = fast if latest and latest[0] is fast else f(fast.mu)
        stage_mu = np.full(K, result.mu)
        values, path = V, result.path
        if path is None:
            # the accepted pass was finished before an interruption: its values are in the checkpoint
            ck.load_values(V, 0)
            path, _ = rollout_path_arrays(disc, V, stage_mu)
        # V holds the last pass's values, and the accepted iterate is always the last one evaluated
    finally:
        if outer is not None:
            outer.close()
    traj = trajectory_from_path(disc, path, scenario)
    soc_err = float(traj.soc[-1]) - float(traj.soc[0])
    if abs(soc_err) > settings.soc_tolerance:
        raise SolveFailedError(f"{scenario.name}: final SoC {float(traj.soc[-1]):.5f} misses SoC(0) = {float(traj.soc[0]):.5f} "
                         f"by {soc_err:+.2e} (allowed {settings.soc_tolerance:g}); refine the grid's soc_step or "
                         f"battery_current_points")
    wall = time.perf_counter() - t_start
    summ = summarise(traj, scenario.trip_time_s, scenario.parameters.primary_source.fuel_density_kg_per_L)
    summ.update(mu_kg_per_s=float(stage_mu[0]), ratio_mode=disc.ratio_mode, transmission=scenario.transmission,
                grid=grid.name, backward_passes=len(iterations), evaluations=stats.evaluations, wall_time_s=wall)
    if jump is not None:
        summ["trip_time_jump_s"] = jump
    traj.attrs.update({"scenario": scenario.name, "ratio_mode": disc.ratio_mode, "mu_kg_per_s": float(stage_mu[0])})
    return Solution(scenario, grid, settings, disc, float(stage_mu[0]), stage_mu, values, traj, summ,
                    iterations, stats, wall)


def memory_estimate_bytes(disc: Discretisation, settings: SolverSettings) -> int:
    """Memory a solve needs: the value functions, the stage-table cache (or one table), and slack."""
    values = int(np.prod(disc.value_shape)) * 8
    tb = table_bytes(disc)
    tables = tb * disc.n_stages if tb * disc.n_stages <= settings.table_cache_bytes else tb
    return values + tables + (200 << 20)


def available_memory_bytes() -> int | None:
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


def slope_from(iterations, target):
    """Secant slope dT/dmu (s per kg/s) from the two iterations closest to the target, or None."""
    pts = sorted(iterations, key=lambda it: abs(it["trip_time_s"] - target))[:2]
    if len(pts) < 2 or pts[0]["mu"] == pts[1]["mu"] or pts[0]["trip_time_s"] == pts[1]["trip_time_s"]:
        return None
    return (pts[0]["trip_time_s"] - pts[1]["trip_time_s"]) / (pts[0]["mu"] - pts[1]["mu"])


def multiplier_scale_kg_per_s(c) -> float:
    """The fuel rate that sets the trip-time multiplier's scale (kg/s): the engine's idle rate, or where idling
    costs nothing (a FASTSim fuel converter, whose fuel at zero output is zero) the fuel of 2 % of the generator's
    power at the operating line's mean slope. For the paper's set this is its idle rate, 0.23 g/s."""
    return max(c.idle_fuel_kg_per_s, 0.02 * c.pg_max_W / c.fuel_J_per_kg_eff)


def search_multiplier(f, tol, target, scenario, mu0=0.0, slope=None, idle_rate=2.3e-4, describe=None, aim=TIME_AIM_FRACTION):
    """Find ``mu`` with ``|T(mu) - T| <= aim tol``; ``T(mu)`` is non-increasing.

    Secant steps from ``mu0`` (with ``slope`` dT/dmu, or a scale estimate ``-0.1 T / qf0``), widened
    until the target is bracketed, then Illinois false position (``scenario`` names the mission in the errors; None:
    a search inside a solve step, whose errors are :class:`SolveFailedError`). Where ``T`` jumps across the aim (the rolled-out
    profile switches between two shapes), the nearer side of the jump is accepted if it is within ``tol``
    (evaluated once more unless it was the last one evaluated, so that the accepted iterate is the last one
    evaluated). Returns that ``Iterate``, or the
    bracketing pair (slow, fast) when ``T`` jumps across the whole tolerance band.
    """
    aim = aim * tol
    if scenario is None:
        # a search inside a solve step (the speed-ratio repair): the mission's own search has met the trip time
        what = "trip time"
    else:
        what = "trip time" if scenario.dwell_time_s == 0 else "driving time (the trip time less the dwell at stops)"
    if slope is None or not slope < 0:
        slope = -0.1 * target / idle_rate
    last = f(mu0)
    if abs(last.gap_s) <= aim:
        return last
    slow = last if last.gap_s > 0 else None
    fast = last if last.gap_s < 0 else None
    widen = 1.2
    while slow is None or fast is None:
        mu = last.mu - widen * last.gap_s / slope
        if scenario is None and not -0.05 <= mu <= 2.0:
            raise SolveFailedError(f"time multiplier search: the {what} {target:.1f} s is not bracketed for mu in "
                                   f"[-0.05, 2] kg/s (last {target + last.gap_s:.1f} s)")
        if mu > 2.0:
            raise InfeasibleMissionError(
                f"{scenario.name}: mission infeasible: average speed {scenario.average_speed_m_per_s * 3.6:.1f} km/h "
                f"needs a {what} of {target:.1f} s but the fastest feasible profile takes {target + last.gap_s:.1f} s "
                f"(at most {scenario.length_m / (target + last.gap_s + scenario.dwell_time_s) * 3.6:.1f} km/h average; "
                f"{(describe(last.path) if describe else None) or 'speed limit, acceleration and motor limits bind'}); "
                f"lower the average speed")
        if mu < -0.05:
            raise InfeasibleMissionError(
                f"{scenario.name}: {what} {target:.1f} s is longer than the slowest feasible profile on this "
                f"grid ({target + last.gap_s:.1f} s); raise the average speed")
        e = f(mu)
        if abs(e.gap_s) <= aim:
            return e
        if e.gap_s != last.gap_s and e.mu != last.mu:
            new_slope = (e.gap_s - last.gap_s) / (e.mu - last.mu)
            slope = new_slope if new_slope < 0 else slope
        if (e.gap_s > 0) == (last.gap_s > 0):
            widen *= 2.0            # still on the same side: step further
        if e.gap_s > 0:
            slow = e
        else:
            fast = e
        last = e
    # Illinois false position on g(mu) = T(mu) - target, slow.g > 0 > fast.g
    ga, gb = slow.gap_s, fast.gap_s
    side = 0
    while True:
        a, b = slow.mu, fast.mu
        if abs(b - a) <= 1e-4 * max(abs(a), abs(b)) + 1e-10:
            near = min((slow, fast), key=lambda x: abs(x.gap_s))
            if abs(near.gap_s) <= tol:
                return near if near is last else f(near.mu)
            return slow, fast
        mu = b - gb * (b - a) / (gb - ga)
        if not (min(a, b) < mu < max(a, b)):
            mu = 0.5 * (a + b)
        e = last = f(mu)
        if abs(e.gap_s) <= aim:
            return e
        if e.gap_s > 0:
            slow, ga = e, e.gap_s
            if side == 1:
                gb *= 0.5
            side = 1
        else:
            fast, gb = e, e.gap_s
            if side == -1:
                ga *= 0.5
            side = -1
