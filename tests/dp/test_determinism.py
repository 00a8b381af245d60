"""Identical inputs give bit-identical value functions and trajectories, whatever number of threads the Numba
kernels run on."""
from pathlib import Path

import numba
import numpy as np

import pytest
import zarr

from tests.helpers import run_cli


def _solve(tmp_path, threads, scenario, extra=()):
    # numba.set_num_threads changes the threads the parallel kernels split their loops over, as NUMBA_NUM_THREADS
    # does for a new process (whose start-up and imports a subprocess per solve would add)
    out = tmp_path / f"{Path(scenario).stem}-{'-'.join(extra)}-{threads}.zarr"
    before = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        proc = run_cli("solve", scenario, "--grid", "coarse", "--out", str(out), "--quiet", *extra)
        assert numba.get_num_threads() == threads
    finally:
        numba.set_num_threads(before)
    assert proc.returncode == 0, proc.stderr
    g = zarr.open_group(out, mode="r")
    return np.asarray(g["value_function"][...]), np.asarray(g["trajectory"]["fuel_mass"][...])


@pytest.mark.slow
@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="one Numba thread on this machine")
def test_bit_identical_across_thread_counts(tmp_path):
    small = str(Path(__file__).resolve().parents[1] / "data" / "legacy-straight-300m.toml")   # CI time: any mission
    for scenario, extra in ((small, ()), (small, ("--transmission", "cvt", "--ratio-mode", "state"))):
        v1, f1 = _solve(tmp_path, 1, scenario, extra)
        v2, f2 = _solve(tmp_path, 2, scenario, extra)
        assert v1.tobytes() == v2.tobytes()
        assert f1.tobytes() == f2.tobytes()
