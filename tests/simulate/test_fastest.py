"""The fastest profile the kinematics allow (dp_hev.simulate.fastest): within the limits, at v_min at the ends
and stops, never faster than the viable speeds; and an upper bound the DP cannot beat, tight enough to be useful."""

import numpy as np
import pytest

from dp_hev import SolverSettings, load_grid, load_scenario, solve
from dp_hev.dp.discretisation import discretise
from dp_hev.errors import InfeasibleMissionError
from dp_hev.simulate.fastest import fastest_average_speed_km_per_h, fastest_profile
from dp_hev.simulate.stepper import viable_speeds


def _straight(tmp_path, v_ave=36.0, stops=()):
    text = ('name = "fast"\ntransmission = "ft"\n'
            f"average_speed_km_per_h = {v_ave}\n"
            "[route]\nstraight_length_m = 400.0\n[speed_limit]\nkm_per_h = 50.0\n")
    for d, w in stops:
        text += f"[[stops]]\ndistance_m = {d}\ndwell_s = {w}\n"
    p = tmp_path / f"fast-{v_ave}-{len(stops)}.toml"
    p.write_text(text)
    return load_scenario(p)


def test_the_fastest_profile_keeps_the_limits_stops_and_viable_speeds(tmp_path):
    grid = load_grid("coarse")
    sc = _straight(tmp_path, stops=[(200.0, 10.0)])
    x, v = fastest_profile(sc, grid)
    v_min = sc.parameters.mission.speed_min_m_per_s
    assert x[0] == 0.0 and x[-1] == pytest.approx(400.0)
    assert v[0] == v_min and v[-1] == pytest.approx(v_min)
    assert v.max() <= 50 / 3.6 + 1e-9 and v.max() > 0.95 * 50 / 3.6     # it reaches the limit between stops
    i = int(np.argmin(np.abs(x - 200.0)))
    assert v[i] == pytest.approx(v_min)                                   # held at the stop
    disc = discretise(sc, grid)
    assert np.all(v <= viable_speeds(disc, v_min, disc.stop_mask) + 1e-9)
    # the dwell is in the average: the same road without its wait is faster by exactly the dwell's time
    fast = fastest_average_speed_km_per_h(sc, grid)
    ds = np.diff(x)
    drive = float(np.sum(2 * ds / (v[:-1] + v[1:])))
    assert fast == pytest.approx(400.0 / (drive + 10.0) * 3.6, rel=1e-12)
    assert fast < 50.0


@pytest.mark.slow
def test_the_dp_cannot_beat_the_fastest_profile_and_solves_just_below_it(tmp_path):
    grid = load_grid("coarse")
    fast = fastest_average_speed_km_per_h(_straight(tmp_path), grid)
    assert 35.0 < fast < 50.0
    with pytest.raises(InfeasibleMissionError, match="mission infeasible"):
        solve(_straight(tmp_path, v_ave=round(fast * 1.03, 1)), grid, SolverSettings(error_estimate=False))
    sol = solve(_straight(tmp_path, v_ave=round(fast * 0.9, 1)), grid, SolverSettings(error_estimate=False))
    assert sol.summary["trip_time_s"] == pytest.approx(sol.scenario.trip_time_s, rel=0.002)
