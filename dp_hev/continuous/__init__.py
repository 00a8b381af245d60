"""The continuous optimum (CasADi + IPOPT) of the same OCP, its reference on a mesh of its own refined until
converged, and the DP-against-continuous comparison and grid-convergence studies: the CasADi room (the
exact-model re-simulation it checks its optimum with is :mod:`dp_hev.simulate.resimulate`; ``resimulate`` here
is its 0.3 import path).

May use ``runs`` and everything below.
"""
