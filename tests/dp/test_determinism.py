"""Identical inputs give bit-identical value functions and trajectories, whatever number of threads the Numba
kernels run on."""
import os
from pathlib import Path

import numpy as np

import pytest
import zarr

from tests.helpers import run_cli_subprocess


def _solve(tmp_path, threads, scenario, extra=()):
    # a process per thread count: NUMBA_NUM_THREADS is read once per process, and the test suite's own processes
    # run on their share of the cores (tests/conftest.py)
    out = tmp_path / f"{Path(scenario).stem}-{'-'.join(extra)}-{threads}.zarr"
    proc = run_cli_subprocess("solve", scenario, "--grid", "coarse", "--out", str(out), "--quiet", *extra,
                              env={**os.environ, "NUMBA_NUM_THREADS": str(threads)})
    assert proc.returncode == 0, proc.stderr
    g = zarr.open_group(out, mode="r")
    return np.asarray(g["value_function"][...]), np.asarray(g["trajectory"]["fuel_mass"][...])


@pytest.mark.slow
def test_bit_identical_across_thread_counts(tmp_path):
    small = str(Path(__file__).resolve().parents[1] / "data" / "legacy-straight-300m.toml")   # CI time: any mission
    for scenario, extra in ((small, ()), (small, ("--transmission", "cvt", "--ratio-mode", "state"))):
        v1, f1 = _solve(tmp_path, 1, scenario, extra)
        v2, f2 = _solve(tmp_path, 2, scenario, extra)
        assert v1.tobytes() == v2.tobytes()
        assert f1.tobytes() == f2.tobytes()
