"""Identical inputs give bit-identical value functions and trajectories, whatever number of threads the Numba
kernels run on."""
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

import pytest
import zarr

#: Both solves of one thread count in one process (NUMBA_NUM_THREADS is read once per process; one process per
#: count, not per solve: each start loads the compiled kernels, ~5 s on the 2-core VM)
_SCRIPT = """
import sys
import numba
from dp_hev import cli
print("threads", numba.get_num_threads(), file=sys.stderr)
for out, extra in ((sys.argv[2], []), (sys.argv[3], ["--transmission", "cvt", "--ratio-mode", "state"])):
    rc = cli.main(["solve", sys.argv[1], "--grid", "coarse", "--out", out, "--quiet", *extra])
    if rc:
        sys.exit(rc)
"""


def _solve(tmp_path, threads, scenario):
    # the test suite's own processes run on their share of the cores (tests/conftest.py): the count is set here
    outs = [tmp_path / f"{kind}-{threads}.zarr" for kind in ("ft", "cvt-state")]
    proc = subprocess.run([sys.executable, "-c", _SCRIPT, scenario, *map(str, outs)], capture_output=True, text=True,
                          env={**os.environ, "NUMBA_NUM_THREADS": str(threads)}, timeout=900)
    assert proc.returncode == 0, proc.stderr
    assert f"threads {threads}" in proc.stderr           # the count the kernels really ran on
    result = []
    for out in outs:
        g = zarr.open_group(out, mode="r")
        result.append((np.asarray(g["value_function"][...]), np.asarray(g["trajectory"]["fuel_mass"][...])))
    return result


@pytest.mark.slow
def test_bit_identical_across_thread_counts(tmp_path):
    # any mission shows it: 150 m of the 300 m fixture (CI time: the rate-limited CVT's lattice takes ~10 s on 300 m)
    text = (Path(__file__).resolve().parents[1] / "data" / "legacy-straight-300m.toml").read_text()
    small = tmp_path / "straight-150m.toml"
    small.write_text(text.replace("straight_length_m = 300.0", "straight_length_m = 150.0")
                     .replace("average_speed_km_per_h = 36.0", "average_speed_km_per_h = 25.0"))
    one, two = _solve(tmp_path, 1, str(small)), _solve(tmp_path, 2, str(small))
    for (v1, f1), (v2, f2) in zip(one, two):
        assert v1.tobytes() == v2.tobytes()
        assert f1.tobytes() == f2.tobytes()
