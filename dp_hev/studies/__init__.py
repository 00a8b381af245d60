"""Studies built from solved runs: the paper reproduction and its figures, sweeps, the benchmark.

May use every room below; only the CLI sits above.
"""
