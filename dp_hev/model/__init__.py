"""The powertrain model (docs/model.md §1, §7, §8, §9): named parameter sets and their component maps
(engine-generator tables and fuel or BSFC maps, the traction motor as a map, the battery as tables over SoC), the
Numba powertrain kernels beside their NumPy twins, the FASTSim importer and the motor efficiency map.

May use ``base``. Knows nothing of roads, missions or the DP.
"""
