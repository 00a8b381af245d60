"""Solved runs as data: self-describing run stores (write, open, roll out again from the store alone),
the run library that reuses a matching store instead of solving, and the Dask batch executor.

May use ``dp`` and everything below (it imports nothing from ``analysis``, which sits below it in the layers);
``continuous``, ``validate`` and ``studies`` build on it.
"""
