"""Real-world GPS tracks: noisy receiver elevation, repeated fixes, several tracks and segments."""

import numpy as np
import pytest

from dp_hev.errors import InputError
from dp_hev.mission.route import (ELEVATION_SMOOTHING_M, GRADE_PLAUSIBLE, RouteWarning, build_route, load_centreline)
from dp_hev.mission.scenario import load_scenario

from .gps_track import gpx_text, noisy_points, true_grade_at

#: Stated tolerance of the smoothed grade against the known road's (the measurement behind
#: ELEVATION_SMOOTHING_M: p99 2.4 % over 5 noise draws; this test takes one draw).
GRADE_P99_TOL = 0.03
GRADE_MAX_TOL = 0.04


@pytest.fixture
def track(tmp_path):
    lat, lon, ele = noisy_points(seed=1)
    p = tmp_path / "track.gpx"
    p.write_text(gpx_text(lat, lon, ele))
    return p


def test_tracks_and_segments_joined_repeats_dropped(track):
    line = load_centreline(track)
    assert line.parts_joined == 3                 # two trkseg of the first trk and the last trk; the empty one skipped
    assert line.dropped_points == 5               # the stop's repeated fix
    lat, _, _ = noisy_points(seed=1)
    assert line.x_m.size == lat.size - 5
    assert np.all(np.hypot(np.diff(line.x_m), np.diff(line.y_m)) > 0)


def test_one_track_chosen(track):
    first = load_centreline(track, track=0)
    last = load_centreline(track, track=2)
    assert first.parts_joined == 2 and last.parts_joined == 1
    with pytest.raises(InputError, match="track = 1 holds no track points"):
        load_centreline(track, track=1)
    with pytest.raises(InputError, match="track = 5: the file holds 3 tracks; allowed 0 to 2"):
        load_centreline(track, track=5)


def test_smoothed_grade_within_tolerance_of_the_known_road(track):
    r = build_route(load_centreline(track))
    assert r.elevation_smoothing_m == ELEVATION_SMOOTHING_M
    err = np.abs(r.sin_grade / np.sqrt(1 - r.sin_grade ** 2) - true_grade_at(r))
    inner = err[(r.s_m > 200) & (r.s_m < r.length_m - 200)]     # the smoothing's end effects excluded
    assert np.percentile(inner, 99) < GRADE_P99_TOL
    assert inner.max() < GRADE_MAX_TOL
    assert not r.warnings
    # the same track with the smoothing of the old code (10 m) is far off: the noise is real
    raw = build_route(load_centreline(track), elevation_smoothing_m=10.0)
    assert np.max(np.abs(raw.sin_grade)) > 2 * GRADE_PLAUSIBLE / 2


def test_implausible_grade_warns_and_info_reports_it(track, tmp_path):
    scen = tmp_path / "gps.toml"
    scen.write_text('name = "gps"\ntransmission = "ft"\naverage_speed_km_per_h = 45.0\n'
                    f'[route]\nfile = "{track.name}"\nsmoothing_m = 15.0\nelevation_smoothing_m = 2.0\n'
                    '[speed_limit]\nkm_per_h = 70.0\n')
    with pytest.warns(RouteWarning, match=r"grade [+-]\d+\.\d% at \d+ m .* above the plausible 15%.*elevation_smoothing_m"):
        sc = load_scenario(scen)
    facts = sc.route_facts()
    assert facts["grade_max"] > GRADE_PLAUSIBLE and facts["elevation_smoothing_m"] == 2.0
    assert facts["parts_joined"] == 3 and facts["dropped_points"] == 5


def test_noisy_track_solves(track, tmp_path):
    from dp_hev import SolverSettings, load_grid, solve
    scen = tmp_path / "gps.toml"
    scen.write_text('name = "gps"\ntransmission = "ft"\naverage_speed_km_per_h = 45.0\n'
                    f'[route]\nfile = "{track.name}"\nsmoothing_m = 15.0\n[speed_limit]\nkm_per_h = 70.0\n')
    sc = load_scenario(scen)
    facts = sc.route_facts()
    assert facts["clipped_curvature_points"] == 0 and 0.03 < facts["grade_p99"] < 0.07
    assert 40 < facts["elevation_gain_m"] < 90          # the road climbs 60 m; noise adds a little
    sol = solve(sc, load_grid("coarse"), SolverSettings(error_estimate=False))      # (the estimate: not checked here)
    assert abs(sol.summary["trip_time_s"] / sc.trip_time_s - 1) < 2e-3
    # the climb is in the energy balance: the potential energy gained is m g (z_end - z_start) of the smoothed road
    p = sc.parameters
    dz = float(sc.route.elevation_m[-1] - sc.route.elevation_m[0])
    assert dz > 40
    assert float(sol.trajectory.potential_energy_change.sum()) == pytest.approx(
        p.vehicle.mass_kg * p.vehicle.gravity_m_per_s2 * dz, rel=2e-3)
