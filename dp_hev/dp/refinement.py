"""Multi-level (banded) refinement: a global pass on a coarse lattice, then finer passes inside bands.

A grid with ``band_levels = L`` (:class:`dp_hev.dp.grid.Grid`) is solved as

1. a **global pass** over the whole lattice with the speed (and SoC, ratio-search) steps ``2**L`` times the
   grid's (``state`` mode: the ``free``-ratio relaxation). On a grid with ``rate_limit_method = "repair"`` (the
   default grid) ``state`` mode solves every level as the ``free`` relaxation and then repairs the finest
   optimum onto the rate limit (:mod:`dp_hev.dp.rate_repair`, then :mod:`dp_hev.dp.speed_ratio_repair`); what follows on ratio windows and state levels
   is ``rate_limit_method = "lattice"``;
2. ``L`` **banded passes**, each with the steps halved, keeping at every stage boundary only the window
   of ``2 h + 1`` fine speed nodes centred on the previous level's optimal path (:mod:`dp_hev.dp.band`),
   ``h = band_half_width_steps`` of the previous level's steps, and (``state`` mode) of ``2 h_N + 1`` nodes
   of the grid's ratio lattice, ``h_N = band_ratio_half_width_steps``. In ``state`` mode only the last
   :data:`STATE_LEVELS` levels solve the rate-limited ratio state; the levels below them solve the ``free``
   relaxation (a ratio-state pass costs ~10x a free one and those levels only place the speed band). The
   first state level's ratio window is twice as wide and centred on the free path moved onto the rate limit
   (:func:`rate_feasible_ratios`). Each level's multiplier search starts from the previous level's
   multiplier and the last known slope ``dT/dmu``;
3. a **binding check** after each banded pass: where the rolled-out optimum lies within one fine node of a
   window edge that is not the lattice's edge, the band constrained it, and the level is solved again
   re-centred on its own optimum; a window that binds again is also doubled (at most ``band_max_widenings``
   tries in all). The levels below the last three only place the next band (which re-centres where it binds)
   and are not re-solved: their binding boundaries are recorded (the level just below the last two is re-solved:
   the error estimate's guard uses its fuel). The summary records every widening
   (``-1`` boundaries: the band held no feasible path at all, or, with ``trip_time_unreachable``, no profile
   that meets the trip time the level before met -- at most :data:`TRIP_TIME_WIDENINGS` times -- and both
   windows were widened);
   ``band_bound`` is true only if the last try of one of the last three levels (the result, the error
   estimate's coarse level and its guard) still pressed on an edge.

The work of a level is its window's transitions, not the lattice's, so the finest level costs about as
much as a plain DP with ``2 h + 1`` speed nodes. The error estimate (:mod:`dp_hev.dp.error_estimate`) is
the two-grid one from the last two levels (refinement ratio 2), guarded by the pair before them, so it costs
no extra solve.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from .band import band_around, binding_boundaries
from .diagnosis import BandInfeasible
from .discretisation import discretise
from .error_estimate import lower_estimate, two_grid_estimate, unavailable
from .level import TIME_AIM_FRACTION, multiplier_scale_kg_per_s, slope_from, solve_level
from .paths import trajectory_from_path
from .ratio_treatment import ratio_treatment
from .rate_repair import RepairInfeasible, path_from_trajectory
from .speed_ratio_repair import rate_limited_path
from .trajectory import summarise
from ..errors import FieldError, InfeasibleMissionError

__all__ = ["solve_banded", "repaired_solution", "repair_disc", "finest_level_disc", "boundary_ratios", "path_on_edges",
           "rate_feasible_ratios", "first_state_level",
           "LOOSE_TIME_TOLERANCE_FACTOR", "GLOBAL_MU0_IDLE_FACTOR", "STATE_LEVELS", "TRIP_TIME_WIDENINGS"]

#: The levels before the last three only centre the next band: their multiplier search stops at this many
#: times the trip-time tolerance (fewer backward passes; the next level searches again from there). The level just
#: below the last two meets the full tolerance: it guards the error estimate, and the next band is centred on it.
LOOSE_TIME_TOLERANCE_FACTOR = 10.0

#: ``state`` mode: the last this-many levels solve the rate-limited ratio state; the levels below them (and
#: the global pass) the ``free``-ratio relaxation, whose passes cost about as much as the FT's: they only
#: place the speed band, and the ratio state's pass costs ~10x theirs (measured, rural route). Three, so that
#: the error estimate's guard (:func:`dp_hev.dp.error_estimate.two_grid_estimate`) has three state levels.
STATE_LEVELS = 3

#: The global pass's multiplier search starts at this many times the engine's idle fuel rate.
GLOBAL_MU0_IDLE_FACTOR = 2.0

#: A refinement level whose windows cannot meet the trip time the level before met is solved again with both windows
#: twice as wide, at most this many times (within ``band_max_widenings``) before the mission is called infeasible.
TRIP_TIME_WIDENINGS = 2


def boundary_ratios(traj) -> np.ndarray:
    """(K+1,) the ratio at each stage boundary of a trajectory: the ratio state (``state`` mode), else the
    mean of the neighbouring stages' operating ratios (ends: the end stages')."""
    if "ratio_node" in traj:
        return np.asarray(traj.ratio_node.values, float)
    r = np.asarray(traj.ratio.values, float)
    return np.concatenate([r[:1], 0.5 * (r[:-1] + r[1:]), r[-1:]])


def path_on_edges(traj, edges_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(K+1,) speed and boundary ratio (:func:`boundary_ratios`) of a trajectory at the stage boundaries
    ``edges_m``: its own values on its own stages, else interpolated in distance (graded stages change length from
    level to level, :meth:`dp_hev.dp.grid.Grid.level_stage_factor`; the start, the end and the stops are
    boundaries of every level)."""
    d = np.asarray(traj.distance.values, float)
    v, r = np.asarray(traj.speed.values, float), boundary_ratios(traj)
    if d.size == edges_m.size and np.array_equal(d, edges_m):
        return v, r
    return np.interp(edges_m, d, v), np.interp(edges_m, d, r)


