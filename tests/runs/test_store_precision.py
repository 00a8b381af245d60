"""A rollout from a run store reproduces the solve's own rollout exactly: the value functions are stored in
float64 (float32 was measured to move the rural route's fuel by up to 3.4e-4 relative, see dp_hev.runs.store)."""

import numpy as np
import pytest
import zarr

from dp_hev import load_grid, load_scenario, rollout_store, solve, write_run
from dp_hev.dp.solver import SolverSettings

from tests.helpers import rural_segment


@pytest.mark.parametrize("scenario, transmission, mode, grid", [
    ("straight-1km", "ft", "fixed", "coarse"), ("rural-segment", "ft", "fixed", "default"),
    ("straight-1km", "cvt", "free", "coarse"), ("straight-1km", "cvt", "state", "coarse")])
@pytest.mark.slow
def test_store_rolls_out_to_the_same_fuel(tmp_path, scenario, transmission, mode, grid):
    if scenario == "rural-segment":          # a curvy real road on the banded default grid, not the whole route
        scenario = rural_segment(tmp_path)
    sol = solve(load_scenario(scenario, transmission=transmission), load_grid(grid),
                SolverSettings(ratio_mode=mode, error_estimate=False))
    path = write_run(tmp_path / "run.zarr", sol)
    stored = zarr.open_group(path, mode="r")["value_function"]
    assert stored.dtype == np.float64
    np.testing.assert_array_equal(np.asarray(stored[...]), sol.values if mode == "state" else sol.values[:, 0])
    traj, summary = rollout_store(path, write=False)
    assert summary["fuel_g"] == sol.summary["fuel_g"]
    assert summary["trip_time_s"] == sol.summary["trip_time_s"]
    np.testing.assert_array_equal(traj.soc.values, sol.trajectory.soc.values)
