"""Prescribed-speed mode (drive cycles): shipped WLTC/NEDC traces, stops, regeneration, the FT's speed
limit, the store and its rollout in a new process, and bad cycle files."""
import json

import numpy as np
import pytest

from dp_hev import load_grid
from dp_hev import load_parameters
from dp_hev.dp.cycle_solver import cycle_demand, cycle_trajectory, solve_cycle
from dp_hev.mission.drive_cycle import DriveCycle, load_cycle

from tests.helpers import assert_one_line_error, run_cli, run_cli_in_process


def test_shipped_wltc3b_is_the_regulation_cycle():
    c = load_cycle("wltc3")
    assert c.name == "wltc3b" and c.time_s.size == 1801
    assert c.distance_m == pytest.approx(23266, abs=2)                  # GTR 15: 23.27 km
    assert c.speed_m_per_s.max() * 3.6 == pytest.approx(131.3)
    assert c.distance_m / c.duration_s * 3.6 == pytest.approx(46.5, abs=0.05)
    assert load_cycle("nedc").distance_m == pytest.approx(11013, rel=0.01)   # NEDC: 11.0 km


def _cycle(v, name="t"):
    v = np.asarray(v, float)
    return DriveCycle(name, np.arange(v.size, dtype=float), v, np.zeros(v.size), "test")


def test_standstill_burns_idle_fuel_and_moves_no_charge():
    p = load_parameters()
    sol = solve_cycle(_cycle(np.zeros(61)), p, "ft", load_grid("coarse"))
    assert sol.summary["fuel_g"] == pytest.approx(p.primary_source.idle_fuel_rate_kg_per_s * 60 * 1e3, rel=1e-9)
    assert np.all(sol.trajectory.battery_current.values == 0)
    # at standstill the generator may charge the battery, the battery may not discharge (nothing to drive)
    from dp_hev.model.powertrain import split_fuel
    c = p.kernel_constants("ft")
    assert split_fuel(-10.0, 0.65, 0.0, 0.0, 1.0, c)[2] and not split_fuel(10.0, 0.65, 0.0, 0.0, 1.0, c)[2]


def test_regeneration_is_stored_and_reused():
    # accelerate, cruise, brake to a stop, accelerate again, cruise, stop
    up = np.linspace(0, 15, 11)
    v = np.concatenate([up, np.full(20, 15.0), up[::-1], up[1:], np.full(20, 15.0), up[::-1][1:]])
    p, g = load_parameters(), load_grid("coarse")
    sol = solve_cycle(_cycle(v), p, "ft", g)
    t = sol.trajectory
    assert t.battery_current.values.min() < -5                        # charges while braking
    # the DP beats driving the same trace on the generator alone (no battery use)
    d = sol.demand
    alone = cycle_trajectory(sol.cycle, d, np.zeros(d.dt.size), float(t.soc[0]), p, "ft")
    assert sol.summary["fuel_g"] < float(alone.fuel_mass[-1]) * 1e3 * 0.99
    # energy: fuel + battery chemical = losses + kinetic (+ potential) change, per step summed
    src = float(t.fuel_energy.sum() + t.battery_chemical_energy.sum())
    sink = sum(float(t[f"loss_{k}"].sum()) for k in ("primary", "rectifier", "battery", "dcdc", "inverter", "motor",
                                                      "transmission", "brake", "aerodynamic", "rolling"))
    assert sink + float(t.kinetic_energy_change.sum()) == pytest.approx(src, rel=5e-3)
    assert abs(sol.summary["soc_final"] - sol.summary["soc_initial"]) <= 1e-3


