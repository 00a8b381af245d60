"""The drive mission (docs/model.md §2): road centre lines and routes, scenarios (route, speed limit, trip
time, transmission, parameter set) and prescribed drive cycles.

May use ``model`` and ``base``.
"""
