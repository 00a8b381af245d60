"""Solved runs as data: self-describing run stores (write, open, roll out again from the store alone), their
export (CSV, Parquet, netCDF, MATLAB; a whole run tree as netCDF-4), the run library that reuses a matching store
instead of solving, and the Dask batch executor.

May use ``analysis`` (the trajectory table, netCDF encoding), ``simulate``, ``dp`` and everything below;
``continuous``, ``validate`` and ``studies`` build on it.
"""
