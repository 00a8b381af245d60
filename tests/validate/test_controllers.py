"""Validating other controllers against the baseline, the way a user's test suite would: the
evaluate API, the reference controllers, the pytest plugin's cached baseline and assert_near_baseline."""
import pytest

import dp_hev
from dp_hev.controllers import ecms, fit_cvt_rule, stage_demand, thermostat
from dp_hev.dp.discretisation import discretise
from dp_hev.validate.evaluate import evaluate, soc_corrected_fuel_g
from dp_hev.testing import BaselineGapError, assert_near_baseline

#: The DP's own discretisation tolerance on the coarse grid (its gap to the continuous optimum, docs/continuous.md).
DP_TOL = 0.025


@pytest.fixture(scope="module")
def rural_ft(dp_hev_baseline):
    base = dp_hev_baseline("rural-6.8km", grid="coarse", transmission="ft")
    disc = discretise(base.scenario, base.grid, "fixed")
    v = base.trajectory.speed.values
    return base, disc, v, stage_demand(disc, v, base.scenario.parameters.transmission.ft_ratio)


def _ev(base, disc, v, ib, ratio=None):
    tr = {"distance": disc.edges_m, "speed": v, "battery_current": ib}
    if ratio is not None:
        tr["ratio"] = ratio
    return evaluate(base.scenario, tr, grid=base.grid)


def test_evaluate_reproduces_the_dps_own_trajectory(rural_ft):
    base, *_ = rural_ft
    ev = evaluate(base.scenario, base.trajectory, grid=base.grid)
    assert ev.summary["fuel_g"] == pytest.approx(base.summary["fuel_g"], rel=1e-3)
    assert ev.feasible


def test_evaluate_from_a_soc_trace_and_from_generator_power(rural_ft):
    base, disc, v, _ = rural_ft
    t = base.trajectory
    by_soc = evaluate(base.scenario, {"distance": t.distance.values, "speed": v, "soc": t.soc.values}, grid=base.grid)
    by_pg = evaluate(base.scenario, {"distance": t.distance.values, "speed": v,
                                     "generator_power": t.generator_power.values}, grid=base.grid)
    by_pb = evaluate(base.scenario, {"distance": t.distance.values, "speed": v,
                                     "battery_power": t.battery_power.values}, grid=base.grid)
    # and a time-based trace (a controller's log): speed and battery current on time samples
    by_time = evaluate(base.scenario, {"time": t.time.values, "speed": v,
                                       "battery_current": t.battery_current.values}, grid=base.grid)
    for ev in (by_soc, by_pg, by_pb, by_time):
        assert ev.summary["fuel_g"] == pytest.approx(base.summary["fuel_g"], rel=1e-3)


