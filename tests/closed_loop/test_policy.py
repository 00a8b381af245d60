"""A policy of the environment scored as a controller sees what it saw in training (dp_hev.closed_loop.policy)."""

import gymnasium as gym
import numpy as np
import pytest

import dp_hev.gym  # noqa: F401  (registers the environment)
from dp_hev.closed_loop.episode import run_episode
from dp_hev.closed_loop.policy import PolicyController
from dp_hev.closed_loop.suite import make_stepper, score, suite_cases


def _policy(n_act):
    """A deterministic policy of the scaled observation that uses its head and its preview: charge below SoC 0.62,
    more ahead of a rising reference speed; the speed between v_min and the limit by the preview; the ratio by the
    stage fraction."""
    def act(x):
        a = [np.clip(40.0 * (x[2] - 0.62) + 2.0 * (x[6 + 3 * 10] - x[1]), -1, 1)]
        if n_act >= 2:
            a.append(np.clip(2.0 * x[6 + 3 * 10] - 1.0, -1, 1))
        if n_act == 3:
            a.append(np.cos(6.0 * x[0]))
        return np.asarray(a[:n_act], np.float32)
    return act


def _env_episode(env, policy):
    obs, _ = env.reset(options={"case": env.unwrapped.cases[0]})
    done, total, info = False, 0.0, {}
    while not done:
        obs, _, done, _, info = env.step(policy(obs))
        total += info["fuel_g"]
    return total, info["projections"], env.unwrapped.stepper


@pytest.mark.parametrize("kwargs", [
    {"case": "rural-cvt", "control_speed": True, "control_ratio": True},
    {"case": "monaco-cvt", "control_ratio": True},
    {"case": "wltc3b-cvt", "control_ratio": True},
    {"case": "wltc3b-lowhigh-ft"},
])
@pytest.mark.slow
def test_the_scored_episode_of_a_policy_is_its_environment_episode(kwargs):
    env = gym.make(dp_hev.gym.ENV_ID, **kwargs)
    e = env.unwrapped
    policy = _policy(env.action_space.shape[0])
    fuel_env, projections_env, st_env = _env_episode(env, policy)
    case = next(c for c in suite_cases("standard") if c.name == kwargs["case"])
    # the scored suite's stepper: its own preview (50 stages), the policy sees only its 10
    st = make_stepper(case, e.baseline.grid, e.baseline)
    ep = run_episode(PolicyController.from_env(policy, env), st, case.name)
    assert st.projections.total == projections_env
    assert np.sum(st.path["fuel"]) * 1e3 == pytest.approx(fuel_env, rel=1e-12)
    np.testing.assert_allclose(st.soc, st_env.soc, rtol=0, atol=1e-12)
    assert ep.summary["fuel_g"] == pytest.approx(fuel_env, rel=1e-6)


def test_a_policy_scores_on_a_suite_and_a_speed_policy_refuses_a_cycle():
    env = gym.make(dp_hev.gym.ENV_ID, case="rural-ft")
    res = score(lambda: PolicyController.from_env(_policy(1), env), cases=["rural-ft", "wltc3b-lowhigh-ft"])
    assert [r["case"] for r in res["rows"]] == ["rural-ft", "wltc3b-lowhigh-ft"]
    assert all("error" not in r and r["gap_pct"] > -r["baseline_error_pct"] for r in res["rows"])
    speed = gym.make(dp_hev.gym.ENV_ID, case="rural-ft", control_speed=True)
    res = score(lambda: PolicyController.from_env(_policy(2), speed), cases=["wltc3b-lowhigh-ft"])
    assert "drive cycle: the speed is prescribed" in res["rows"][0]["error"]


@pytest.mark.parametrize("case", ["rural-cvt", "wltc3b-lowhigh-ft"])
@pytest.mark.slow
def test_the_soc_penalty_spread_over_the_stages_gives_the_same_return(case):
    """``soc_penalty_at="stages"`` pays the SoC penalty as a potential's change per stage: every stage's reward
    changes, the episode's return does not (the sum telescopes to the end penalty)."""
    out = {}
    for at in ("end", "stages"):
        env = gym.make(dp_hev.gym.ENV_ID, case=case, soc_penalty_at=at, control_speed=case == "rural-cvt")
        policy = _policy(env.action_space.shape[0])
        obs, _ = env.reset(seed=0)
        rewards, done = [], False
        while not done:
            obs, r, done, _, info = env.step(policy(obs))
            rewards.append(r)
        out[at] = np.array(rewards), info
    (r_end, i_end), (r_st, i_st) = out["end"], out["stages"]
    assert abs(i_end["soc_final"] - 0.65) > 1e-3                  # the policy leaves a SoC deviation to pay for
    assert i_st["soc_final"] == i_end["soc_final"]                 # the same episode
    assert r_st.sum() == pytest.approx(r_end.sum(), rel=1e-12)
    assert np.max(np.abs(r_st[:-1] - r_end[:-1])) > 1e-3 and r_st[-1] != pytest.approx(r_end[-1])
    assert i_end["case"] == case and i_end["baseline_fuel_g"] == pytest.approx(-r_end.sum(), rel=0.5)
    with pytest.raises(ValueError, match="soc_penalty_at 'start': allowed 'end' or 'stages'"):
        gym.make(dp_hev.gym.ENV_ID, case=case, soc_penalty_at="start")
