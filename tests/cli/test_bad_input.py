"""A table of bad inputs: each ends with exit status 2, one line naming the problem, and no traceback;
nothing already written is lost.

The table runs the CLI's ``main`` in-process (:func:`tests.helpers.run_cli_in_process`: the same code
path, without ~60 interpreter start-ups); the store tests and the closed pipe below run the real process."""
import json
from pathlib import Path

import pytest
import zarr

from dp_hev.model.parameters import PARAMS_DIR
from dp_hev.base.resources import resolve_named_file

from tests.helpers import assert_one_line_error, run_cli, run_cli_in_process

PARAMS = (PARAMS_DIR / "series-hev.toml").read_text()
GRID = resolve_named_file("coarse", "grids").read_text()
SCEN = ('name = "s"\ntransmission = "ft"\naverage_speed_km_per_h = 50.0\n[route]\nstraight_length_m = 1000.0\n'
        '[speed_limit]\nkm_per_h = 80.0\n')
GEO = ('name = "g"\ntransmission = "ft"\naverage_speed_km_per_h = 30.0\n[route]\nfile = "road{ext}"\n'
       '[speed_limit]\nkm_per_h = 80.0\n')


def scen(tmp, text):
    p = tmp / "scenario.toml"
    p.write_text(text)
    return str(p)


def scen_with_route(tmp, ext, content, extra=""):
    (tmp / f"road{ext}").write_text(content)
    return scen(tmp, GEO.format(ext=ext) + extra)


def params(tmp, old, new):
    assert old in PARAMS
    (tmp / "p.toml").write_text(PARAMS.replace(old, new, 1))
    return scen(tmp, f'parameters = "{tmp / "p.toml"}"\n' + SCEN.replace('name = "s"\n', ""))


def route_declared(tmp, declared_m):
    """A 300 m CSV route declared as ``declared_m`` long."""
    (tmp / "road.csv").write_text(CSV3)
    return scen(tmp, GEO.format(ext=".csv").replace("[speed_limit]", f"declared_length_m = {declared_m}\n[speed_limit]"))


def grid_big(tmp):
    """A grid whose value functions alone need ~170 GB."""
    text = GRID.replace("speed_step_m_per_s = 1.0", "speed_step_m_per_s = 0.01").replace(
        "soc_step = 0.0025", "soc_step = 0.00001")
    (tmp / "big.toml").write_text(text)
    return str(tmp / "big.toml")


def grid(tmp, old, new):
    assert old in GRID
    (tmp / "g.toml").write_text(GRID.replace(old, new, 1))
    return str(tmp / "g.toml")


CSV3 = "x_m,y_m\n0,0\n100,0\n200,0\n300,0\n"
# a 1.2 km road climbing 200 m over 500 m (40 %) from 300 m on: steeper than the car can climb
STEEP = "x_m,y_m,elevation_m\n" + "".join(f"{x},0,{min(max(x - 300, 0), 500) * 0.4}\n" for x in range(0, 1201, 10))
GPX1 = ('<gpx xmlns="http://www.topografix.com/GPX/1/1"><trk><trkseg>'
        + "".join(f'<trkpt lat="46.0" lon="{11.0 + i * 1e-3}"/>' for i in range(5)) + "</trkseg></trk></gpx>")
MONACO = Path(__file__).parents[1] / "data" / "osm" / "monaco-2020.osm.pbf"


def gpx_with_route_keys(tmp, keys):
    (tmp / "road.gpx").write_text(GPX1)
    return scen(tmp, GEO.format(ext=".gpx").replace("[route]\n", "[route]\n" + keys))

