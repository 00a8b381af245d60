"""Intermediate stops: v_min at every stop, the dwell in the trip time, in solve, store, compare, evaluate, sweep."""

import numpy as np
import pytest

import dp_hev
from dp_hev import load_grid, solve
from dp_hev.errors import InputError
from dp_hev.mission.scenario import load_scenario

STOPS = [(300.0, 8.0), (640.0, 0.0)]


def _scenario(tmp_path, stops=STOPS, v_ave=36.0, extra=""):
    text = ('name = "stops"\ntransmission = "ft"\n'
            f"average_speed_km_per_h = {v_ave}\n{extra}"
            "[route]\nstraight_length_m = 1000.0\n[speed_limit]\nkm_per_h = 70.0\n")
    for d, w in stops:
        text += f"[[stops]]\ndistance_m = {d}\ndwell_s = {w}\n"
    p = tmp_path / "stops.toml"
    p.write_text(text)
    return p


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("stops")
    sc = load_scenario(_scenario(tmp))
    return sc, solve(sc, load_grid("coarse")), tmp


def test_stops_reached_waited_and_trip_time_met(solved):
    sc, sol, _ = solved
    t = sol.trajectory
    v_min = sc.parameters.mission.speed_min_m_per_s
    for d, w in STOPS:
        i = int(np.argmin(np.abs(t.distance.values - d)))
        assert t.speed.values[i] == pytest.approx(v_min)
        assert float(t.dwell_time[i]) == w
        # arrival and departure: the next node's time includes the dwell
        assert t.time.values[i + 1] - t.time.values[i] > w
    # the trip time (driving + dwell) meets the target; driving alone meets T - dwell
    assert sol.summary["trip_time_s"] == pytest.approx(sc.trip_time_s, rel=2e-3)
    assert float(t.stage_time.sum()) == pytest.approx(sc.driving_time_s, rel=2e-3)
    assert sc.dwell_time_s == 8.0
    # waiting costs the idle fuel: the stages' fuel plus qf0 * dwell is the total
    qf0 = sc.parameters.primary_source.idle_fuel_rate_kg_per_s
    stage_fuel = float((t.fuel_mass_rate * t.stage_time).sum())
    assert float(t.fuel_mass[-1]) == pytest.approx(stage_fuel + qf0 * 8.0, rel=1e-9)


def test_a_stop_costs_fuel(solved, tmp_path):
    sc, sol, _ = solved
    free = solve(load_scenario(_scenario(tmp_path, stops=[], v_ave=36.0)), load_grid("coarse"),
                 dp_hev.SolverSettings(error_estimate=False))
    assert sol.summary["fuel_g"] > free.summary["fuel_g"]


def test_store_rollout_reproduces_the_stops(solved):
    sc, sol, tmp = solved
    from dp_hev.runs.rollout import rollout_store
    from dp_hev.runs.store import write_run
    path = write_run(tmp / "s.zarr", sol)
    traj, summary = rollout_store(path, write=False)
    assert summary["fuel_g"] == pytest.approx(sol.summary["fuel_g"], rel=1e-12)
    np.testing.assert_array_equal(traj.dwell_time.values, sol.trajectory.dwell_time.values)


def test_evaluate_flags_a_missed_stop(solved):
    sc, sol, _ = solved
    ev = dp_hev.evaluate(sc, sol.trajectory, "coarse")
    assert ev.violations["stops"]["ok"] and ev.summary["fuel_g"] == pytest.approx(sol.summary["fuel_g"], rel=1e-9)
    t = sol.trajectory.copy()
    t["speed"] = t.speed.where(np.abs(t.distance - 300.0) > 1.0, 6.0)
    ev = dp_hev.evaluate(sc, t, "coarse")
    assert not ev.violations["stops"]["ok"] and ev.violations["stops"]["at_m"] == pytest.approx(300.0)


def test_continuous_optimum_stops_too(solved):
    sc, sol, _ = solved
    from dp_hev.continuous.nlp import solve_continuous
    cs = solve_continuous(sc, sol.disc, sol.trajectory, trip_time_s=sol.summary["trip_time_s"])
    v = cs.trajectory.speed.values
    assert v[sol.disc.stop_edges] == pytest.approx(sc.parameters.mission.speed_min_m_per_s, abs=1e-6)
    assert cs.summary["trip_time_s"] == pytest.approx(sol.summary["trip_time_s"], rel=1e-6)
    # the DP is an upper bound of the continuous optimum of the same problem (within its error estimate)
    assert cs.summary["fuel_g"] <= sol.summary["fuel_g"] + 1e-6
    assert sol.summary["fuel_g"] - cs.summary["fuel_g"] <= sol.summary["fuel_error_estimate_g"]


@pytest.mark.slow
def test_sweep_over_average_speed_with_stops(tmp_path):
    from dp_hev.studies.sweep import parse_set, run_sweep
    ds = run_sweep(str(_scenario(tmp_path)), [parse_set("average_speed_km_per_h=30,36")], load_grid("coarse"),
                   str(tmp_path / "sw.zarr"), workers=1, progress=False)
    assert int((ds.status == 0).sum()) == 2
    assert np.all(np.isfinite(ds.fuel_error_estimate_g.values))


@pytest.mark.parametrize("stops,extra,fragment", [
    ([(1000.0, 0.0)], "", "stops[0].distance_m = 1000.0: allowed in (0, 1000.0) m"),
    ([(500.0, -1.0)], "", "dwell_s = -1.0"),
    ([(5.0, 0.0)], "", "stop at 5.0 m is within half a stage (10 m) of the route's start"),
    ([(500.0, 60.0)], "", "of driving after the 60 s of dwell at stops (now 0.0 s"),
    ([], 'stops = "lights"\n', "stops = 'lights': allowed \"signals\""),
    ([], 'stops = "signals"\n', "needs a route file written by `dp-hev route`"),
    ([], "signal_dwell_s = 5.0\n", "signal_dwell_s applies to stops = \"signals\" only"),
])
def test_bad_stops(tmp_path, stops, extra, fragment):
    with pytest.raises(InputError) as err:
        sc = load_scenario(_scenario(tmp_path, stops=stops, v_ave=60.0 if "dwell at stops" in fragment else 36.0,
                                     extra=extra))
        solve(sc, load_grid("coarse"))
    assert fragment in str(err.value)
