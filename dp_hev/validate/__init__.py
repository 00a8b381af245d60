"""Judging a controller against the baseline: ``evaluate`` (re-simulation and every violation),
``assert_near_baseline`` and the ``dp_hev_baseline`` pytest fixture (plugin).

May use ``continuous``, ``runs`` and everything below.
"""
