"""Engine start/stop (docs/model.md §6, the series-hev-epower set): the engine-stopped Bellman kernel against
its twin; a prohibitive start penalty gives back the always-running optimum; a free start lowers the fuel
and stops the engine at standstill; the engine state travels through the trajectory, the store, the
rollout and evaluate; field weakening makes the FT follow the whole WLTC inside its limits."""
import numpy as np
import pytest

import dp_hev
from dp_hev import load_grid, load_parameters, load_scenario
from dp_hev.dp import bellman as bl
from dp_hev.dp import bellman_reference as blr
from dp_hev.dp.backward import stage_table
from dp_hev.dp.cycle_solver import solve_cycle
from dp_hev.dp.discretisation import discretise
from dp_hev.mission.drive_cycle import load_cycle
from dp_hev.runs.rollout import rollout_store
from dp_hev.runs.store import write_cycle_run, write_run


@pytest.fixture(scope="module")
def epower():
    return load_parameters("series-hev-epower")


@pytest.fixture(scope="module")
def straight(epower):
    return load_scenario("straight-1km").with_parameters(epower)


def _solve(sc, grid="coarse"):
    # the error estimate (a second, coarser solve) is tested elsewhere; these tests compare optima
    return dp_hev.solve(sc, load_grid(grid), dp_hev.SolverSettings(error_estimate=False))


def test_engine_stopped_kernel_matches_twin(straight):
    d = discretise(straight, load_grid("coarse"))
    t = stage_table(d, 5)
    rng = np.random.default_rng(2)
    vn = rng.uniform(0.0, 0.05, (d.speeds_m_per_s.size, d.socs.size))
    out = np.empty_like(vn)
    counts = np.zeros(vn.shape[0], np.int64)
    for engine in (1.0, 0.0):
        bl.backup_speed(vn, t.code, t.p_lo, t.p_hi, t.dt, t.ib_ev, d.ib_grid_A, d.pb_grid_W, d.battery_nodes, d.soc_step, 4e-4,
                        d.constants, out, counts, engine)
        exp = blr.backup_speed(vn, t.code, t.p_lo, t.p_hi, t.dt, t.ib_ev, d.ib_grid_A, d.socs, 4e-4,
                               d.constants, engine)
        np.testing.assert_allclose(out, exp, rtol=1e-12, atol=1e-15)
    assert np.isfinite(out).any() and (out >= 0).all()


def test_prohibitive_start_penalty_gives_the_always_running_optimum(straight):
    paper = _solve(load_scenario("straight-1km"))
    huge = _solve(straight.with_parameters(straight.parameters.replace(**{"primary_source.start_penalty_kg": 1.0})))
    assert huge.summary["engine_starts"] == 0 and huge.summary["engine_off_time_s"] == 0.0
    assert huge.summary["fuel_g"] == pytest.approx(paper.summary["fuel_g"], rel=1e-9)


def test_free_start_lowers_the_fuel_and_the_engine_stops(straight):
    paper = _solve(load_scenario("straight-1km"))
    free = _solve(straight.with_parameters(straight.parameters.replace(**{"primary_source.start_penalty_kg": 0.0})))
    s = free.summary
    assert s["fuel_g"] < paper.summary["fuel_g"] - 1.0
    assert s["engine_off_time_s"] > 5.0
    tr = free.trajectory
    off = tr.engine_on.values == 0
    assert np.all(tr.generator_power.values[off] == 0.0) and np.all(tr.fuel_mass_rate.values[off] == 0.0)
    # the fuel adds up: running stages burn idle + generation, each start its penalty
    run = ~off
    burned = float((tr.fuel_mass_rate * tr.stage_time).values[run].sum())
    assert float(tr.fuel_mass[-1]) == pytest.approx(burned, rel=1e-12)     # penalty 0 here


def test_engine_state_in_store_rollout_and_evaluate(straight, tmp_path):
    sol = _solve(straight)
    s = sol.summary
    assert s["engine_off_time_s"] > 0
    n_starts = int(sol.trajectory.engine_start.sum())
    assert s["engine_starts"] == n_starts
    # the start penalty is in the fuel
    tr = sol.trajectory
    burned = float((tr.fuel_mass_rate * tr.stage_time).sum())
    assert float(tr.fuel_mass[-1]) == pytest.approx(burned + n_starts * 0.35e-3, rel=1e-12)
    path = write_run(tmp_path / "r.zarr", sol)
    traj, summ = rollout_store(path, write=False)
    assert summ["fuel_g"] == pytest.approx(s["fuel_g"], rel=1e-12)
    np.testing.assert_array_equal(traj.engine_on.values, sol.trajectory.engine_on.values)
    ev = dp_hev.evaluate(straight, sol.trajectory, load_grid("coarse"))
    assert ev.summary["fuel_g"] == pytest.approx(s["fuel_g"], rel=1e-9)
    assert ev.violations["engine_stopped"]["ok"]
    # a controller that stops the engine where the battery cannot cover the demand is caught
    bad = sol.trajectory.copy()
    bad["engine_on"] = bad.engine_on * 0.0
    ev = dp_hev.evaluate(straight, bad, load_grid("coarse"))
    assert not ev.violations["engine_stopped"]["ok"]


