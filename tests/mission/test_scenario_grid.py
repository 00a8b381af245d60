import json

import numpy as np
import pytest

from dp_hev.errors import InputError
from dp_hev.dp.grid import load_grid
from dp_hev.mission.scenario import load_scenario

from tests.helpers import assert_one_line_error, run_cli, run_cli_in_process


@pytest.mark.slow
def test_info_reports_shipped_scenarios():
    for name, length, tr in (("straight-1km", 1000.0, "ft"), ("rural-6.8km", 6800.0, "cvt")):
        proc = run_cli("info", name, "--json")
        assert proc.returncode == 0, proc.stderr
        info = json.loads(proc.stdout)
        assert info["length_m"] == pytest.approx(length, rel=0.01)
        assert info["transmission"] == tr
        assert info["trip_time_s"] == pytest.approx(info["length_m"] / info["average_speed_m_per_s"])
        assert info["max_curvature_per_m"] <= 0.1
        for key in ("average_speed_m_per_s", "speed_limit_max_m_per_s"):
            assert key in info
    info = json.loads(run_cli("info", "rural-6.8km", "--json", "--transmission", "ft").stdout)
    assert info["transmission"] == "ft"
    assert info["speed_limit_max_m_per_s"] == pytest.approx(80 / 3.6)
    assert info["average_speed_m_per_s"] == pytest.approx(65 / 3.6)


def test_rural_route_shape():
    sc = load_scenario("rural-6.8km")
    k = np.abs(sc.route.curvature_per_m)
    assert 1 / 40 < k.max() < 0.1                 # sharp bends present, limit held
    assert (k < 1e-4).mean() > 0.3                # long straights
    assert ((k > 1 / 700) & (k < 1 / 100)).mean() > 0.1   # gentle arcs


