"""Closed loop: episodes (a controller driven through the stepper of :mod:`dp_hev.simulate`), the scored suites
(their cases, their baselines of record, their leaderboard, a route distribution drawn from a map, a suite exported
as plain files), the Gym environment. ``protocol`` and ``stepper`` here are the 0.3 import paths of
:mod:`dp_hev.simulate.protocol` and :mod:`dp_hev.simulate.stepper`.

May use ``validate`` and every room below it (the reference controllers in ``controllers`` sit above it).
"""
