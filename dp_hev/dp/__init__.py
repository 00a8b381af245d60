"""The dynamic programme (docs/model.md §3): grids, graded stages and discretisation, stage tables, Bellman kernels (each
beside its NumPy twin, the twins test oracles only), backward pass, one level's multiplier search (``level``),
plain grids (``plain``), bands and multi-level refinement (``refinement``), solve-to-tolerance (``tolerance``),
the infeasibility diagnosis (``diagnosis``), rollout, trajectories, drive cycles; ``solver`` is the entry point.

May use ``mission``, ``model`` and ``base``. Its one store is a long solve's checkpoint (``checkpoint``, a Zarr
store beside the run store, removed once the run is written); run stores are ``runs``'.
"""
