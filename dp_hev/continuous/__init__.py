"""The continuous optimum (CasADi + IPOPT) of the same OCP, the exact-model re-simulation of any
trajectory, and the DP-against-continuous comparison and grid-convergence studies.

May use ``runs`` and everything below.
"""
