"""Closed loop: episodes (a controller driven through the stepper of :mod:`dp_hev.simulate`), the scored suite
and its leaderboard, the Gym environment. ``protocol`` and ``stepper`` here are the 0.3 import paths of
:mod:`dp_hev.simulate.protocol` and :mod:`dp_hev.simulate.stepper`.

May use ``validate`` and every room below it (the reference controllers in ``controllers`` sit above it).
"""