def test_cvt_ratio_minimises_the_demand():
    p, g = load_parameters(), load_grid("coarse")
    c = load_cycle("wltc3b").until(600)
    search = g.ratio_nodes(p.transmission.cvt_ratio_min, p.transmission.cvt_ratio_max, g.ratio_search_step)
    d_cvt = cycle_demand(c, p, "cvt", search)
    d_ft = cycle_demand(c, p, "ft", search)
    from dp_hev.model.powertrain import dc_power_interval
    cst = p.kernel_constants("cvt")
    moving = np.flatnonzero(d_cvt.ds > 0)
    for k in moving[:: max(1, moving.size // 40)]:
        ww = 0.5 * (d_cvt.v[k] + d_cvt.v[k + 1]) / cst.wheel_radius_m
        others = [dc_power_interval(n * ww, d_cvt.pw[k], cst) for n in search]
        feasible = [o[0] for o in others if o[4] == 0]
        assert d_cvt.p_lo[k] == pytest.approx(min(feasible))
    assert d_ft.ratio[0] == p.transmission.ft_ratio


@pytest.mark.slow
def test_wltc3_cli_cvt_runs_ft_says_where_it_cannot(tmp_path):
    proc = run_cli("solve", "--cycle", "wltc3", "--transmission", "cvt", "--grid", "coarse", "--json", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    s = json.loads(proc.stdout)
    assert 8 < s["fuel_economy_km_per_L"] < 30 and abs(s["soc_final"] - 0.65) <= 1e-3
    assert s["distance_m"] == pytest.approx(23266, abs=2)
    # the store rolls out again in a new process, from the value functions alone
    proc = run_cli("rollout", s["store"], "--json", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["fuel_g"] == pytest.approx(s["fuel_g"], rel=1e-9)
    # the FT car tops out near 110 km/h (no field weakening): a one-line error with where and why
    proc = run_cli("solve", "--cycle", "wltc3", "--grid", "coarse", cwd=tmp_path)
    assert_one_line_error(proc, "at t = 15", "km/h", "voltage limit", "tops out near")
    # ... and its first three phases run
    proc = run_cli("solve", "--cycle", "wltc3", "--until-s", "1477", "--grid", "coarse", "--json", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr


@pytest.mark.parametrize("text,frags", [
    ("t,v\n0,0\n1,1\n", ["header", "time_s,SPEED", "speed_km_per_h", "speed_mph"]),
    ("time_s,speed_kmh\n0,0\n1,1\n", ["header", "speed_m_per_s, speed_km_per_h, speed_mph"]),
    ("time_s,speed_km_per_h\n0,0\n1,-3.6\n", ["speed_km_per_h = -3.6", ">= 0"]),
    ("time_s,speed_m_per_s\n0,0\n0,1\n", ["increase strictly", "t = 0 s"]),
    ("time_s,speed_m_per_s\n0,0\n1,-1\n", ["speed_m_per_s = -1", ">= 0"]),
    ("time_s,speed_m_per_s\n0,0\n1,x\n", ["non-number"]),
    ("time_s,speed_m_per_s\n0,0\n", ["at least 2 samples"]),
])
def test_bad_cycle_files(tmp_path, text, frags):
    (tmp_path / "c.csv").write_text(text)
    assert_one_line_error(run_cli_in_process("solve", "--cycle", str(tmp_path / "c.csv"), "--grid", "coarse", cwd=tmp_path),
                          *frags)


def test_cycle_speed_units_by_header(tmp_path):
    """The same trace in m/s, km/h and mph (the speed column's header names the unit) is the same cycle."""
    ms = np.array([0.0, 2.5, 10.0, 13.8, 5.0, 0.0])
    t = np.arange(ms.size, dtype=float)
    cycles = []
    for col, factor in (("speed_m_per_s", 1.0), ("speed_km_per_h", 3.6), ("speed_mph", 1 / 0.44704)):
        rows = "\n".join(f"{ti:g},{vi * factor:.17g},0.01" for ti, vi in zip(t, ms))
        (tmp_path / f"{col}.csv").write_text(f"# a trace\ntime_s,{col},grade\n{rows}\n")
        cycles.append(load_cycle(tmp_path / f"{col}.csv"))
    for c in cycles:
        np.testing.assert_allclose(c.speed_m_per_s, ms, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(c.sin_grade, 0.01 / np.sqrt(1 + 1e-4))
    assert cycles[1].distance_m == pytest.approx(cycles[0].distance_m, rel=1e-12)


@pytest.mark.parametrize("args,frags", [
    (["--cycle", "wltc9"], ["unknown cycle 'wltc9'", "wltc3b"]),
    (["--cycle", "wltc3", "--until-s", "5000"], ["--until-s 5000", "allowed in"]),
    (["straight-1km", "--cycle", "wltc3"], ["one of them"]),
    (["straight-1km", "--until-s", "10"], ["--cycle only"]),
])
def test_bad_cycle_arguments(tmp_path, args, frags):
    assert_one_line_error(run_cli_in_process("solve", *args, "--grid", "coarse", cwd=tmp_path), *frags)


def test_the_cycle_estimate_is_guarded_by_the_level_before():
    """A cycle's estimate, like a banded route's, is not below the first-order prediction of the pair of levels
    before (SoC steps x2 and x4): the SoC step's convergence is not monotone (the pair alone once hid a 0.3 g error on
    WLTC 3b CVT, coarse grid; tests/closed_loop/test_baselines_of_record.py caught it)."""
    from dp_hev.dp.error_estimate import METHOD_GUARDED, ORDER, REFINEMENT_RATIO, SAFETY_FACTOR
    s = solve_cycle(load_cycle("wltc3b").until(300.0), load_parameters("series-hev"), "ft", load_grid("coarse")).summary
    assert s["error_estimate_method"] == METHOD_GUARDED
    f_h, f_2h, f_4h = s["fuel_g"], s["fuel_coarse_g"], s["fuel_coarser_at_target_trip_time_g"]
    r = REFINEMENT_RATIO ** ORDER
    expect = SAFETY_FACTOR * max(abs(f_2h - f_h), abs(f_4h - f_2h) / r) / (r - 1)
    assert s["fuel_error_estimate_g"] == pytest.approx(expect, rel=1e-12)


@pytest.mark.parametrize("pset", ["series-hev", "series-hev-epower"])
@pytest.mark.parametrize("transmission", ["ft", "cvt"])
def test_cycle_demand_kernel_matches_its_numpy_twin(pset, transmission):
    """Every step x every searched ratio against the vectorised twin; the FT of the paper's set stops at its top
    speed (the first infeasible step and its reason agree too), field weakening lifts it."""
    from dp_hev.dp.cycle_reference import cycle_demand_reference
    from dp_hev.dp.cycle_solver import cycle_demand_kernel
    p, cyc = load_parameters(pset), load_cycle("wltc3b")
    tr = p.transmission
    g = load_grid("coarse")
    ratios = (np.array([tr.ft_ratio]) if transmission == "ft" else      # every 4th: the twin's field weakening is slow
              g.ratio_nodes(tr.cvt_ratio_min, tr.cvt_ratio_max, g.ratio_search_step)[::4])
    standstill = tr.ft_ratio if transmission == "ft" else tr.cvt_ratio_max
    c = p.kernel_constants(transmission)
    got = cycle_demand_kernel(cyc.speed_m_per_s, cyc.time_s, cyc.sin_grade, ratios, standstill, c)
    want = cycle_demand_reference(cyc.speed_m_per_s, cyc.time_s, cyc.sin_grade, ratios, standstill, c)
    assert got[7:] == want[7:]
    if pset == "series-hev" and transmission == "ft":
        assert got[7] > 0                                       # the FT's top speed, as the solve reports
    for x, y in zip(got[:7], want[:7]):         # field weakening's regeneration edge is bisected: 1e-7 W/W
        np.testing.assert_allclose(x, y, rtol=1e-7, atol=1e-6)


@pytest.mark.parametrize("pset, transmission", [("series-hev", "cvt"), ("series-hev-epower", "ft")])
def test_cycle_rollout_kernel_matches_its_numpy_twin(pset, transmission):
    """The compiled rollout against the twin on the value functions of a real solve (start/stop's two engine rows
    in the e-power set): the same currents and engine states."""
    from dp_hev.dp.cycle_reference import rollout_cycle_reference
    from dp_hev.dp.cycle_solver import rollout_cycle_kernel
    p = load_parameters(pset)
    cyc = load_cycle("wltc3b")
    if transmission == "ft":
        cyc = DriveCycle(cyc.name, cyc.time_s[:1023], cyc.speed_m_per_s[:1023], cyc.sin_grade[:1023], cyc.source)
    sol = solve_cycle(cyc, p, transmission, load_grid("coarse"), error_estimate=False)
    V = sol.values if sol.values.ndim == 3 else sol.values[:, None, :]
    c = p.kernel_constants(transmission)
    d = sol.demand
    fine = np.linspace(c.ib_min_A, c.ib_max_A, 241)
    soc0 = float(sol.trajectory.soc[0])
    got = rollout_cycle_kernel(V, sol.socs, d.p_lo, d.p_hi, d.dt, soc0, fine, c)
    want = rollout_cycle_reference(V, sol.socs, d.p_lo, d.p_hi, d.dt, soc0, fine, c)
    assert got[2] == want[2] == -1
    np.testing.assert_allclose(got[0], want[0], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(got[1], want[1])
    assert V.shape[1] == (2 if pset == "series-hev-epower" else 1)


@pytest.mark.parametrize("pset", ["series-hev", "series-hev-epower", "series-hev-battery-table"])
def test_cycle_backward_kernel_matches_its_numpy_twin_at_any_span_count(pset):
    """The compiled backward pass (one loop over the steps, SoC nodes split into spans between the threads) against
    the twin's backup per step, on WLTC 3b's first 300 s (start/stop's two engine rows in the e-power set, per-node
    battery in the table set); the values are the same bit for bit for 1, 3 and 16 spans."""
    from dp_hev.dp import bellman_reference as blr
    from dp_hev.dp.bellman import backup_cycle, battery_nodes, control_link_powers, terminal_value
    from dp_hev.dp.cycle_solver import ev_currents
    p, g = load_parameters(pset), load_grid("coarse")
    full = load_cycle("wltc3b")
    cyc = DriveCycle(full.name, full.time_s[:301], full.speed_m_per_s[:301], full.sin_grade[:301], full.source)
    c = p.kernel_constants("cvt")
    d = cycle_demand(cyc, p, "cvt", g.ratio_nodes(p.transmission.cvt_ratio_min, p.transmission.cvt_ratio_max,
                                                  g.ratio_search_step))
    socs = g.soc_nodes(p.battery.soc_min, p.battery.soc_max, p.mission.soc_initial)
    ib_grid = np.linspace(-p.battery.charge_current_max_A, p.battery.discharge_current_max_A, g.battery_current_points)
    n_e = 2 if p.primary_source.start_stop else 1
    v_end = np.repeat(terminal_value(1, 1, socs, p.mission.soc_initial, 5.0)[0], n_e, axis=0)
    v_end[1:] += c.start_penalty_kg
    ib_ev = ev_currents(d.p_lo, c)
    runs = []
    for spans in (1, 3, 16):
        V = np.empty((d.dt.size + 1, n_e, socs.size))
        V[-1] = v_end
        backup_cycle(V, d.p_lo, d.p_hi, d.dt, ib_ev, ib_grid, control_link_powers(ib_grid, c), battery_nodes(socs, c),
                     g.soc_step, c.start_penalty_kg, c, spans)
        runs.append(V)
    for V in runs[1:]:
        np.testing.assert_array_equal(V, runs[0])
    want = blr.backup_cycle(v_end, d.p_lo, d.p_hi, d.dt, ib_ev, ib_grid, socs, c.start_penalty_kg, c)
    got = runs[0]
    np.testing.assert_array_equal(np.isinf(got), np.isinf(want))
    fin = np.isfinite(want)
    assert fin.mean() > 0.3
    np.testing.assert_allclose(got[fin], want[fin], rtol=1e-12, atol=1e-15)