def test_cycle_start_stop_stops_at_standstill_and_round_trips(epower, tmp_path):
    cyc = load_cycle("wltc3").until(589.0)              # the low phase: many stops
    grid = load_grid("coarse")
    paper = solve_cycle(cyc, load_parameters("series-hev"), "ft", grid, error_estimate=False)
    free = solve_cycle(cyc, epower.replace(**{"primary_source.start_penalty_kg": 0.0}), "ft", grid,
                       error_estimate=False)
    huge = solve_cycle(cyc, epower.replace(**{"primary_source.start_penalty_kg": 1.0}), "ft", grid,
                       error_estimate=False)
    assert huge.summary["fuel_g"] == pytest.approx(paper.summary["fuel_g"], rel=1e-9)
    assert free.summary["fuel_g"] < 0.8 * paper.summary["fuel_g"]
    tr = free.trajectory
    standstill = (tr.speed.values[:-1] == 0) & (tr.speed.values[1:] == 0)
    assert standstill.sum() > 50
    on = tr.engine_on.values[standstill] == 1.0
    # at standstill the engine never idles: it is stopped, or running to charge (the charge-current limit
    # can make charging while waiting worth it)
    assert on.mean() < 0.1
    assert np.all(tr.generator_power.values[standstill][on] > 1e3)
    sol = solve_cycle(cyc, epower, "ft", grid, error_estimate=False)
    path = write_cycle_run(tmp_path / "c.zarr", sol)
    traj, summ = rollout_store(path, write=False)
    assert summ["fuel_g"] == pytest.approx(sol.summary["fuel_g"], rel=1e-12)
    assert summ["engine_starts"] == sol.summary["engine_starts"] > 0


def test_field_weakening_ft_follows_the_whole_wltc_inside_its_limits(epower):
    cyc = load_cycle("wltc3")
    with pytest.raises(dp_hev.InfeasibleMissionError, match="field_weakening"):
        solve_cycle(cyc, load_parameters("series-hev"), "ft", load_grid("coarse"), error_estimate=False)
    sol = solve_cycle(cyc, epower, "ft", load_grid("coarse"), error_estimate=False)
    tr = sol.trajectory
    c = epower.kernel_constants("ft")
    wm, iq, i_d = tr.motor_speed.values, tr.motor_current.values, tr.motor_d_current.values
    assert wm.max() > 1.1 * c.v_phase_max_V / (c.pole_pairs * c.flux_Wb)     # beyond the id = 0 top speed
    assert (i_d < -1.0).sum() > 10 and np.all(i_d <= 0.0)
    assert np.all(i_d ** 2 + iq ** 2 <= c.imax_A ** 2 * (1 + 1e-9))
    vd = c.rm_ohm * i_d - c.pole_pairs * wm * c.lq_H * iq
    vq = c.rm_ohm * iq + c.pole_pairs * wm * (c.ld_H * i_d + c.flux_Wb)
    assert np.all(np.hypot(vd, vq) <= c.v_phase_max_V * (1 + 1e-9))


def _with_stop(sc, dwell_s):
    import dataclasses
    from dp_hev.mission.scenario import Stop
    # 36 km/h average: the 20 s wait leaves a driving time the car can meet
    return dataclasses.replace(sc, stops=(Stop(distance_m=500.0, dwell_s=dwell_s),), average_speed_m_per_s=10.0)


@pytest.mark.slow
def test_intermediate_stop_with_start_stop(straight, tmp_path):
    """At a stop a running engine idles through the dwell or is stopped, whichever is cheaper; with a
    prohibitive start penalty it idles (the paper's accounting, exactly), with a free start it stops."""
    paper = _solve(_with_stop(load_scenario("straight-1km"), 20.0))
    huge = _solve(_with_stop(straight.with_parameters(
        straight.parameters.replace(**{"primary_source.start_penalty_kg": 1.0})), 20.0))
    assert huge.summary["fuel_g"] == pytest.approx(paper.summary["fuel_g"], rel=1e-9)
    assert float(huge.trajectory.dwell_engine_on.sel(distance=500.0, method="nearest")) == 1.0
    sol = _solve(_with_stop(straight, 20.0))              # 20 s of idle (4.6 g) costs more than a start
    tr = sol.trajectory
    k = int(np.flatnonzero(tr.dwell_time.values > 0)[0])
    assert tr.speed.values[k] == pytest.approx(1.0)
    assert tr.dwell_engine_on.values[k] == 0.0
    assert sol.summary["fuel_g"] < paper.summary["fuel_g"] - 4.0
    assert sol.summary["engine_off_time_s"] >= 20.0
    # the fuel adds up: running stages, starts (including a restart after the stop), idled dwells
    n_starts = float(tr.engine_start.sum())
    burned = float((tr.fuel_mass_rate * tr.stage_time).sum())
    idled = float((tr.dwell_time * tr.dwell_engine_on).sum()) * 0.23e-3
    assert float(tr.fuel_mass[-1]) == pytest.approx(burned + n_starts * 0.35e-3 + idled, rel=1e-12)
    path = write_run(tmp_path / "s.zarr", sol)
    _, summ = rollout_store(path, write=False)
    assert summ["fuel_g"] == pytest.approx(sol.summary["fuel_g"], rel=1e-12)


@pytest.mark.slow
def test_acceptance_command_wltc_ft_with_the_extensions(tmp_path):
    """`dp-hev solve --cycle wltc3 --transmission ft --parameters series-hev-epower` runs the whole cycle
    (the paper's set stops at 1562 s with the voltage limit, tested in test_cycles)."""
    import json
    from tests.helpers import run_cli
    proc = run_cli("solve", "--cycle", "wltc3", "--transmission", "ft", "--parameters", "series-hev-epower",
                   "--grid", "coarse", "--out", str(tmp_path / "w.zarr"), "--json", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    s = json.loads(proc.stdout)
    assert s["duration_s"] == pytest.approx(1800.0) and s["distance_m"] > 23e3
    assert s["engine_starts"] > 0 and s["engine_off_time_s"] > 600
    assert abs(s["soc_final"] - s["soc_initial"]) <= 1e-3