CASES = {
    "scenario file missing": (lambda t: ["info", str(t / "nope.toml")], ["nope.toml", "not found"]),
    "scenario name unknown": (lambda t: ["info", "rurall"], ["unknown scenario 'rurall'", "rural-6.8km"]),
    "scenario malformed TOML": (lambda t: ["info", scen(t, "name = \n")], ["malformed TOML"]),
    "scenario unknown key": (lambda t: ["info", scen(t, SCEN.replace("average_speed", "avg_speed"))],
                             ["unknown key 'avg_speed_km_per_h'"]),
    "scenario key missing": (lambda t: ["info", scen(t, SCEN.replace('transmission = "ft"\n', ""))],
                             ["missing key 'transmission'"]),
    "average speed NaN": (lambda t: ["info", scen(t, SCEN.replace("= 50.0", "= nan"))],
                          ["average_speed_km_per_h = nan"]),
    "average speed above limit": (lambda t: ["info", scen(t, SCEN.replace("= 50.0", "= 85.0"))],
                                  ["average_speed_km_per_h = 85.0", "< the highest speed limit 80"]),
    "transmission unknown": (lambda t: ["info", scen(t, SCEN.replace('"ft"', '"dct"'))], ["'ft' or 'cvt'"]),
    "speed limit segment reversed": (lambda t: ["info", scen(t, SCEN + "segments = [{start_m = 500.0, end_m = 100.0, "
                                                                       "km_per_h = 50.0}]\n")],
                                     ["segments.end_m = 100.0", "> start_m = 500"]),
    "route file missing": (lambda t: ["info", scen(t, GEO.format(ext=".gpx"))], ["road.gpx", "route file not found"]),
    "route GPX malformed": (lambda t: ["info", scen_with_route(t, ".gpx", "<gpx><trk>")], ["malformed GPX"]),
    "route GeoJSON not a line": (lambda t: ["info", scen_with_route(t, ".geojson", json.dumps(
        {"type": "Point", "coordinates": [11.0, 46.0]}))], ["must be a LineString"]),
    "route CSV malformed numbers": (lambda t: ["info", scen_with_route(t, ".csv", "x_m,y_m\n0,a\n")],
                                    ["non-number"]),
    "route with 2 points": (lambda t: ["info", scen_with_route(t, ".csv", "x_m,y_m\n0,0\n100,0\n")],
                            ["2 distinct points", "at least 3"]),
    "route repeated points leave 2": (lambda t: ["info", scen_with_route(t, ".csv", "x_m,y_m\n0,0\n100,0\n100,0\n")],
                                      ["2 distinct points", "at least 3"]),
    "route too steep to climb": (lambda t: ["solve", scen_with_route(t, ".csv", STEEP), "--grid", "coarse", "--out",
                                            str(t / "o.zarr")],
                                 ["mission infeasible at 313 m", "road grade +27.0% over 313-333 m", "cannot be climbed", "needs", "kN",
                                  "elevation_smoothing_m"]),
    "route elevation smoothing negative": (lambda t: ["info", scen(t, GEO.format(ext=".gpx").replace(
        "[route]\n", "[route]\nelevation_smoothing_m = -5.0\n"))], ["elevation_smoothing_m = -5.0", "[0, 1000]"]),
    "route track negative": (lambda t: ["info", scen(t, GEO.format(ext=".gpx").replace("[route]\n", "[route]\ntrack = -3\n"))],
                             ["track = -3", "an integer >= 0"]),
    "route track out of range": (lambda t: ["info", gpx_with_route_keys(t, "track = 4\n")],
                                 ["track = 4: the file holds 1 tracks; allowed 0 to 0"]),
    "stop beyond the route": (lambda t: ["info", scen(t, SCEN + "[[stops]]\ndistance_m = 5000.0\n")],
                              ["stops[0].distance_m = 5000.0", "allowed in (0,"]),
    "stop negative dwell": (lambda t: ["info", scen(t, SCEN + "[[stops]]\ndistance_m = 100.0\ndwell_s = -2.0\n")],
                            ["[[stops]][0]", "dwell_s = -2.0"]),
    "route OSM point off the map": (lambda t: ["route", str(MONACO), "--from", "43.0,7.0", "--to", "43.7499,7.4387",
                                               "--out", str(t / "r.toml")],
                                    ["--from 43.000000,7.000000: no driveable road within 200 m"]),
    "route OSM bad coordinate": (lambda t: ["route", str(MONACO), "--from", "43.73;7.41", "--to", "43.7499,7.4387",
                                            "--out", str(t / "r.toml")], ["--from '43.73;7.41': expected LAT,LON"]),
    "route OSM missing extract": (lambda t: ["route", str(t / "none.osm.pbf"), "--from", "43.73,7.41", "--to",
                                             "43.7499,7.4387", "--out", str(t / "r.toml")], ["extract not found"]),
    "route OSM output not TOML": (lambda t: ["route", str(MONACO), "--from", "43.7300,7.4155", "--to", "43.7499,7.4387",
                                             "--out", str(t / "r.json")], ["expected a scenario file name ending in .toml"]),
    "route length far from declared": (lambda t: ["info", route_declared(t, 1000.0)],
                                       ["declared_length_m = 1000", "measures 300.0 m", "within 1 %"]),
    "parameters negative mass": (lambda t: ["info", params(t, "mass_kg = 1500.0", "mass_kg = -1500.0")],
                                 ["[vehicle]", "mass_kg = -1500.0", "> 0"]),
    "parameters SoC bounds reversed": (lambda t: ["info", params(t, "soc_min = 0.5", "soc_min = 0.85")],
                                       ["soc_max = 0.8", "> soc_min = 0.85"]),
    "parameters unknown key": (lambda t: ["info", params(t, "capacity_C", "capacity_Ah")],
                               ["unknown key 'capacity_Ah'", "did you mean 'capacity_C'"]),
    "parameters NaN": (lambda t: ["info", params(t, "rolling_resistance_N = 70.0", "rolling_resistance_N = nan")],
                       ["rolling_resistance_N = nan"]),
    "parameters SoC(0) outside window": (lambda t: ["info", params(t, "soc_initial = 0.65", "soc_initial = 0.9")],
                                         ["soc_initial = 0.9", "[battery.soc_min, battery.soc_max]"]),
    "parameters start penalty negative": (lambda t: ["info", params(
        t, "fuel_density_kg_per_L = 0.75", "fuel_density_kg_per_L = 0.75\nstart_stop = true\nstart_penalty_kg = -1e-3")],
        ["start_penalty_kg = -0.001", "[0, 10]"]),
    "parameters start_stop not a bool": (lambda t: ["info", params(
        t, "fuel_density_kg_per_L = 0.75", "fuel_density_kg_per_L = 0.75\nstart_stop = 1")], ["start_stop"]),
    "parameters field weakening with Ld != Lq": (lambda t: ["info", params(
        t, "inductance_d_H = 0.5e-3", "inductance_d_H = 0.3e-3\nfield_weakening = true")],
        ["inductance_d_H", "field_weakening"]),
    "parameter set name unknown": (lambda t: ["solve", "straight-1km", "--parameters", "series-hev-epowr",
                                              "--out", str(t / "o.zarr")], ["series-hev-epowr", "series-hev-epower"]),
    "continuous optimum with the extensions": (lambda t: ["compare", scen(t, 'parameters = "series-hev-epower"\n' + SCEN),
                                                          "--grid", "coarse", "--out", str(t / "o.zarr")],
                                               ["continuous optimum", "field_weakening"]),
    "grid negative step": (lambda t: ["solve", "straight-1km", "--grid", grid(t, "soc_step = 0.0025", "soc_step = -1.0"),
                                      "--out", str(t / "o.zarr")], ["soc_step = -1.0"]),
    "grid unknown key": (lambda t: ["solve", "straight-1km", "--grid", grid(t, "\nspeed_step_m_per_s", "\nspeed_stp_m_per_s"),
                                    "--out", str(t / "o.zarr")], ["unknown key 'speed_stp_m_per_s'"]),
    "grid SoC step off the window": (lambda t: ["solve", "straight-1km", "--grid",
                                                grid(t, "soc_step = 0.0025", "soc_step = 0.0007"),
                                                "--out", str(t / "o.zarr")], ["soc_step = 0.0007", "divisor"]),
    "grid name unknown": (lambda t: ["solve", "straight-1km", "--grid", "medium"], ["unknown grid 'medium'"]),
    "grid band_levels out of range": (lambda t: ["solve", "straight-1km", "--grid",
                                                 grid(t, "ratio_step = 1.0", "ratio_step = 1.0\nband_levels = 11"),
                                                 "--out", str(t / "o.zarr")], ["band_levels = 11", "[0, 10]"]),
    "grid global pass step out of range": (lambda t: ["solve", "straight-1km", "--grid",
                                                      grid(t, "ratio_step = 1.0", "ratio_step = 1.0\nband_levels = 3"),
                                                      "--out", str(t / "o.zarr")],
                                           ["speed_step_m_per_s x 2**band_levels (8) = 8.0", "[0.001, 5]"]),
    "grid needs more memory than available": (lambda t: ["solve", "rural-6.8km", "--grid", grid_big(t),
                                                         "--out", str(t / "o.zarr")], ["GiB", "coarser grid"]),
    "CLI bad choice": (lambda t: ["solve", "straight-1km", "--transmission", "manual"], ["invalid choice: 'manual'"]),
    "CLI unknown command": (lambda t: ["optimise"], ["invalid choice: 'optimise'"]),
    "ratio mode without a CVT": (lambda t: ["solve", "straight-1km", "--ratio-mode", "free"], ["needs a CVT"]),
    "fixed ratio mode for a CVT": (lambda t: ["solve", "rural-6.8km", "--ratio-mode", "fixed"],
                                   ["'fixed' is the FT"]),
    "output parent missing": (lambda t: ["solve", "straight-1km", "--out", str(t / "no" / "o.zarr")],
                              ["parent directory", "does not exist"]),
    "rollout of a missing store": (lambda t: ["rollout", str(t / "none.zarr")], ["store not found"]),
    "rollout of a non-store": (lambda t: [(t / "plain").mkdir() or "rollout", str(t / "plain")], ["not a"]),
    "infeasible: speed limit below v_min": (lambda t: ["solve", scen(t, SCEN.replace("= 50.0", "= 30.0") +
                                                                     "segments = [{start_m = 600.0, end_m = 640.0, "
                                                                     "km_per_h = 2.0}]\n"), "--grid", "coarse",
                                                       "--out", str(t / "o.zarr")],
                                            ["no feasible transition remains at distance 600 m", "speed limit"]),
    "infeasible: average speed too high": (lambda t: ["solve", scen(t, SCEN.replace("= 50.0", "= 79.0").replace(
        "1000.0", "400.0")), "--grid", "coarse", "--out", str(t / "o.zarr")],
                                           ["average speed 79.0 km/h", "fastest feasible profile"]),
    "reproduce: grid unknown": (lambda t: ["reproduce", "--grid", "medium", "--out", str(t / "r")],
                                ["unknown grid 'medium'"]),
    "reproduce: output is a file": (lambda t: [(t / "r").write_text("x") and "reproduce", "--grid", "coarse",
                                               "--out", str(t / "r")], ["is not a directory"]),
    "reproduce: output parent missing": (lambda t: ["reproduce", "--out", str(t / "no" / "r")],
                                         ["parent directory", "does not exist"]),
    "compare: formulation unknown": (lambda t: ["compare", "straight-1km", "--formulation", "smooth"],
                                     ["invalid choice: 'smooth'"]),
    "compare: output parent missing": (lambda t: ["compare", "straight-1km", "--out", str(t / "no" / "o.zarr")],
                                       ["parent directory", "does not exist"]),
    "compare: reference meshes out of range": (lambda t: ["compare", "straight-1km", "--max-meshes", "9"],
                                               ["--max-meshes 9", "allowed 1-6"]),
    "compare: reference tolerance out of range": (lambda t: ["compare", "straight-1km", "--mesh-rtol", "0.5"],
                                                  ["--mesh-rtol 0.5", "allowed in [1e-06, 0.1]"]),
    "grid: curve speed step out of range": (lambda t: ["solve", "straight-1km", "--grid",
                                                       grid(t, "curve_speed_step_m_per_s = 2.0",
                                                            "curve_speed_step_m_per_s = 50.0"),
                                                       "--out", str(t / "o.zarr")],
                                            ["curve_speed_step_m_per_s", "50.0", "allowed in [0.01, 10]"]),
    "grid: first stage longer than the cruise stage": (lambda t: ["solve", "straight-1km", "--grid",
                                                                  grid(t, "min_distance_step_m = 1.25",
                                                                       "min_distance_step_m = 30.0"),
                                                                  "--out", str(t / "o.zarr")],
                                                       ["min_distance_step_m", "30.0", "allowed in [0.01, 20]"]),
    "convergence: factors not numbers": (lambda t: ["convergence", "straight-1km", "--factors", "1,two"],
                                         ["--factors '1,two'", "comma-separated numbers"]),
    "convergence: factor out of range": (lambda t: ["convergence", "straight-1km", "--factors", "0.01"],
                                         ["--factors '0.01'", "[0.1, 16]"]),
    "bench: --quick with --full": (lambda t: ["bench", "--quick", "--full"], ["--full", "not allowed with", "--quick"]),
}


