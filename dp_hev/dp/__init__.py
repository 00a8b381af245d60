"""The dynamic programme (MODEL.md §3): grids, graded stages and discretisation, stage tables, Bellman kernels (each
beside its NumPy twin), backward pass, multiplier search, bands and multi-level refinement, rollout,
checkpoints, trajectories, drive cycles.

May use ``mission``, ``model`` and ``base``; writes no stores (that is ``runs``).
"""
