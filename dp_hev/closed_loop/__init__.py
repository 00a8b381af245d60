"""Closed loop: the controller protocol, stage-by-stage simulation, episodes, the scored suite, the Gym env.

May use ``validate`` and every room below it (the reference controllers in ``controllers`` sit above it).
"""
