"""Identical inputs give bit-identical value functions and trajectories, whatever NUMBA_NUM_THREADS is."""
import os
import subprocess
import sys

import numpy as np

import pytest
import zarr


def _solve(tmp_path, threads, scenario, extra=()):
    out = tmp_path / f"{scenario}-{'-'.join(extra)}-{threads}.zarr"
    env = {**os.environ, "NUMBA_NUM_THREADS": str(threads)}
    proc = subprocess.run([sys.executable, "-m", "dp_hev", "solve", scenario, "--grid", "coarse", "--out", str(out),
                           "--quiet", *extra], capture_output=True, text=True, env=env, timeout=900)
    assert proc.returncode == 0, proc.stderr
    g = zarr.open_group(out, mode="r")
    return np.asarray(g["value_function"][...]), np.asarray(g["trajectory"]["fuel_mass"][...])


@pytest.mark.slow
def test_bit_identical_across_thread_counts(tmp_path):
    for scenario, extra in (("straight-1km", ()), ("straight-1km", ("--transmission", "cvt", "--ratio-mode", "state"))):
        v1, f1 = _solve(tmp_path, 1, scenario, extra)
        v2, f2 = _solve(tmp_path, 2, scenario, extra)
        assert v1.tobytes() == v2.tobytes()
        assert f1.tobytes() == f2.tobytes()
