"""End-to-end DP solves: constraints, energy balance, fuel identity, store and rollout in a new process."""
import json

import numpy as np
import pytest
import xarray as xr

from dp_hev.errors import InfeasibleMissionError
from dp_hev.dp.grid import load_grid
from dp_hev.mission.scenario import load_scenario
from dp_hev.dp.solver import SolverSettings, solve
from dp_hev.runs.store import open_run, open_run_group, write_run

from tests.helpers import assert_one_line_error, run_cli, run_cli_subprocess


@pytest.fixture(scope="module")
def straight_ft():
    # the error estimate (a second solve) is tested in tests/continuous/test_error_estimate.py
    return solve(load_scenario("straight-1km"), load_grid("default"), SolverSettings(error_estimate=False))


def check_trajectory(sol, soc_tol=1e-3, time_tol=0.002):
    tr = sol.trajectory
    sc = sol.scenario
    p = sc.parameters
    T = sc.trip_time_s
    assert abs(float(tr.time[-1]) - T) <= time_tol * T
    assert abs(float(tr.soc[-1]) - float(tr.soc[0])) <= soc_tol
    vmin = p.mission.speed_min_m_per_s
    assert float(tr.speed[0]) == pytest.approx(vmin) and float(tr.speed[-1]) == pytest.approx(vmin)
    v = tr.speed.values
    # speed limit and minimum speed
    assert np.all(v >= vmin - 1e-9)
    assert np.all(np.maximum(v[:-1], v[1:]) <= tr.speed_limit.values * (1 + 1e-9))
    # acceleration diamond all along each stage (v^2 linear in distance at constant acceleration), against the route's
    # own curvature sampled 10x finer than its samples: the stage's curvature points must hold it between them too
    a = tr.acceleration.values
    s0, s1 = tr.distance.values[:-1], tr.distance.values[1:]
    route = sc.route
    t = np.linspace(0.0, 1.0, max(21, int(np.ceil(10 * np.max(s1 - s0) / np.min(np.diff(route.s_m))))))[None, :]
    u = v[:-1, None] ** 2 + (v[1:, None] ** 2 - v[:-1, None] ** 2) * t
    theta = np.abs(np.interp(s0[:, None] + (s1 - s0)[:, None] * t, route.s_m, route.curvature_per_m))
    fv = p.vehicle.mass_kg * a[:, None] + p.vehicle.rolling_resistance_N + p.vehicle.drag_coefficient_N_s2_per_m2 * u
    use = np.abs(fv / p.vehicle.mass_kg) / p.mission.accel_long_max_m_per_s2 + u * theta / p.mission.accel_lat_max_m_per_s2
    assert np.all(use <= 1 + 1e-9)
    # battery, generator, brake, motor limits
    ib = tr.battery_current.values
    assert np.all(ib >= -p.battery.charge_current_max_A - 1e-9) and np.all(ib <= p.battery.discharge_current_max_A + 1e-9)
    assert np.all(tr.soc.values >= p.battery.soc_min - 1e-9) and np.all(tr.soc.values <= p.battery.soc_max + 1e-9)
    pg = tr.generator_power.values
    assert np.all(pg >= 0) and np.all(pg <= p.primary_source.generator_power_max_W * (1 + 1e-12))
    assert np.all(tr.brake_power.values <= 0)
    assert np.all(np.abs(tr.motor_current.values) <= p.motor.current_max_A * (1 + 1e-9))
    wm, iq = tr.motor_speed.values, tr.motor_current.values
    vq = p.motor.resistance_ohm * iq + p.motor.pole_pairs * wm * p.motor.flux_linkage_Wb
    vd = -p.motor.pole_pairs * wm * p.motor.inductance_q_H * iq
    assert np.all(vq ** 2 + vd ** 2 <= p.motor.dc_link_voltage_V ** 2 / 3 * (1 + 1e-9))
    # fuel = qf0 T + integral(Pg) / (QHV alpha_f), recomputed from the trajectory
    qs = p.primary_source
    fuel = qs.idle_fuel_rate_kg_per_s * float(tr.time[-1]) + float(np.sum(pg * tr.stage_time.values)) / (
        qs.fuel_heating_value_J_per_kg * qs.conversion_coefficient)
    assert float(tr.fuel_mass[-1]) == pytest.approx(fuel, rel=1e-9)
    # energy balance: fuel + battery chemical = losses + kinetic + potential change
    src = float(tr.fuel_energy.sum() + tr.battery_chemical_energy.sum())
    sink = sum(float(tr[f"loss_{k}"].sum()) for k in ("primary", "rectifier", "battery", "dcdc", "inverter", "motor",
                                                      "transmission", "brake", "aerodynamic", "rolling"))
    sink += float(tr.kinetic_energy_change.sum() + tr.potential_energy_change.sum())
    assert sink == pytest.approx(src, rel=0.005)
    for k in ("primary", "rectifier", "battery", "dcdc", "inverter", "motor", "transmission", "brake"):
        assert float(tr[f"loss_{k}"].min()) >= -1e-6
    for name, var in tr.data_vars.items():
        assert "units" in var.attrs and "long_name" in var.attrs, name