def rate_feasible_ratios(ratios: np.ndarray, stage_time_s: np.ndarray, rate_max_per_s: float,
                         lo: float, hi: float) -> np.ndarray:
    """(K+1,) a boundary-ratio path moved onto the rate limit ``|N_{k+1} - N_k| <= rate_max dt_k``.

    The mean of a forward and a backward clamp of ``ratios`` to the limit: both are feasible, and so is
    their mean (the constraint set is convex), which, unlike either clamp, does not lag the path on one
    side. A ``free``-ratio path (no rate limit) placed this way is a centre the ratio state can follow.
    """
    r = np.clip(np.asarray(ratios, float), lo, hi)
    step = rate_max_per_s * np.asarray(stage_time_s, float)
    fwd, bwd = r.copy(), r.copy()
    for k in range(step.size):
        fwd[k + 1] = np.clip(fwd[k + 1], fwd[k] - step[k], fwd[k] + step[k])
    for k in range(step.size - 1, -1, -1):
        bwd[k] = np.clip(bwd[k], bwd[k + 1] - step[k], bwd[k + 1] + step[k])
    return 0.5 * (fwd + bwd)


def _level_summary(sol, level: int, widenings: int, bound: int, kept: float, wall: float,
                   passes: int | None = None, evaluations: int | None = None) -> dict:
    """One level's record; ``passes``/``evaluations``: over all its tries (default: the accepted one's)."""
    s = sol.summary
    return {"level": level, "grid": sol.grid.name, "ratio_mode": sol.disc.ratio_mode,
            "speed_step_m_per_s": sol.grid.speed_step_m_per_s,
            "ratio_step": sol.grid.ratio_step if sol.disc.ratio_mode == "state" else None,
            "speed_nodes_per_boundary": sol.disc.n_speed_window, "ratio_nodes_per_boundary": sol.disc.n_ratio_window,
            "fuel_g": s["fuel_g"], "trip_time_s": s["trip_time_s"], "mu_kg_per_s": s["mu_kg_per_s"],
            "backward_passes": s["backward_passes"] if passes is None else passes,
            "evaluations": s["evaluations"] if evaluations is None else evaluations,
            "band_widenings": widenings, "band_bound_boundaries": bound,
            "transition_fraction_kept": kept, "wall_time_s": wall}


