"""The powertrain model (docs/model.md §1): named parameter sets, the Numba powertrain kernels beside their
NumPy twins, and the PMS motor efficiency map.

May use ``base``. Knows nothing of roads, missions or the DP.
"""
