"""The map path solves the same problem (docs/model.md §8): the paper's d-q motor written as a loss map (sampled
from its own physics at most every 2.5 rad/s and 2 N m, in a CSV beside a parameter file that extends series-hev) gives
the d-q set's optimum within 0.1 % on the straight and the rural route, FT and CVT (the ratio a state on the straight,
free on the rural route), and on WLTC 3b; the CLI
runs a map set end to end (store, details, figure, refusals)."""

import numpy as np
import pytest

from dp_hev import load_parameters
from dp_hev.dp.cycle_solver import solve_cycle
from dp_hev.dp.grid import load_grid
from dp_hev.dp.solver import SolverSettings, solve
from dp_hev.mission.drive_cycle import load_cycle
from dp_hev.mission.scenario import load_scenario
from dp_hev.model.map_tables import write_map_csv
from dp_hev.model.traction_maps import traction_map_from_dq

from tests.helpers import assert_one_line_error, run_cli

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def map_set_file(tmp_path_factory):
    d = tmp_path_factory.mktemp("motor-map")
    write_map_csv(traction_map_from_dq(load_parameters("series-hev"), 2.5, 2.0), d / "dq-motor.csv")
    (d / "dq-as-map.toml").write_text('extends = "series-hev"\n[motor]\nmodel = "map"\n'
                                      '[motor.map]\nfile = "dq-motor.csv"\n')
    return d / "dq-as-map.toml"


#: (scenario, transmission, ratio mode): the coarse grid; the ratio as a DP state on the straight, free per stage on
#: the rural route (its state solve, two of them here, took 40 s of the suite for no path the straight's does not take)
CASES = [("straight-1km", "ft", None), ("straight-1km", "cvt", "state"), ("rural-6.8km", "ft", None),
         ("rural-6.8km", "cvt", "free")]


@pytest.mark.parametrize("name, transmission, ratio_mode", CASES,
                         ids=[f"{n}-{t}{'' if m in (None, 'state') else '-' + m}" for n, t, m in CASES])
def test_the_dq_motor_as_a_map_solves_to_the_dq_optimum(map_set_file, name, transmission, ratio_mode):
    grid = load_grid("coarse")
    # the same problem twice: the estimate is not compared
    settings = SolverSettings(error_estimate=False, **({} if ratio_mode is None else {"ratio_mode": ratio_mode}))
    fuel = {}
    for params in (load_parameters("series-hev"), load_parameters(map_set_file)):
        sc = load_scenario(name, transmission=transmission, parameters=params)
        sol = solve(sc, grid, settings)
        fuel[params.motor.model] = sol.summary["fuel_g"]
        if params.motor.model == "map":
            t = sol.trajectory
            assert np.all(np.isnan(t.motor_current.values))                  # a map has no current
            assert np.nanmax(t.motor_torque.values) > 50 and np.nanmin(t.motor_torque.values) < -20
    assert fuel["map"] == pytest.approx(fuel["dq"], rel=1e-3)


def test_the_dq_motor_as_a_map_follows_wltc3b_at_the_dq_fuel(map_set_file):
    cycle, grid = load_cycle("wltc3b"), load_grid("coarse")
    a = solve_cycle(cycle, load_parameters("series-hev"), "cvt", grid, error_estimate=False)
    b = solve_cycle(cycle, load_parameters(map_set_file), "cvt", grid, error_estimate=False)
    assert b.summary["fuel_g"] == pytest.approx(a.summary["fuel_g"], rel=1e-3)


