"""`dp-hev solve` of the rate-limited CVT by relaxation and repair: the text summary names the repair and its
cost in the estimate, and `dp-hev rollout` of the store reproduces the fuel."""

import json

import pytest

from tests.helpers import coarse_grid_file, run_cli


@pytest.mark.slow
def test_solve_text_names_the_repair_and_rollout_reproduces_it(tmp_path):
    grid = coarse_grid_file(tmp_path, "repair", [("speed_step_m_per_s = 1.0", "speed_step_m_per_s = 0.25")],
                            'band_levels = 2\nrate_limit_method = "repair"\n')
    out = tmp_path / "s.zarr"
    proc = run_cli("solve", "straight-1km", "--transmission", "cvt", "--grid", str(grid), "--out", str(out), "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert "plus the rate-limit repair cost" in proc.stdout
    line = next(x for x in proc.stdout.splitlines() if x.strip().startswith("rate limit"))
    assert "relaxation" in line and "repair +" in line and "stages at the limit" in line
    proc = run_cli("rollout", str(out), "--json")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((tmp_path / "s.zarr" / "zarr.json").read_text())["attributes"]["summary"]
    assert abs(json.loads(proc.stdout)["fuel_g"] - summary["fuel_g"]) <= 1e-9 * summary["fuel_g"]
