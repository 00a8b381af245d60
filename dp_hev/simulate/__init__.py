"""Simulation through the exact model, for anything that is not the DP's own rollout: the stage demand of a
speed profile (``stage_demand``), the re-simulation of any trajectory with its constraint violations
(``resimulate``), and the stage-by-stage stepper with its step interface (``protocol``: observation, action,
mission, the controller protocol; ``stepper``) that closed-loop episodes, the scored suite and the Gym
environment drive, and the fastest profile the road's kinematics allow (``fastest``: the highest average speed a
mission can ask for). The DP's own rollout and its trajectory Dataset are ``dp``'s (``dp.trajectory``, which
``resimulate`` builds its Datasets with too); the NLP (``continuous``) checks its optimum with ``resimulate``.

May use ``dp``, ``mission``, ``model`` and ``base``; ``continuous``, ``validate``, ``closed_loop`` and
``controllers`` build on it.
"""
