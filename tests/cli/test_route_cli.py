"""`dp-hev route` end to end: a scenario from the Monaco extract that info, solve (FT, CVT) and compare accept."""

import json
from pathlib import Path

import numpy as np
import pytest

from dp_hev.mission.scenario import load_scenario
from dp_hev.runs.store import open_trajectory

from tests.helpers import assert_one_line_error, run_cli

MONACO = Path(__file__).parents[1] / "data" / "osm" / "monaco-2020.osm.pbf"
WAYPOINTS = ["--from", "43.7300,7.4155", "--via", "43.7353,7.4215", "--via", "43.7383,7.4265", "--to", "43.7499,7.4387"]


@pytest.fixture(scope="module")
def routed(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("route")
    proc = run_cli("route", str(MONACO), *WAYPOINTS, "--out", str(tmp / "monaco.toml"), "--json")
    assert proc.returncode == 0, proc.stderr
    return tmp, json.loads(proc.stdout)


@pytest.mark.slow
def test_route_writes_a_scenario_with_map_limits(routed):
    tmp, facts = routed
    assert Path(facts["scenario"]).exists() and Path(facts["route_file"]).exists()
    assert set(facts["speed_limit_shares"]) == {"30", "50", "70"}
    sc = load_scenario(facts["scenario"])
    limits = sc.speed_limit.at(sc.route.s_m) * 3.6
    assert set(np.round(limits)) == {30.0, 50.0, 70.0}              # piecewise, from the map
    assert len(np.flatnonzero(np.diff(limits))) >= 4
    assert all(src.startswith("maxspeed=") for src in sc.speed_limit.sources)
    info = run_cli("info", facts["scenario"], "--json")
    assert info.returncode == 0, info.stderr
    assert json.loads(info.stdout)["speed_limit_segments"] == len(sc.speed_limit.starts_m)


# FT only: the CVT solve of a road built by `dp-hev route` is the standard suite's monaco-cvt baseline (the shipped
# monaco-3.8km scenario, solved on the coarse grid and checked by the score tests and notebook 06)
@pytest.mark.parametrize("transmission", ["ft"])
@pytest.mark.slow
def test_solve_accepts_the_routed_scenario(routed, transmission):
    tmp, facts = routed
    out = tmp / f"m_{transmission}.zarr"
    proc = run_cli("solve", facts["scenario"], "--grid", "coarse", "--transmission", transmission, "--out", str(out),
                   "--json", "--quiet")
    assert proc.returncode == 0, proc.stderr
    s = json.loads(proc.stdout)
    assert s["transmission"] == transmission and np.isfinite(s["fuel_error_estimate_g"])
    t = open_trajectory(out)
    assert np.all(t.speed.values[:-1] <= np.repeat(t.speed_limit.values, 1) + 1e-9)


@pytest.mark.slow
def test_compare_accepts_the_routed_scenario(tmp_path):
    # the route's first 2 km (to its second waypoint: CI time), and one mesh of the reference, which is reported as
    # not converged
    proc = run_cli("route", str(MONACO), *WAYPOINTS[:4], "--to", WAYPOINTS[5], "--out", str(tmp_path / "short.toml"),
                   "--json")
    assert proc.returncode == 0, proc.stderr
    assert 1500 < json.loads(proc.stdout)["length_m"] < 2500
    proc = run_cli("compare", str(tmp_path / "short.toml"), "--grid", "coarse", "--transmission", "ft", "--out",
                   str(tmp_path / "cmp.zarr"), "--max-meshes", "1", "--json", "--quiet")
    assert proc.returncode == 0, proc.stderr
    res = json.loads(proc.stdout)
    cont = res["continuous"]["relaxed"]["summary"]
    assert cont["ipopt_status"] == "Solve_Succeeded" and cont["all_constraints_ok"]
    assert len(res["reference"]["meshes"]) == 1 and res["reference"]["converged"] is False
    # the DP's bracket holds the continuous optimum on its own mesh, at the target trip time
    dp = res["dp"]["summary"]
    assert res["gap"]["lower_estimate_below_reference"] is True
    assert dp["fuel_at_target_trip_time_g"] >= cont["fuel_g"] * (1 - 1e-4)


@pytest.mark.slow
def test_signals_as_stops_end_to_end(tmp_path):
    proc = run_cli("route", str(MONACO), *WAYPOINTS, "--out", str(tmp_path / "m.toml"), "--stops", "signals",
                   "--signal-dwell", "15", "--transmission", "ft")
    assert proc.returncode == 0, proc.stderr
    sc = load_scenario(tmp_path / "m.toml")
    assert len(sc.stops) >= 1
    proc = run_cli("solve", str(tmp_path / "m.toml"), "--grid", "coarse", "--out", str(tmp_path / "s.zarr"), "--json",
                   "--quiet")
    assert proc.returncode == 0, proc.stderr
    t = open_trajectory(tmp_path / "s.zarr")
    for st in sc.stops:
        i = int(np.argmin(np.abs(t.distance.values - st.distance_m)))
        assert t.speed.values[i] == pytest.approx(sc.parameters.mission.speed_min_m_per_s)
        assert float(t.dwell_time[i]) == pytest.approx(15.0)


@pytest.mark.slow
def test_the_written_average_speed_is_one_the_route_allows(tmp_path):
    """With a minute's wait at every signal the default (75 % of the harmonic-mean limit) is more than the route
    allows: it is lowered to 90 % of the fastest average its limits, bends and stops allow, with a warning; a
    given --average-speed above that fastest is a one-line error and nothing is written."""
    args = ("route", str(MONACO), *WAYPOINTS, "--stops", "signals", "--signal-dwell", "60", "--transmission", "ft")
    proc = run_cli(*args, "--out", str(tmp_path / "m.toml"), "--json")
    assert proc.returncode == 0, proc.stderr
    facts = json.loads(proc.stdout)
    fastest, v = facts["fastest_average_speed_km_per_h"], facts["average_speed_km_per_h"]
    assert "dp-hev: warning: the default average speed" in proc.stderr and f"writing {v:g} km/h" in proc.stderr
    assert v <= 0.9 * fastest and v >= 0.9 * fastest - 1
    assert load_scenario(facts["scenario"]).average_speed_m_per_s * 3.6 == pytest.approx(v)
    # without stops the same default stands, well below the fastest
    plain = json.loads(run_cli("route", str(MONACO), *WAYPOINTS, "--out", str(tmp_path / "p.toml"), "--json").stdout)
    assert plain["average_speed_km_per_h"] < 0.9 * plain["fastest_average_speed_km_per_h"]
    assert plain["fastest_average_speed_km_per_h"] > fastest
    over = run_cli(*args, "--average-speed", f"{fastest + 0.5:.1f}", "--out", str(tmp_path / "x.toml"))
    assert_one_line_error(over, f"--average-speed {fastest + 0.5:.1f}", "above the fastest this route allows",
                          f"allowed [1, {fastest:.1f}) km/h")
    assert not (tmp_path / "x.toml").exists() and not (tmp_path / "x.geojson").exists()