def test_straight_ft_constraints(straight_ft):
    check_trajectory(straight_ft)
    s = straight_ft.summary
    assert 10 < s["fuel_economy_km_per_L"] < 30
    # pulse and glide: a rapid acceleration to the peak, then a coasting phase (no traction, speed falling)
    tr = straight_ft.trajectory
    peak = int(np.argmax(tr.speed.values))
    assert 0 < peak < tr.sizes["distance"] // 2
    coasting = (tr.traction_power.values <= 0) & (np.diff(tr.speed.values) < 0)
    runs = np.diff(np.flatnonzero(np.diff(np.concatenate([[0], coasting[peak:].astype(int), [0]]))))[::2]
    assert runs.max() >= 0.1 * tr.sizes["segment"]


def test_straight_cvt_free_is_a_lower_bound_of_the_ft():
    """With the CVT as efficient as the FT, a per-stage optimal ratio can only save fuel."""
    ft = load_scenario("straight-1km")
    p = ft.parameters.replace(**{"transmission.cvt_efficiency": ft.parameters.transmission.ft_efficiency})
    cvt = ft.with_parameters(p).with_transmission("cvt")
    g = load_grid("coarse")
    free = solve(cvt, g, SolverSettings(ratio_mode="free", error_estimate=False))
    check_trajectory(free)
    fixed = solve(ft.with_parameters(p), g, SolverSettings(error_estimate=False))
    assert free.summary["fuel_g"] <= fixed.summary["fuel_g"] * 1.005
    # and it uses the ratio range: not stuck at one ratio
    assert float(free.trajectory.ratio.max() - free.trajectory.ratio.min()) > 1.0


@pytest.mark.slow
def test_store_is_self_describing_and_rollout_reproduces(tmp_path, straight_ft):
    out = tmp_path / "run.zarr"
    write_run(out, straight_ft)
    root = open_run_group(out)
    assert open_run(out)["trajectory"].ds.speed.attrs["units"] == "m/s"   # the xarray view
    assert root.attrs["complete"] is True
    assert root.attrs["parameters"]["vehicle"]["mass_kg"] == 1500
    assert root.attrs["grid"]["name"] == "default"
    assert root.attrs["mu_kg_per_s"] == pytest.approx(straight_ft.mu)
    # the default grid is banded: each boundary's window of the speed lattice, with its offset
    assert root["value_function"].metadata.dimension_names == ("stage", "speed_window", "soc")
    assert root["value_function"].chunks[0] == 1
    assert root.attrs["format_version"] == 2
    ds = xr.open_zarr(out, consolidated=False)
    assert ds.value_function.dims == ("stage", "speed_window", "soc")
    assert ds.speed_offset.dims == ("stage",) and int(ds.speed_offset.max()) > 0
    assert ds.value_function.sizes["speed_window"] < ds.sizes["speed"]
    proc = run_cli("rollout", str(out), "--json")
    assert proc.returncode == 0, proc.stderr
    s = json.loads(proc.stdout)
    assert s["fuel_g"] == pytest.approx(straight_ft.summary["fuel_g"], rel=1e-3)
    tr = xr.open_zarr(out, group="trajectory", consolidated=False)
    assert float(tr.fuel_mass[-1]) * 1e3 == pytest.approx(s["fuel_g"], rel=1e-12)


