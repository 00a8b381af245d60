"""The Gymnasium face of dp_hev: ``import dp_hev.gym`` registers ``dp_hev/SeriesHEV-v0``.

::

    import gymnasium as gym
    import dp_hev.gym  # noqa: F401  (registers the environment)
    env = gym.make("dp_hev/SeriesHEV-v0", case="rural-ft")   # the shipped baseline of record: nothing solved

The environment is :class:`dp_hev.closed_loop.gym_env.SeriesHevEnv` (its docstring states the spaces and the
reward).
"""

import gymnasium as _gym

from .closed_loop.gym_env import SeriesHevEnv

__all__ = ["SeriesHevEnv", "ENV_ID"]

ENV_ID = "dp_hev/SeriesHEV-v0"

if ENV_ID not in _gym.registry:
    _gym.register(id=ENV_ID, entry_point="dp_hev.closed_loop.gym_env:SeriesHevEnv")