def _kept_fraction(disc) -> float:
    """Share of the lattice's state-transition pairs ``(v, N) -> (v', N')`` a banded pass keeps per stage."""
    full = disc.speeds_m_per_s.size * (disc.ratios.size if disc.ratio_mode == "state" else 1)
    kept = disc.n_speed_window * disc.n_ratio_window
    return (kept / full) ** 2


def _level(scenario, grid, level: int, mode: str):
    """Grid and lattice of one level; the SoC step is coarsened by the level's factor where the SoC window and
    SoC(0) still fall on its nodes, else by the largest power of two that fits (at worst not at all)."""
    f = 2 ** (grid.band_levels - level)
    while True:
        g = grid.level_grid(level, soc_factor=f)
        try:
            return g, discretise(scenario, g, mode)
        except FieldError:
            if f == 1:
                raise
            f //= 2


def _half_widths(grid, first_state_level: bool) -> tuple[int, float]:
    """A level's initial window half-widths in its own nodes: speed ``h`` previous-level steps (2 h nodes),
    ratio ``h_N`` nodes (doubled on the first state level, centred on the free path moved onto the rate limit)."""
    return (int(round(grid.band_half_width_steps * 2)),
            max(1.0, grid.band_ratio_half_width_steps * (2 if first_state_level else 1)))


def first_state_level(band_levels: int) -> int:
    """The first level that solves the ratio state (``state`` mode; see :data:`STATE_LEVELS`)."""
    return max(1, band_levels - STATE_LEVELS + 1)


def finest_level_disc(scenario, grid, ratio_mode: str | None = None):
    """The last level's discretisation with un-widened windows (for memory estimates; offsets all 0)."""
    from .band import Band
    treatment = ratio_treatment(scenario.transmission, ratio_mode, grid)
    # repaired: the relaxation's passes are the work; the repair's tables are (K, 2 n_N - 1)
    mode = "free" if treatment.repaired else treatment.mode
    _, lattice = _level(scenario, grid, grid.band_levels, mode)
    K1 = lattice.n_stages + 1
    half_v, half_r = _half_widths(grid, False)
    n_v = min(lattice.speeds_m_per_s.size, 2 * half_v + 1)
    n_r = min(lattice.ratios.size, int(round(2 * half_r)) + 1) if mode == "state" else 1
    zeros = np.zeros(K1, np.int64)
    return dataclasses.replace(lattice, band=Band(zeros, n_v, zeros, n_r))


def solve_banded(scenario, grid, settings, progress: bool = False):
    """Solve ``scenario`` on a banded ``grid`` (``band_levels > 0``); see the module docstring.

    ``state`` mode on a grid with ``rate_limit_method = "repair"`` solves the banded ``free``-ratio relaxation
    and repairs its optimum onto the rate limit (:mod:`dp_hev.dp.rate_repair`); where no rate-feasible ratio
    path exists along it, the lattice ratio state is solved instead (``summary["rate_limit"]`` says which).

    Returns
    -------
    dp_hev.dp.solver.Solution
        The finest level's solution; ``summary["banded_levels"]`` lists every level (grid, fuel,
        window sizes, passes, widenings, kept share of the transitions, wall time) and
        ``summary["band_bound"]`` whether a band of the last three levels still bound.
    """
    t_start = time.perf_counter()
    if not ratio_treatment(scenario.transmission, settings.ratio_mode, grid).repaired:
        sol = _solve_levels(scenario, grid, settings, progress)
    else:
        relaxed = _solve_levels(scenario, grid, dataclasses.replace(settings, ratio_mode="free"), progress)
        try:
            sol = repaired_solution(relaxed)
        except RepairInfeasible as exc:
            sol = _solve_levels(scenario, dataclasses.replace(grid, rate_limit_method="lattice"),
                                dataclasses.replace(settings, ratio_mode="state"), progress)
            sol.summary["rate_limit"] = {"method": "lattice", "repair_failed": str(exc),
                                         "relaxation_fuel_g": relaxed.summary["fuel_g"]}
        sol.grid = grid
        sol.wall_time_s = time.perf_counter() - t_start
        sol.summary.update(grid=grid.name, wall_time_s=sol.wall_time_s)
    # the settings asked for, not the last level's (its ratio mode and error_estimate = False are the chain's
    # business): the store records them, and the run library matches a stored run on them
    sol.settings = settings
    return sol