@pytest.mark.slow
def test_existing_store_refused_and_incomplete_store_rejected(tmp_path, straight_ft):
    out = tmp_path / "run.zarr"
    write_run(out, straight_ft)
    assert_one_line_error(run_cli("solve", "straight-1km", "--grid", "coarse", "--out", str(out)),
                          "already exists", "--overwrite")
    import zarr
    g = zarr.open_group(out, mode="r+")
    g.attrs["complete"] = False
    assert_one_line_error(run_cli("rollout", str(out)), "incomplete")
    assert_one_line_error(run_cli("rollout", str(tmp_path / "none.zarr")), "store not found")


@pytest.mark.slow
def test_solve_cli_json(tmp_path):
    out = tmp_path / "s.zarr"
    # a real process: the exit status and a stdout that is JSON and nothing else, as a script reading it sees them
    proc = run_cli_subprocess("solve", "straight-1km", "--grid", "default", "--out", str(out), "--json")
    assert proc.returncode == 0, proc.stderr
    s = json.loads(proc.stdout)
    for key in ("fuel_g", "fuel_economy_km_per_L", "trip_time_s", "target_trip_time_s", "soc_initial", "soc_final",
                "distance_m", "wall_time_s", "store"):
        assert key in s
    assert s["store"] == str(out) and out.exists()
    assert abs(s["trip_time_s"] / s["target_trip_time_s"] - 1) <= 0.002


def test_infeasible_speed_limit_is_located(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text('name = "blocked"\ntransmission = "ft"\naverage_speed_km_per_h = 30.0\n[route]\nstraight_length_m = 1000.0\n'
                 '[speed_limit]\nkm_per_h = 80.0\nsegments = [{start_m = 400.0, end_m = 450.0, km_per_h = 2.0}]\n')
    with pytest.raises(InfeasibleMissionError) as err:
        solve(load_scenario(p), load_grid("coarse"))
    msg = str(err.value)
    assert "400 m" in msg and "speed limit" in msg
    assert_one_line_error(run_cli("solve", str(p), "--grid", "coarse", "--out", str(tmp_path / "x.zarr")),
                          "400 m", "speed limit")
    assert not (tmp_path / "x.zarr").exists()


def test_too_fast_average_speed_is_reported(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text('name = "fast"\ntransmission = "ft"\naverage_speed_km_per_h = 78.0\n[route]\nstraight_length_m = 500.0\n'
                 '[speed_limit]\nkm_per_h = 80.0\n')
    proc = run_cli("solve", str(p), "--grid", "coarse", "--out", str(tmp_path / "x.zarr"))
    assert_one_line_error(proc, "average speed 78.0 km/h", "fastest feasible profile")


def test_grid_too_large_for_memory_is_refused_before_allocating(tmp_path):
    grid = tmp_path / "huge.toml"
    grid.write_text('name = "huge"\ndistance_step_m = 0.5\nsoc_step = 0.00001\nspeed_step_m_per_s = 0.01\n'
                    'ratio_step = 0.5\nratio_search_step = 0.05\nbattery_current_points = 25\n'
                    'rollout_current_points = 101\n')
    proc = run_cli("solve", "rural-6.8km", "--grid", str(grid), "--out", str(tmp_path / "x.zarr"))
    assert_one_line_error(proc, "GiB", "use a coarser grid")
