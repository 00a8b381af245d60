"""Closed-loop episodes through the exact model: replaying the DP, projections, failures, MPC, ECMS."""

import numpy as np
import pytest

from dp_hev import Action, ControllerBase
from dp_hev.closed_loop.episode import ControllerError, run_episode, run_on_baseline
from dp_hev.closed_loop.suite import SUITES, baseline_of_record, make_stepper
from dp_hev.controllers import AdaptiveEcms, DpMpc, MistunedEcms, Replay
from dp_hev.dp.grid import load_grid

GRID = load_grid("coarse")
CASES = {c.name: c for c in SUITES["standard"]}


@pytest.fixture(scope="module")
def baselines():
    return {}


def _base(baselines, name, grid=GRID):
    """The case's baseline on ``grid`` (``"record"``: the shipped baseline of record, solved on its own grid)."""
    if (name, str(grid)) not in baselines:
        baselines[name, str(grid)] = baseline_of_record(CASES[name], grid)
    return baselines[name, str(grid)]


@pytest.mark.parametrize("name", ["straight-ft", "rural-cvt", "wltc3b-lowhigh-ft", "wltc3b-cvt"])
@pytest.mark.slow
def test_replaying_the_dp_reproduces_its_fuel(baselines, name):
    # the shipped baselines of record: their trajectories through today's exact model give their recorded fuel
    b = _base(baselines, name, "record")
    ep = run_episode(Replay(b.trajectory), make_stepper(CASES[name], b.grid, b), name)
    assert ep.summary["fuel_g"] == pytest.approx(b.summary["fuel_g"], rel=1e-6)
    assert ep.summary["soc_final"] == pytest.approx(b.summary["soc_final"], abs=1e-9)
    assert ep.projections.total == 0 and all(v["ok"] for v in ep.violations.values())


class _Greedy(ControllerBase):
    """Asks for the impossible: 1000 A, 60 m/s, a ratio of 50."""

    def act(self, obs):
        return Action(battery_current_A=1000.0, next_speed_m_per_s=60.0,
                      ratio=50.0 if self.mission.transmission == "cvt" else None)


@pytest.mark.slow
def test_infeasible_requests_are_projected_and_counted(baselines):
    b = _base(baselines, "rural-cvt", "record")
    st = make_stepper(CASES["rural-cvt"], b.grid, b)
    ep = run_episode(_Greedy(), st, "rural-cvt")
    p = ep.projections
    assert p.battery_current > 0 and p.speed > 0 and p.ratio > 0 and p.stop == 1      # the end's stop too
    # what was simulated is feasible: limits, diamond, C-rates, ratio range and rate, SoC window all hold
    v = ep.violations
    for name in ("speed_limit", "accel_diamond", "motor_current", "motor_voltage", "battery_current",
                 "generator_power", "soc_window", "cvt_ratio_rate"):
        assert v[name]["ok"], (name, v[name])
    t = st.v
    assert t[-1] == pytest.approx(st.v_min)


class _Fails(ControllerBase):
    def __init__(self, how, at=3):
        self.how, self.at = how, at

    def act(self, obs):
        if obs.stage < self.at:
            return Action(battery_current_A=0.0)
        if self.how == "raise":
            raise ZeroDivisionError("boom")
        if self.how == "nan":
            return float("nan")
        return np.zeros((2, 2))


@pytest.mark.parametrize("how,fragment", [
    ("raise", "straight-ft: the controller raised ZeroDivisionError at stage 3 (8 m, t = "),
    ("nan", "straight-ft: stage 3 (8 m): action battery_current_A = nan"),
    ("shape", "straight-ft: stage 3 (8 m): action of shape (2, 2)"),
])
def test_a_failing_controller_is_named_with_its_stage(baselines, how, fragment):
    b = _base(baselines, "straight-ft")
    with pytest.raises(ControllerError) as err:
        run_episode(_Fails(how), make_stepper(CASES["straight-ft"], GRID, b), "straight-ft")
    assert fragment in str(err.value) and "\n" not in str(err.value)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["rural-ft", "wltc3b-lowhigh-ft"])
def test_mpc_over_the_whole_mission_equals_the_dp(baselines, name):
    b = _base(baselines, name)
    K = make_stepper(CASES[name], GRID, b).K
    ep = run_episode(DpMpc(horizon=K, replan_every=K), make_stepper(CASES[name], GRID, b), name)
    gap_g = ep.summary["fuel_g"] - b.summary["fuel_g"]
    assert abs(gap_g) <= b.summary["fuel_error_estimate_g"] + 1e-9
    assert abs(gap_g) / b.summary["fuel_g"] < 5e-3           # and measured: -0.09 % / +0.03 %
    assert ep.summary["soc_final"] == pytest.approx(b.summary["soc_initial"], abs=1e-3)
    # a short horizon is clearly worse (it cannot see the end's charge-sustaining condition)
    short = run_episode(DpMpc(horizon=10, replan_every=1), make_stepper(CASES[name], GRID, b), name)
    assert short.summary["fuel_soc_corrected_g"] > ep.summary["fuel_soc_corrected_g"] + 0.002 * b.summary["fuel_g"]


def test_mistuned_ecms_scores_clearly_worse(baselines):
    for name in ("straight-ft", "rural-ft", "wltc3b-lowhigh-ft"):
        b = _base(baselines, name)
        good = run_episode(AdaptiveEcms(), make_stepper(CASES[name], GRID, b), name).summary
        bad = run_episode(MistunedEcms(), make_stepper(CASES[name], GRID, b), name).summary
        # the mistuned one drains the battery: less raw fuel, clearly more once the SoC is corrected
        assert bad["soc_final"] < good["soc_final"] - 0.02
        assert bad["fuel_soc_corrected_g"] > good["fuel_soc_corrected_g"] * 1.005, name


def test_closed_loop_in_a_test_suite_through_the_plugin(dp_hev_baseline):
    from dp_hev.testing import BaselineGapError, assert_near_baseline
    base = dp_hev_baseline("rural-6.8km", grid="coarse", transmission="ft")
    ep = run_on_baseline(AdaptiveEcms(), base)
    assert_near_baseline(ep, base, rel=0.02, abs_soc=0.05)
    with pytest.raises(BaselineGapError):
        assert_near_baseline(run_on_baseline(MistunedEcms(), base), base, rel=0.005, abs_soc=0.05)
