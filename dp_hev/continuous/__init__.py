"""The continuous optimum (CasADi + IPOPT) of the same OCP, its reference on a mesh of its own refined until
converged, the exact-model re-simulation of any trajectory, and the DP-against-continuous comparison and
grid-convergence studies.

May use ``runs`` and everything below.
"""