def repaired_solution(relaxed):
    """The ``state``-mode solution from a ``free``-ratio one: its optimum repaired onto the rate limit.

    The repair (:func:`dp_hev.dp.speed_ratio_repair.rate_limited_path`) is the least-fuel rate-feasible ratio path
    along the relaxation's optimum, then the speeds and ratios re-optimised together along its charge path. The
    trajectory becomes the repaired one (``ratio_node`` on the lattice of the relaxation's finest search ratios); the
    value functions and the discretisation stay the relaxation's (a store of it rolls out and repairs again,
    :func:`dp_hev.runs.rollout.rollout_store`). The relaxation bounds the rate-limited optimum from below, so the
    bracket's lower end stays the relaxation's and the error estimate grows by what the repair cost;
    ``summary["rate_limit"]`` records the relaxation's fuel, the repair cost and the stages that move at the rate
    limit.

    Raises
    ------
    RepairInfeasible
        If no rate-feasible ratio path exists along the relaxation's optimum.
    """
    sc = relaxed.scenario
    disc = relaxed.disc
    path, info = rate_limited_path(disc, path_from_trajectory(relaxed.trajectory, disc.n_engine), disc.search_ratios,
                                   relaxed.mu)
    traj = trajectory_from_path(repair_disc(disc), path, sc)
    traj.attrs.update({**relaxed.trajectory.attrs, "ratio_mode": "state"})
    s = dict(relaxed.summary)
    f_relaxed, t_relaxed = s["fuel_g"], s["trip_time_s"]
    s.update(summarise(traj, sc.trip_time_s, sc.parameters.primary_source.fuel_density_kg_per_L))
    repair = s["fuel_g"] - f_relaxed
    s["ratio_mode"] = "state"
    if s.get("fuel_error_estimate_g") is not None:
        # the relaxation bounds the rate-limited optimum from below: the bracket keeps its lower end, and E grows by
        # what the repair cost (the fuels at the target trip time move with dF/dT = -mu, as the levels')
        lower = s["fuel_lower_estimate_g"]
        moved = repair + 1e3 * relaxed.mu * (s["trip_time_s"] - t_relaxed)
        for key in ("fuel_at_target_trip_time_g", "fuel_extrapolated_g"):
            if s.get(key) is not None:
                s[key] += moved
        s["fuel_error_estimate_g"] = min(s["fuel_g"], s["fuel_at_target_trip_time_g"]) - lower
        s["fuel_lower_estimate_g"] = lower_estimate(s["fuel_g"], s["fuel_at_target_trip_time_g"],
                                                    s["fuel_error_estimate_g"])
        s["error_estimate_method"] += " + rate-limit repair cost"
    step = float(disc.search_ratios[1] - disc.search_ratios[0]) if disc.search_ratios.size > 1 else 0.0
    gain = info.pop("speed_ratio_gain_g")
    # the ratio-only repair's fuel as the trajectory counts it (start penalties and dwell idling included: the
    # engine states are the relaxation's in both, so the speed-ratio rounds' gain carries over unchanged)
    s["rate_limit"] = {"method": "repair", "relaxation_fuel_g": f_relaxed, "repair_cost_g": repair,
                       "ratio_lattice_step": step, "ratio_repair_fuel_g": s["fuel_g"] + gain, **info}
    relaxed.trajectory = traj
    relaxed.summary = s
    return relaxed


def repair_disc(disc):
    """The discretisation a repaired path is built in: the relaxation's, with the repair's ratio lattice."""
    return dataclasses.replace(disc, ratio_mode="state", ratios=disc.search_ratios, band=None)


