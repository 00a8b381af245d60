"""dp-hev bench's drive-cycle line: where a cycle solve's time goes (issue #27), from a real solve."""

import pytest

from dp_hev.studies.bench import _cycle_lines, cycle_benchmark


@pytest.mark.slow
def test_the_cycle_benchmark_accounts_for_the_solve_time(tmp_path):
    res = cycle_benchmark(tmp_path, repeat=2)
    ph = res["phases_s"]
    assert set(ph) == {"demand", "backward", "rollout", "trajectory", "estimate_levels"}
    assert all(v >= 0 for v in ph.values())
    # the phases are the solve: nothing outside them but the bookkeeping between the timers
    assert sum(ph.values()) == pytest.approx(res["warm_solve_s"], rel=0.05, abs=5e-3)
    assert res["fuel_g"] == pytest.approx(425.918, abs=5e-3) and res["fuel_error_estimate_g"] <= 0.11
    assert res["fresh_process_wall_s"] > res["fresh_process_solve_s"] > 0
    line = _cycle_lines(res)[0]
    assert "backward" in line and "425.92 +- 0.10 g" in line
