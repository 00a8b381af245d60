"""The Gymnasium environment dp_hev/SeriesHEV-v0: the checker, and the DP's own actions reproduce its fuel."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import dp_hev.gym  # noqa: F401  (registers the environment)
from dp_hev import Action


@pytest.mark.parametrize("kwargs", [
    {"case": "straight-ft"},
    {"case": "rural-cvt", "control_speed": True, "control_ratio": True},
    {"case": "wltc3b-lowhigh-ft"},
])
@pytest.mark.slow
def test_check_env_and_dp_actions_reproduce_the_dp(kwargs):
    env = gym.make(dp_hev.gym.ENV_ID, **kwargs)        # the case's shipped baseline of record: nothing solved
    e = env.unwrapped
    assert e.baseline.source == "record"
    check_env(e, skip_render_check=True)
    tr = e.baseline.trajectory
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    low, high = e.observation_bounds()
    total, done, k, reward = 0.0, False, 0, 0.0
    while not done:
        a = Action(battery_current_A=float(tr.battery_current.values[k]),
                   next_speed_m_per_s=float(tr.speed.values[k + 1]) if e.control_speed else None,
                   ratio=float(tr.ratio.values[k]) if e.control_ratio else None)
        obs, r, done, truncated, info = env.step(e.si_to_action(a))
        assert not truncated and env.observation_space.contains(obs)
        if not done:        # the bounds hold the observation itself, not only its clipped form
            raw = e._raw_obs()
            assert np.all(raw >= low - 1e-9) and np.all(raw <= high + 1e-9), np.flatnonzero((raw < low) | (raw > high))
        total += info["fuel_g"]
        reward += r
        k += 1
    base = e.baseline.summary["fuel_g"]
    assert total == pytest.approx(base, rel=1e-3)
    # the reward is -fuel plus the stated end penalties (final SoC deviation; trip time with speed control)
    soc_pen = e.soc_penalty_g * abs(info["soc_final"] - e.stepper.soc0)
    time_pen = e.time_penalty_g_per_s * abs(e.stepper.time - e.stepper.trip_time_s) if e.control_speed else 0.0
    assert reward == pytest.approx(-total - soc_pen - time_pen, rel=1e-9)


def test_bad_options():
    with pytest.raises(ValueError, match="case 'nope': allowed the cases of suite 'standard': straight-ft"):
        gym.make(dp_hev.gym.ENV_ID, case="nope")
    with pytest.raises(ValueError, match="suite 'nope': allowed standard, city"):
        gym.make(dp_hev.gym.ENV_ID, case="straight-ft", suite="nope")
    with pytest.raises(ValueError, match="case 'straight-ft': allowed the cases of suite 'city-train'"):
        gym.make(dp_hev.gym.ENV_ID, case="straight-ft", suite="city-train")
    with pytest.raises(ValueError, match="is a drive cycle: the speed is prescribed"):
        gym.make(dp_hev.gym.ENV_ID, case="wltc3b-cvt", control_speed=True)


def test_a_case_of_the_route_distribution_is_an_environment_on_its_record():
    """The training split's cases are environments too, started on their shipped baselines (nothing solved)."""
    from dp_hev.closed_loop.suite import SUITES
    name = next(c.name for c in SUITES["city-train"] if c.kind == "route")
    env = gym.make(dp_hev.gym.ENV_ID, case=name, suite="city-train")
    e = env.unwrapped
    assert e.baseline.source == "record" and e.baseline.case.origin == "city"
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)


def test_a_suite_environment_draws_a_case_per_episode_with_the_seed():
    """``case=None``: every case of the suite, one drawn per episode by the environment's generator (the seed makes
    the sequence reproducible); the observation space covers them all."""
    from dp_hev.closed_loop.suite import SUITES
    env = gym.make(dp_hev.gym.ENV_ID, case=None, suite="quick")
    e = env.unwrapped
    assert e.cases == [c.name for c in SUITES["quick"]]

    def draws(seed):
        out = [env.reset(seed=seed)[1]["case"]]
        return out + [env.reset()[1]["case"] for _ in range(11)]
    first = draws(5)
    assert draws(5) == first and set(first) == set(e.cases)
    for name in e.cases:
        obs, info = env.reset(options={"case": name})
        assert info["case"] == name and env.observation_space.contains(obs)
        done = False
        while not done:
            obs, _, done, _, _ = env.step(env.action_space.sample())
            assert env.observation_space.contains(obs), name
    check_env(e, skip_render_check=True)
    with pytest.raises(ValueError, match="is a drive cycle"):
        gym.make(dp_hev.gym.ENV_ID, case=None, suite="quick", control_speed=True)


def test_random_agent_runs_and_is_projected_not_crashed():
    env = gym.make(dp_hev.gym.ENV_ID, case="straight-ft", grid="coarse", control_speed=True)
    env.action_space.seed(3)
    obs, _ = env.reset(seed=3)
    done, steps = False, 0
    while not done:
        obs, r, done, _, info = env.step(env.action_space.sample())
        assert np.isfinite(r)
        steps += 1
    assert steps == env.unwrapped.stepper.K and info["projections"] > 0


@pytest.mark.parametrize("case", ["straight-ft", "rural-cvt", "wltc3b-cvt"])
def test_observation_bounds_come_from_the_physics(case):
    e = gym.make(dp_hev.gym.ENV_ID, case=case, control_speed=case != "wltc3b-cvt").unwrapped
    low, high = e.observation_bounds()
    assert np.all(np.isfinite(low)) and np.all(np.isfinite(high)) and np.all(low <= high)
    assert not np.any(np.abs(high) == 10.0), "no blanket +-10"
    st = e.stepper
    assert (low[2], high[2]) == (st.soc_min, st.soc_max)          # the SoC window
    assert low[0] == 0.0 and high[0] == 1.0 and high[4] == 1.0
    # a random agent (speed too, where it may) stays inside without the clip
    e.action_space.seed(1)
    e.reset(seed=1)
    done = False
    while not done:
        raw = e._raw_obs()
        assert np.all(raw >= low - 1e-9) and np.all(raw <= high + 1e-9), np.flatnonzero((raw < low) | (raw > high))
        _, _, done, _, _ = e.step(e.action_space.sample())