def test_speed_limit_segments(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text('transmission = "ft"\naverage_speed_km_per_h = 40.0\n[route]\nstraight_length_m = 1000.0\n'
                 '[speed_limit]\nkm_per_h = 80.0\nsegments = [{start_m = 200.0, end_m = 400.0, km_per_h = 50.0}]\n')
    sc = load_scenario(p)
    edges = np.array([0.0, 150.0, 250.0, 450.0, 1000.0])
    np.testing.assert_allclose(sc.speed_limit.segment_min(edges) * 3.6, [80, 50, 50, 80])


def test_grids_load():
    g = {n: load_grid(n) for n in ("coarse", "default", "legacy", "fine")}
    assert g["fine"].soc_step < g["legacy"].soc_step < g["coarse"].soc_step
    # the default is banded: its global pass is coarser than the legacy grid, its finest level finer
    assert g["default"].band_levels > 0 and g["legacy"].band_levels == 0
    assert g["default"].level_grid(0).speed_step_m_per_s > g["legacy"].speed_step_m_per_s > g["default"].speed_step_m_per_s
    socs = g["default"].soc_nodes(0.5, 0.8, 0.65)
    assert socs[0] == 0.5 and socs[-1] == pytest.approx(0.8) and np.isclose(socs, 0.65).any()


SCEN = ('transmission = "ft"\naverage_speed_km_per_h = 50.0\n[route]\nstraight_length_m = 1000.0\n'
        '[speed_limit]\nkm_per_h = 80.0\n')


@pytest.mark.parametrize("old,new,fragments", [
    ('average_speed_km_per_h = 50.0', 'average_speed_km_per_h = nan', ["average_speed_km_per_h = nan"]),
    ('average_speed_km_per_h = 50.0', 'average_speed_km_per_h = 90.0',
     ["average_speed_km_per_h = 90.0", "< the highest speed limit 80 km/h"]),
    ('transmission = "ft"', 'transmission = "dct"', ["transmission = 'dct'", "'ft' or 'cvt'"]),
    ('straight_length_m', 'straigth_length_m', ["unknown key 'straigth_length_m'", "did you mean 'straight_length_m'"]),
    ('km_per_h = 80.0', 'km_per_h = -5.0', ["[speed_limit]", "km_per_h = -5.0", "[1, 300]"]),
    ('average_speed_km_per_h = 50.0', 'average_speed_km_per_h = 50.0\ntrip_time_s = 72.0',
     ["both average_speed_km_per_h and trip_time_s", "exactly one"]),
    ('average_speed_km_per_h = 50.0', '', ["neither average_speed_km_per_h nor trip_time_s", "exactly one"]),
    ('average_speed_km_per_h = 50.0', 'trip_time_s = 5.0', ["trip_time_s = 5.0", "[12.0, 3600.0] s"]),
    ('average_speed_km_per_h = 50.0', 'trip_time_s = "72"', ["trip_time_s = '72'", "allowed a number"]),
    ('average_speed_km_per_h = 50.0', 'trip_time_s = 40.0', ["trip_time_s = 40.0", "average speed 90 km/h",
                                                             "< the highest speed limit 80 km/h"]),
])
def test_bad_scenario_file(tmp_path, old, new, fragments):
    p = tmp_path / "bad.toml"
    p.write_text(SCEN.replace(old, new))
    assert_one_line_error(run_cli_in_process("info", str(p)), str(p), *fragments)


@pytest.mark.parametrize("key,value,fragments", [
    ("soc_step", "-0.01", ["soc_step = -0.01", "[1e-05, 0.1]"]),
    ("distance_step_m", "nan", ["distance_step_m = nan"]),
    ("speed_stepp_m_per_s", "0.5", ["unknown key 'speed_stepp_m_per_s'"]),
    ("battery_current_points", "2.5", ["battery_current_points = 2.5", "an integer"]),
])
def test_bad_grid_file(tmp_path, key, value, fragments):
    text = (load_grid.__globals__["resolve_named_file"]("default", "grids")).read_text()
    lines = [l for l in text.splitlines() if not l.startswith(key.replace("stepp", "step"))]
    p = tmp_path / "g.toml"
    p.write_text("\n".join(lines + [f"{key} = {value}"]) + "\n")
    with pytest.raises(InputError) as err:
        load_grid(p)
    for f in fragments:
        assert f in str(err.value)
    out = tmp_path / "o.zarr"
    assert_one_line_error(run_cli_in_process("solve", "straight-1km", "--grid", str(p), "--out", str(out)), *fragments)
    assert not out.exists()


def test_unknown_names():
    assert_one_line_error(run_cli_in_process("info", "nowhere"), "unknown scenario 'nowhere'", "straight-1km")
    assert_one_line_error(run_cli_in_process("solve", "straight-1km", "--grid", "huge"), "unknown grid 'huge'")
    assert_one_line_error(run_cli_in_process("info", "/no/such/file.toml"), "not found")


def test_trip_time_is_the_average_speed_said_the_other_way(tmp_path):
    """``trip_time_s = T`` gives the mission ``average_speed_km_per_h = L / T`` gives (the same run key, so the same
    stored runs), and ``with_trip_time`` the same again."""
    from dp_hev.base.identity import run_key
    from dp_hev.dp.solver import SolverSettings
    by_speed = tmp_path / "speed.toml"
    by_speed.write_text(SCEN)
    by_time = tmp_path / "time.toml"
    by_time.write_text(SCEN.replace("average_speed_km_per_h = 50.0", "trip_time_s = 90.0"))
    a, b = load_scenario(by_speed), load_scenario(by_time)
    assert a.trip_time_s == pytest.approx(72.0)
    assert b.trip_time_s == pytest.approx(90.0) and b.average_speed_m_per_s * 3.6 == pytest.approx(40.0)
    c = a.with_trip_time(90.0)
    assert c.average_speed_m_per_s == pytest.approx(b.average_speed_m_per_s, rel=1e-12)
    grid = load_grid("coarse")
    assert (run_key(c, grid, SolverSettings()) != run_key(a, grid, SolverSettings()))
    with pytest.raises(InputError, match="trip_time_s"):
        a.with_trip_time(0.0)


def test_a_widened_grid_doubles_its_windows_within_their_ranges():
    from dp_hev.dp.grid import load_grid
    g = load_grid("default")
    w = g.widened()
    assert w.name == "default-wide" and w.band_half_width_steps == 2 * g.band_half_width_steps
    assert w.band_max_widenings == min(2 * g.band_max_widenings, 10) and w.speed_step_m_per_s == g.speed_step_m_per_s
    assert w.widened().widened().widened().band_max_widenings == 10      # clipped to its range, never refused