def test_evaluate_reports_violations_with_where(rural_ft):
    base, disc, v, _ = rural_ft
    fast = v.copy()
    fast[len(v) // 2] = 30.0                        # 108 km/h in an 80 km/h zone
    ev = evaluate(base.scenario, {"distance": disc.edges_m, "speed": fast,
                                  "battery_current": base.trajectory.battery_current.values}, grid=base.grid)
    assert not ev.feasible
    sl = ev.violations["speed_limit"]
    assert sl["max"] == pytest.approx(30.0 - 80 / 3.6, rel=1e-6) and sl["at_m"] == pytest.approx(disc.edges_m[len(v) // 2])


def test_soc_correction_is_asymmetric_and_zero_at_balance():
    sc = dp_hev.load_scenario("straight-1km")
    assert soc_corrected_fuel_g(sc, 40.0, 0.65, 0.65) == 40.0
    up, down = soc_corrected_fuel_g(sc, 40.0, 0.65, 0.651), soc_corrected_fuel_g(sc, 40.0, 0.65, 0.649)
    assert up < 40.0 < down and (down - 40.0) > (40.0 - up)


def test_ecms_is_charge_sustaining_and_near_the_baseline(rural_ft):
    base, disc, v, d = rural_ft
    ib, s = ecms(disc, d, base.scenario.parameters.mission.soc_initial)
    ev = _ev(base, disc, v, ib)
    assert ev.feasible
    assert abs(ev.summary["soc_final"] - 0.65) <= 1e-4
    gap = assert_near_baseline(ev, base, rel=0.01)              # the user-style assertion
    assert gap >= -DP_TOL                                        # cannot beat the optimum beyond the DP's tolerance


def test_mistuned_ecms_fails_the_assertion(rural_ft):
    base, disc, v, d = rural_ft
    from dp_hev.controllers.ecms import ecms_currents
    _, s = ecms(disc, d, 0.65)
    ib, _ = ecms_currents(disc, d, 0.5 * s, 0.65)               # equivalence factor halved
    with pytest.raises(BaselineGapError, match="final SoC|over the baseline"):
        assert_near_baseline(_ev(base, disc, v, ib), base, rel=0.01)


def test_thermostat_spends_at_least_the_baseline(rural_ft):
    base, disc, v, d = rural_ft
    ev = _ev(base, disc, v, thermostat(disc, d, 0.65))
    # a rule is not charge-sustaining by construction: every other constraint holds, and the
    # SoC-corrected fuel is compared
    assert all(x["ok"] for k, x in ev.violations.items() if k != "final_soc")
    assert ev.summary["fuel_soc_corrected_g"] >= base.summary["fuel_g"] * (1 - DP_TOL)


@pytest.mark.slow
def test_cvt_rule_fitted_to_the_dp_spends_at_least_the_baseline():
    # the rate-limited CVT's baseline of record (shipped; its estimate ~0.27 %), on its own grid's stages
    from types import SimpleNamespace
    from dp_hev.closed_loop.baselines import baseline_of_record, case_problem
    from dp_hev.closed_loop.suite import suite_cases
    case = next(c for c in suite_cases("standard") if c.name == "rural-cvt")
    rec = baseline_of_record(case)
    base = SimpleNamespace(scenario=case_problem(case)[0], grid=rec.grid, trajectory=rec.trajectory)
    tol = rec.summary["fuel_error_estimate_g"] / rec.summary["fuel_g"]
    disc = discretise(base.scenario, base.grid, "free")
    v = base.trajectory.speed.values
    rule = fit_cvt_rule(base.trajectory)
    assert rule.b_m > 0 or rule.a_m > 0
    ratio = rule.ratios(disc, v)
    ib, _ = ecms(disc, stage_demand(disc, v, ratio), 0.65)
    ev = _ev(base, disc, v, ib, ratio)
    assert ev.feasible, {k: x for k, x in ev.violations.items() if not x["ok"]}   # incl. the ratio-rate limit
    assert ev.summary["fuel_soc_corrected_g"] >= rec.summary["fuel_g"] * (1 - tol)
    assert ev.summary["fuel_soc_corrected_g"] <= rec.summary["fuel_g"] * 1.10


def test_baseline_is_cached_by_content(dp_hev_baseline, tmp_path):
    a = dp_hev_baseline("straight-1km", grid="coarse")
    b = dp_hev_baseline("straight-1km", grid="coarse")
    assert a is b and a.store.exists()
    assert dp_hev.open_run(a.store).attrs["summary"]["fuel_g"] == a.summary["fuel_g"]


def test_the_suites_baseline_and_the_plugins_are_one_store(dp_hev_baseline):
    # the same solve (straight-1km FT, coarse grid) under one name in the shared cache: solved once per session
    from dp_hev.closed_loop.suite import baseline_of_record, suite_cases
    case = next(c for c in suite_cases("standard") if c.name == "straight-ft")
    assert baseline_of_record(case, dp_hev.load_grid("coarse")).store == dp_hev_baseline("straight-1km", grid="coarse").store


def test_plugin_is_registered_as_a_pytest11_entry_point():
    from importlib.metadata import entry_points
    assert "dp_hev.validate.pytest_plugin" in {e.value for e in entry_points(group="pytest11")}
