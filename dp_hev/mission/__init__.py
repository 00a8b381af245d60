"""The drive mission (MODEL.md §2): road centre lines and routes, scenarios (route, speed limit, trip
time, transmission, parameter set) and prescribed drive cycles.

May use ``model`` and ``base``.
"""