@pytest.mark.parametrize("name", list(CASES))
def test_bad_input(tmp_path, name):
    build, fragments = CASES[name]
    args = build(tmp_path)
    proc = run_cli_in_process(*args, cwd=tmp_path)
    assert_one_line_error(proc, *fragments)
    assert not (tmp_path / "o.zarr").exists()


def test_table_is_large_enough():
    assert len(CASES) >= 25


@pytest.fixture(scope="module")
def good_store(tmp_path_factory):
    out = tmp_path_factory.mktemp("good") / "run.zarr"
    proc = run_cli("solve", "straight-1km", "--grid", "coarse", "--out", str(out), "--quiet")
    assert proc.returncode == 0, proc.stderr
    return out


@pytest.mark.slow
def test_store_exists(good_store):
    assert_one_line_error(run_cli("solve", "straight-1km", "--grid", "coarse", "--out", str(good_store)),
                          "already exists", "--overwrite")


@pytest.mark.slow
def test_failed_overwrite_keeps_the_old_store(good_store, tmp_path):
    before = (good_store / "zarr.json").read_bytes()
    bad = scen(tmp_path, SCEN.replace("= 50.0", "= 30.0") + "segments = [{start_m = 600.0, end_m = 640.0, "
                                                            "km_per_h = 2.0}]\n")
    assert_one_line_error(run_cli("solve", bad, "--grid", "coarse", "--out", str(good_store), "--overwrite"),
                          "600 m")
    assert (good_store / "zarr.json").read_bytes() == before
    assert run_cli("rollout", str(good_store)).returncode == 0


@pytest.mark.slow
def test_incomplete_and_incompatible_stores(good_store, tmp_path):
    import shutil
    for attr, value, fragment in (("complete", False, "incomplete"), ("format_version", 99, "incompatible"),
                                  ("format", "other", "not a dp_hev run store")):
        copy = tmp_path / f"{attr}.zarr"
        shutil.copytree(good_store, copy)
        zarr.open_group(copy, mode="r+").attrs[attr] = value
        assert_one_line_error(run_cli("rollout", str(copy)), fragment)


def test_closed_pipe_is_not_a_traceback():
    """`dp-hev info ... | head`: the reader goes away before the output is written."""
    import subprocess
    import sys
    with subprocess.Popen([sys.executable, "-m", "dp_hev", "info", "straight-1km"], stdout=subprocess.PIPE,
                          stderr=subprocess.PIPE) as p:
        p.stdout.close()
        err = p.stderr.read().decode()
        p.wait(timeout=120)
    assert "Traceback" not in err and "BrokenPipe" not in err, err
    assert p.returncode == 1