def test_a_map_set_runs_through_the_cli(map_set_file, tmp_path):
    """solve (store records the map), vehicle show (the motor figure from the map), compare's one-line refusal, and
    an over-demanding mission whose diagnosis names the map and the operating point."""
    from tests.model.test_fuel_maps_solve import _scenario
    scenario = _scenario(tmp_path, str(map_set_file))
    out = tmp_path / "m.zarr"
    proc = run_cli("solve", str(scenario), "--grid", "coarse", "--out", str(out), "--json", "--quiet")
    assert proc.returncode == 0, proc.stderr
    from dp_hev import open_run
    rec = open_run(out).attrs["parameters"]["motor"]
    assert rec["model"] == "map" and len(rec["map"]["loss_W"]) == len(rec["map"]["speed_rad_per_s"])
    proc = run_cli("vehicle", "show", str(map_set_file), "--png", str(tmp_path / "figs"), "--run", str(out))
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "figs" / "motor-map.png").stat().st_size > 10_000
    # the text form: the map's section with its arrays shortened (204 x 255 losses are for --json)
    assert "[motor.map]" in proc.stdout and "204 x 255 values (all of them: --json)" in proc.stdout
    assert len(proc.stdout) < 20_000
    proc = run_cli("compare", str(scenario), "--grid", "coarse", "--out", str(tmp_path / "c.zarr"))
    assert_one_line_error(proc, "the continuous optimum models the d-q motor only")
    # a motor map whose speeds end below what v_min asks for: the diagnosis names the map and the point
    short = tmp_path / "short.toml"
    short.write_text('extends = "series-hev"\n[motor]\nmodel = "map"\n[motor.map]\nspeed_rad_per_s = [0.0, 5.0, 10.0]\n'
                     'torque_N_m = [-200.0, 0.0, 200.0]\ntorque_max_N_m = [200.0, 200.0, 200.0]\n'
                     'efficiency = [[0.9, 0.9, 0.9], [0.9, 0.9, 0.9], [0.9, 0.9, 0.9]]\n')
    proc = run_cli("solve", str(_scenario(tmp_path, str(short))), "--grid", "coarse", "--out", str(tmp_path / "w.zarr"))
    # (on a busy machine the solve's heartbeat lines may come before the error: the helper leaves them out)
    assert_one_line_error(proc, "binding constraint: motor map speed range",
                          "the motor map [motor.map] covers speeds 0-10 rad/s, the stage needs")
    assert not (tmp_path / "w.zarr").exists()


def test_a_sweep_varies_the_motor_maps_loss(map_set_file, tmp_path):
    """``--set motor.map.loss_scale=...``: a map's scale is a sweep axis like any key (the sweep's key check knows
    the map's keys, ``replace`` sets them); more loss, more fuel. In process: the sweep machinery itself is tested in
    tests/studies/test_sweep.py."""
    from dp_hev.studies.sweep import parse_set
    from tests.model.test_fuel_maps_solve import _scenario
    axis = parse_set("motor.map.loss_scale=0.5,1.5")
    assert axis.key == "motor.map.loss_scale" and axis.values == (0.5, 1.5)
    sc = load_scenario(_scenario(tmp_path, str(map_set_file)))
    fuel = [solve(sc.with_parameters(sc.parameters.replace(**{axis.key: v})), load_grid("coarse"),
                  SolverSettings(error_estimate=False)).summary["fuel_g"] for v in axis.values]
    assert fuel[1] > fuel[0] * 1.01


def test_resimulating_past_a_derated_maps_envelope_reports_the_torque_over_it(map_set_file, tmp_path):
    """A d-q optimum re-simulated on a map derated to 40 N m: every stage beyond the envelope is measured
    (``motor_torque``, N m over it, with its distance), none silently clipped; the d-q keys are not reported."""
    from dp_hev.dp.discretisation import discretise
    from dp_hev.simulate.resimulate import resimulate
    from tests.model.test_fuel_maps_solve import _scenario
    sc = load_scenario(_scenario(tmp_path, "series-hev"))
    grid = load_grid("coarse")
    t = solve(sc, grid, SolverSettings(error_estimate=False)).trajectory
    weak = tmp_path / "weak.toml"
    tmax = [min(x, 40.0) for x in load_parameters(map_set_file).motor.map.torque_max_N_m]
    weak.write_text(f'extends = "{map_set_file}"\n[motor.map]\ntorque_max_N_m = {tmax}\n')
    sw = sc.with_parameters(load_parameters(weak))
    _, _, viol = resimulate(sw, discretise(sw, grid), t.speed.values, t.ratio.values, t.battery_current.values)
    assert "motor_current" not in viol and not viol["motor_torque"]["ok"]
    need = np.nanmax(t.motor_torque.values)
    assert viol["motor_torque"]["max"] == pytest.approx(need - 40.0, rel=0.05) and viol["motor_torque"]["at_m"] >= 0
    assert viol["motor_speed"]["ok"]
