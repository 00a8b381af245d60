"""A policy of the Gym environment as a closed-loop controller: what ``dp-hev score`` runs for a trained agent.

A policy trained on ``dp_hev/SeriesHEV-v0`` (:mod:`dp_hev.closed_loop.gym_env`) maps the environment's *scaled*
observation to its *normalised* action; the scored suite (:func:`dp_hev.closed_loop.suite.score`) drives a
:class:`dp_hev.Controller`, which sees the physical :class:`~dp_hev.simulate.protocol.Observation`. Both mappings
live here, once: the environment builds its observations and reads its actions with the same functions, so a
policy scored through :class:`PolicyController` sees, stage by stage, exactly what it saw in training (tested: an
episode of the environment and the scored episode of the same policy burn the same fuel).

No Gymnasium, no learning library here: any object with Stable-Baselines3's ``predict(obs, deterministic=True)``
or any callable ``obs -> action`` is a policy.
"""

from __future__ import annotations

import numpy as np

from ..simulate.protocol import Action, ControllerBase, Observation

__all__ = ["N_STATE", "N_PREVIEW", "scaled_observation", "normalised_to_si", "PolicyController"]

#: Observation entries before the preview: stage fraction, speed, SoC, time used, time left, ratio.
N_STATE = 6
#: Entries per preview stage: speed limit, curvature, sin(grade), reference speed, stop flag.
N_PREVIEW = 5


def scaled_observation(o: Observation, v_scale_m_per_s: float, ratio_max: float, trip_time_s: float,
                       preview_stages: int) -> np.ndarray:
    """The environment's observation vector (unclipped) of a physical observation.

    Parameters
    ----------
    o : Observation
        What the stepper shows at the start of a stage (SI units).
    v_scale_m_per_s : float
        The case's speed scale: its highest reference speed, m/s.
    ratio_max : float
        The highest ratio of the transmission (the FT's own ratio).
    trip_time_s : float
        The mission's trip time ``T``, s.
    preview_stages : int
        ``H``: preview rows kept (the observation's preview may be longer; zero-padded when shorter).

    Returns
    -------
    ndarray (N_STATE + N_PREVIEW * H,)
        Layout of :mod:`dp_hev.closed_loop.gym_env`'s docstring.
    """
    T = trip_time_s
    head = [o.stage / o.n_stages, o.speed_m_per_s / v_scale_m_per_s, o.soc, o.time_s / T, o.time_left_s / T,
            o.ratio / max(ratio_max, 1e-9)]
    p = o.preview
    n = min(p.start_m.size, preview_stages)
    prev = np.zeros((N_PREVIEW, preview_stages))
    prev[0, :n] = np.minimum(p.speed_limit_m_per_s[:n] / v_scale_m_per_s, 2.0)
    prev[1, :n] = p.curvature_per_m[:n] / 0.1
    prev[2, :n] = p.sin_grade[:n]
    prev[3, :n] = p.reference_speed_m_per_s[:n] / v_scale_m_per_s
    prev[4, :n] = p.stop_at_end[:n]
    return np.concatenate([head, prev.ravel()])


def _lin(x: float, lo: float, hi: float) -> float:
    return lo + (float(np.clip(x, -1.0, 1.0)) + 1.0) * 0.5 * (hi - lo)


def normalised_to_si(a, constants, control_speed: bool, control_ratio: bool, transmission: str,
                     ratio_range: tuple[float, float], v_min_m_per_s: float | None = None,
                     speed_limit_m_per_s: float | None = None) -> Action:
    """The physical action of a normalised one (entries in ``[-1, 1]``, clipped).

    ``a[0]`` maps linearly onto the battery-current range ``[ib_min, ib_max]`` (A, ``constants``); with
    ``control_speed`` the next entry onto ``[v_min, speed_limit]`` (m/s, the stage's limit); with ``control_ratio`` the
    last onto ``ratio_range`` (a CVT only; an FT ignores it).
    """
    a = np.asarray(a, float).reshape(-1)
    c = constants
    ib = min(max(_lin(a[0], c.ib_min_A, c.ib_max_A), c.ib_min_A), c.ib_max_A)
    v1 = ratio = None
    i = 1
    if control_speed:
        v1 = _lin(a[i], v_min_m_per_s, speed_limit_m_per_s)
        i += 1
    if control_ratio and transmission == "cvt":
        ratio = _lin(a[i], *ratio_range)
    return Action(battery_current_A=ib, next_speed_m_per_s=v1, ratio=ratio)


class PolicyController(ControllerBase):
    """A policy of the environment as a :class:`dp_hev.Controller` (:meth:`from_env` takes every argument but the
    policy from the training environment).

    Parameters
    ----------
    policy : object with ``predict(obs, deterministic=True) -> (action, state)``, or callable ``obs -> action``
        The trained policy (e.g. a Stable-Baselines3 model); it gets the scaled observation, float32 (N,), and
        returns the normalised action.
    preview_stages : int
        ``H`` the policy was trained with.
    control_speed, control_ratio : bool
        The environment's action layout (:mod:`dp_hev.closed_loop.gym_env`).
    observation_low, observation_high : ndarray (N,), optional
        The training environment's observation bounds: the observation is clipped to them, as the environment
        does (omitted: not clipped).
    """

    def __init__(self, policy, preview_stages: int = 10, control_speed: bool = False, control_ratio: bool = False,
                 observation_low=None, observation_high=None):
        self.policy = policy
        self.H = int(preview_stages)
        self.control_speed, self.control_ratio = bool(control_speed), bool(control_ratio)
        self.low = None if observation_low is None else np.asarray(observation_low, np.float32)
        self.high = None if observation_high is None else np.asarray(observation_high, np.float32)

    @classmethod
    def from_env(cls, policy, env) -> "PolicyController":
        """The controller of ``policy`` with the layout and bounds of its training environment (``env``, wrapped or
        not)."""
        e = env.unwrapped
        return cls(policy, e.H, e.control_speed, e.control_ratio, e.observation_space.low, e.observation_space.high)

    def reset(self, mission) -> None:
        super().reset(mission)
        if self.control_speed and mission.kind != "route":
            raise ValueError(f"case {mission.name!r} is a drive cycle: the speed is prescribed (a policy trained with "
                             f"control_speed=True drives routes only)")
        self.v_scale = float(np.max(mission.reference_speed_m_per_s))
        self.ratio_range = self.model.ratio_range

    def observation_vector(self, obs: Observation) -> np.ndarray:
        """The scaled observation the policy gets (clipped to the training bounds), float32 (N,)."""
        x = scaled_observation(obs, self.v_scale, self.ratio_range[1], self.mission.trip_time_s, self.H)
        if self.low is not None:
            x = np.clip(x, self.low, self.high)
        return x.astype(np.float32)

    def act(self, obs: Observation) -> Action:
        x = self.observation_vector(obs)
        a = self.policy.predict(x, deterministic=True)[0] if hasattr(self.policy, "predict") else self.policy(x)
        limit = float(obs.preview.speed_limit_m_per_s[0]) if self.control_speed else None
        return normalised_to_si(a, self.model.constants, self.control_speed, self.control_ratio,
                                self.mission.transmission, self.ratio_range, self.model.v_min_m_per_s, limit)