def _solve_levels(scenario, grid, settings, progress: bool = False):
    """:func:`solve_banded` without the repair: every level in the settings' (or the default) ratio mode."""
    t_start = time.perf_counter()
    mode = ratio_treatment(scenario.transmission, settings.ratio_mode, grid).mode
    base = dataclasses.replace(settings, ratio_mode=mode, error_estimate=False)
    # levels below the last two only place bands: their trip time need not meet the target as closely
    loose = dataclasses.replace(base, time_tolerance=min(0.05, LOOSE_TIME_TOLERANCE_FACTOR * base.time_tolerance))
    global_mode = "free" if mode == "state" else mode
    g0, lattice0 = _level(scenario, grid, 0, global_mode)
    t0 = time.perf_counter()
    # the global pass's search starts at twice the idle fuel rate, not at mu = 0 (the slowest profile, a wasted
    # pass): measured mu of the shipped missions 4.5e-4 to 1.2e-3 kg/s, idle 2.3e-4 kg/s
    mu0 = GLOBAL_MU0_IDLE_FACTOR * multiplier_scale_kg_per_s(scenario.parameters.kernel_constants("ft"))
    if settings.initial_multiplier_kg_per_s is not None:       # a neighbouring mission's (dp-hev front)
        mu0 = settings.initial_multiplier_kg_per_s
    prev = solve_level(scenario, g0, dataclasses.replace(loose if grid.band_levels > 1 else base,
                                                          ratio_mode=global_mode), progress, None, (mu0, None),
                        disc=lattice0, aim=1.0 if grid.band_levels > 1 else TIME_AIM_FRACTION)
    levels = [_level_summary(prev, 0, 0, 0, 1.0, time.perf_counter() - t0)]
    # (ratio mode, summary) of every level, for the error estimate's guard (not their value functions)
    level_summaries = [(prev.disc.ratio_mode, prev.summary)]
    history = []
    before_last = prev
    # dT/dmu, kept across levels and tries: a re-centred try has one iterate of its own, and a secant
    # step from a guessed slope can overshoot by a wide margin (measured: 6 extra passes on one state level)
    slope = slope_from(prev.iterations, scenario.driving_time_s)
    state_from = first_state_level(grid.band_levels) if mode == "state" else 1
    for level in range(1, grid.band_levels + 1):
        level_mode = mode if level >= state_from else global_mode
        g, lattice = _level(scenario, grid, level, level_mode)
        pinned = lattice.stop_mask.copy()
        pinned[[0, -1]] = True
        first_state = level_mode == "state" and prev.disc.ratio_mode != "state"
        # a level below the last three only places the next band: a looser trip time, and its binding is recorded,
        # not repaired (the next band re-centres where it binds; measured, rural CVT: a quarter less work, the
        # same fuel at the target trip time to 0.02 g)
        # The level just below the last two guards the error estimate (|F(4h) - F(2h)| / 2): it meets the trip time as
        # they do (a 10x looser trip time moves its speeds by more than the next band's half-width; measured, rural
        # FT: the next band then bound at 384 of 427 boundaries), and a band that binds is re-solved as theirs are,
        # or its fuel is a band's optimum, not its lattice's (measured, monaco-cvt default-x2: bound at 199
        # boundaries, E 0.854 g of which 0.595 g was that guard; re-solved 0.582 g, in half the time)
        placing = level < grid.band_levels - 2          # also its looser trip time
        half_v, half_r = _half_widths(grid, first_state)
        centre = prev
        t0 = time.perf_counter()
        widenings = trip_time_widenings = 0
        passes = evaluations = 0
        recentred_v = recentred_r = False
        last_bound_v = last_bound_r = 0
        while True:
            speed_centre, ratio_centre = path_on_edges(centre.trajectory, lattice.edges_m)
            if level_mode == "state":
                if first_state:
                    # the free-ratio relaxation ignores the rate limit: centre on the nearest path that obeys it
                    stage_time = 2.0 * lattice.stage_length_m / (speed_centre[:-1] + speed_centre[1:])
                    ratio_centre = rate_feasible_ratios(ratio_centre, stage_time,
                                                        lattice.constants.ratio_rate_max_per_s,
                                                        lattice.ratios[0], lattice.ratios[-1])
            else:
                ratio_centre = None
            band = band_around(speed_centre, lattice.speeds_m_per_s, half_v, pinned, ratio_centre,
                               lattice.ratios if level_mode == "state" else None, half_r)
            disc = dataclasses.replace(lattice, band=band)
            slope = slope_from(centre.iterations, scenario.driving_time_s) or slope
            warm = (centre.mu, slope)
            try:
                sol = solve_level(scenario, g, dataclasses.replace(loose if placing else base, ratio_mode=level_mode),
                                   progress, None, warm, disc=disc,
                                   # only the result's fuel is reported at its own trip time: the levels below it
                                   # enter the estimate moved to the target (dF/dT = -mu)
                                   aim=TIME_AIM_FRACTION if level == grid.band_levels else 1.0)
            except BandInfeasible:
                # e.g. the free-ratio centre jumps faster than the rate limit lets the ratio state follow:
                # the band binds everywhere; widen both windows around the same centre
                if widenings >= grid.band_max_widenings:
                    raise
                widenings += 1
                half_v, half_r = 2 * half_v, 2 * half_r
                history.append({"level": level, "speed_bound_at": -1, "ratio_bound_at": -1, "fuel_g": None})
                continue
            except InfeasibleMissionError:
                # the level before met the trip time; this one's windows (a few steps around that profile) may hold
                # it away from the faster (or slower) profile its finer lattice needs (measured: rural-6.8km CVT at
                # 65 km/h, default-x4's sixth level with +-2.5 steps). Widen them around the same centre before the
                # mission is called infeasible at this resolution, at most TRIP_TIME_WIDENINGS times: past that a
                # pass costs 16x or more, and the finer lattice more likely resolves a real limit
                if trip_time_widenings >= min(TRIP_TIME_WIDENINGS, grid.band_max_widenings - widenings):
                    raise
                trip_time_widenings += 1
                widenings += 1
                half_v, half_r = 2 * half_v, 2 * half_r
                history.append({"level": level, "speed_bound_at": -1, "ratio_bound_at": -1, "fuel_g": None,
                                "trip_time_unreachable": True})
                continue
            passes += sol.summary["backward_passes"]
            evaluations += sol.summary["evaluations"]
            slope = slope_from(sol.iterations, scenario.driving_time_s) or slope
            v_index = (sol.trajectory.speed.values - lattice.speeds_m_per_s[0]) / g.speed_step_m_per_s
            r_index = None
            if level_mode == "state":
                r_index = np.rint((sol.trajectory.ratio_node.values - lattice.ratios[0])
                                  / (lattice.ratios[1] - lattice.ratios[0])).astype(np.int64)
            bound_v, bound_r = binding_boundaries(band, v_index, lattice.speeds_m_per_s.size, r_index,
                                                  lattice.ratios.size)
            bound = np.union1d(bound_v, bound_r)
            if bound.size == 0 or widenings >= grid.band_max_widenings or placing:
                break
            # re-centre on the new optimum; a window that binds again after re-centring is also widened, unless the
            # re-centring reduced where it binds (measured, Monaco CVT on graded stages: the first band binds at 59
            # boundaries, re-centred at 1; doubling the window for that one costs 4x a pass)
            widenings += 1
            if bound_v.size:
                half_v *= 2 if recentred_v and bound_v.size >= last_bound_v else 1
                recentred_v = True
            if bound_r.size:
                half_r *= 2 if recentred_r and bound_r.size >= last_bound_r else 1
                recentred_r = True
            last_bound_v, last_bound_r = bound_v.size, bound_r.size
            history.append({"level": level, "speed_bound_at": bound_v.size, "ratio_bound_at": bound_r.size,
                            "fuel_g": sol.summary["fuel_g"]})
            centre = sol
        levels.append(_level_summary(sol, level, widenings, int(bound.size), _kept_fraction(disc),
                                     time.perf_counter() - t0, passes, evaluations))
        before_last, prev = prev, sol
        level_summaries.append((sol.disc.ratio_mode, sol.summary))
    s = sol.summary
    if before_last.disc.ratio_mode == mode:
        third = level_summaries[-3] if len(level_summaries) >= 3 and level_summaries[-3][0] == mode else None
        s.update(two_grid_estimate(s, before_last.summary, scenario.trip_time_s, before_last.grid.name,
                                   third[1] if third is not None else None))
    else:
        s.update(unavailable(f"one refinement level above a {before_last.disc.ratio_mode}-ratio global pass: "
                             f"no two levels of the {mode} problem (use band_levels >= 2)"))
    s.update(grid=grid.name, banded_levels=levels,
             band_bound=any(lv["band_bound_boundaries"] > 0 for lv in levels[-3:]),
             band_widenings=sum(lv["band_widenings"] for lv in levels),
             band_widening_history=history,
             backward_passes=sum(lv["backward_passes"] for lv in levels),
             evaluations=sum(lv["evaluations"] for lv in levels))
    sol.grid = grid
    sol.wall_time_s = time.perf_counter() - t_start
    s["wall_time_s"] = sol.wall_time_s
    return sol
