"""Actions as controllers return them: accepted forms and the errors for what is not an action."""

import math

import numpy as np
import pytest

from dp_hev import Action, Controller
from dp_hev.simulate.protocol import as_action
from dp_hev.controllers import AdaptiveEcms, DpMpc, Replay, SocThermostat, CvtRuleEcms


def test_accepted_forms():
    assert as_action(Action(battery_current_A=5.0)).battery_current_A == 5.0
    assert as_action({"battery_current_A": -3.0, "ratio": 6.0}).ratio == 6.0
    assert as_action(12.5).battery_current_A == 12.5
    assert as_action(np.array([7.0], np.float32)).battery_current_A == pytest.approx(7.0)
    assert as_action({"generator_power_W": 2e4}).generator_power_W == 2e4


@pytest.mark.parametrize("value,fragment", [
    (math.nan, "battery_current_A = nan: expected a finite number"),
    (np.zeros(3), "action of shape (3,)"),
    ({"battery_current_A": 1.0, "gear": 2}, "unknown action field(s) ['gear']"),
    ({"battery_current_A": 1.0, "generator_power_W": 1.0}, "exactly one of battery_current_A or generator_power_W"),
    (Action(next_speed_m_per_s=10.0), "exactly one of"),
    (Action(battery_current_A=1.0, ratio=float("inf")), "ratio = inf"),
    (Action(battery_current_A=np.ones(2)), "battery_current_A has shape (2,)"),
    (None, "= nan"),
])
def test_not_an_action(value, fragment):
    with pytest.raises(ValueError) as err:
        as_action(value)
    assert fragment in str(err.value)


def test_reference_controllers_follow_the_protocol():
    for c in (AdaptiveEcms(), SocThermostat(), CvtRuleEcms(), DpMpc()):
        assert isinstance(c, Controller)
    with pytest.raises(ValueError, match="horizon and replan_every must be >= 1"):
        DpMpc(horizon=0)
    assert Replay is not None


@pytest.mark.parametrize("case", ["rural-cvt", "wltc3b-cvt"])
def test_feasible_ratios_is_the_demand_feasibility_at_each_ratio(case):
    """StageModel.feasible_ratios (one compiled call) equals demand(obs, ratio=r).feasible ratio by ratio, on
    stages that launch, cruise, brake and stand still."""
    from dp_hev.closed_loop.baselines import baseline_of_record
    from dp_hev.closed_loop.cases import SUITES
    from dp_hev.closed_loop.suite import make_stepper
    c = next(x for x in SUITES["standard"] if x.name == case)
    b = baseline_of_record(c)
    stepper = make_stepper(c, b.grid, b)
    model = stepper.mission(case).model
    ratios = np.arange(1.0, 12.0, 0.25)
    seen = 0
    for k in range(0, stepper.K, max(1, stepper.K // 40)):
        while stepper.k < k:            # the baseline's split, so that the state follows its path
            stepper.step(Action(battery_current_A=float(b.trajectory.battery_current.values[stepper.k])))
        obs = stepper.observation()
        got = model.feasible_ratios(obs, ratios)
        want = np.array([model.demand(obs, ratio=r).feasible for r in ratios])
        np.testing.assert_array_equal(got, want)
        seen += int(got.any() and not got.all())
    assert seen >= 3             # the band is a proper subset on some stages: the comparison tests something
