"""Value functions are stored as float32: that changes no reported fuel by more than 1e-6 relative
(the rollout from the store against the solve's own float64 rollout), at a quarter of the float64 size."""

import numpy as np
import pytest
import zarr

from dp_hev import load_grid, load_scenario, rollout_store, solve, write_run
from dp_hev.dp.solver import SolverSettings
from dp_hev.runs.store import VALUE_DTYPE


@pytest.mark.parametrize("scenario, transmission, mode", [
    ("straight-1km", "ft", "fixed"), ("rural-6.8km", "ft", "fixed"), ("straight-1km", "cvt", "free"),
    ("straight-1km", "cvt", "state")])
def test_float32_store_rolls_out_to_the_same_fuel(tmp_path, scenario, transmission, mode):
    sol = solve(load_scenario(scenario, transmission=transmission), load_grid("coarse"),
                SolverSettings(ratio_mode=mode, error_estimate=False))
    path = write_run(tmp_path / "run.zarr", sol)
    arr = zarr.open_group(path, mode="r")["value_function"]
    assert arr.dtype == np.dtype(VALUE_DTYPE) == np.float32
    traj, summary = rollout_store(path, write=False)
    assert summary["fuel_g"] == pytest.approx(sol.summary["fuel_g"], rel=1e-6)
    assert summary["trip_time_s"] == pytest.approx(sol.summary["trip_time_s"], rel=1e-6)
    assert summary["soc_final"] == pytest.approx(sol.summary["soc_final"], abs=1e-7)
