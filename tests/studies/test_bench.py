"""dp-hev bench's drive-cycle line: where a cycle solve's time goes (issue #27), from a real solve."""

import pytest

from dp_hev.studies.bench import _cycle_lines, _length_lines, cycle_benchmark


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


def test_the_long_route_is_the_rural_route_eight_times_without_a_kink_at_the_joins(tmp_path):
    import numpy as np

    from dp_hev.mission.scenario import load_scenario
    from dp_hev.studies.bench import long_route_scenario
    one = load_scenario("rural-6.8km", transmission="ft")
    eight = load_scenario(long_route_scenario(tmp_path, copies=8))
    assert eight.length_m == pytest.approx(8 * one.length_m, rel=2e-3)
    assert eight.average_speed_m_per_s == pytest.approx(one.average_speed_m_per_s)
    # the joins are smooth: no bend sharper than the route's own sharpest (a heading jump would show as a spike)
    k1, k8 = np.abs(one.route.curvature_per_m), np.abs(eight.route.curvature_per_m)
    assert k8.max() <= 1.05 * k1.max()
    # and each copy bends as the route does: the same curvature in the middle of every copy
    for c in range(8):
        mid = (c + 0.5) * one.length_m
        s8 = eight.route.s_m[(eight.route.s_m > mid - 1000) & (eight.route.s_m < mid + 1000)]
        assert np.allclose(np.interp(s8, eight.route.s_m, eight.route.curvature_per_m),
                           np.interp(s8 - c * one.length_m, one.route.s_m, one.route.curvature_per_m), atol=2e-4)


def test_the_length_line_reads_the_ratios():
    line, = _length_lines({"stages": 3351 / 427, "solve_wall_time_s": 62.6 / 12.0, "peak_memory_bytes": 3.07,
                           "store_bytes": 6.5})
    assert "x7.85 stages, solve time x5.22 (0.66 of linear in stages), peak memory x3.07, store x6.50" in line
    assert _length_lines(None) == []


@pytest.mark.slow
def test_an_end_to_end_row_of_a_scenario_file_is_named_by_its_stem(tmp_path):
    from dp_hev.studies.bench import end_to_end
    toml = tmp_path / "short-straight.toml"
    toml.write_text('name = "short"\ntransmission = "ft"\naverage_speed_km_per_h = 40.0\n[route]\n'
                    'straight_length_m = 500.0\n[speed_limit]\nkm_per_h = 80.0\n')
    row, = end_to_end([(str(toml), "ft", "fixed")], tmp_path, grid="coarse")
    assert row["scenario"] == "short-straight" and row["grid"] == "coarse" and row["stages"] > 0
    assert (tmp_path / "short-straight-ft-fixed-coarse.zarr").is_dir() and row["store_bytes"] > 0
    assert row["fuel_error_estimate_g"] is not None


def test_the_cycle_table_lines_name_an_infeasible_case_with_its_reason():
    from dp_hev.studies.bench import _cycle_table_lines
    rows = [{"cycle": "nedc", "transmission": "FT", "infeasible": "cycle nedc: at t = 1102 s the FT car tops out"},
            {"cycle": "nedc", "transmission": "CVT", "duration_s": 1179.0, "distance_m": 11010.0, "fuel_g": 569.96,
             "fuel_error_estimate_g": 0.13, "fuel_economy_km_per_L": 14.49, "warm_solve_s": 0.157}]
    lines = _cycle_table_lines(rows)
    assert "infeasible: cycle nedc: at t = 1102 s" in lines[1]
    assert "569.96 +-  0.13 g" in lines[2] and "solve  0.157 s" in lines[2] and "11.01 km" in lines[2]
    assert _cycle_table_lines(None) == []


@pytest.mark.slow
def test_the_cycle_table_solves_every_shipped_cycle():
    from dp_hev.base.resources import shipped_names
    from dp_hev.studies.bench import cycle_table
    rows = cycle_table(repeat=0)
    assert [(r["cycle"], r["transmission"]) for r in rows] == [(n, t) for n in shipped_names("cycles")
                                                               for t in ("FT", "FT+FW", "CVT")]
    solved = [r for r in rows if "infeasible" not in r]
    assert {r["transmission"] for r in solved} == {"FT+FW", "CVT"}      # every cycle drivable with FW or the CVT
    assert all(r["fuel_error_estimate_g"] < 0.01 * r["fuel_g"] for r in solved)
    cvt = {r["cycle"]: r["fuel_g"] for r in solved if r["transmission"] == "CVT"}
    assert cvt["wltc3b"] == pytest.approx(1210.230673709819, rel=1e-9)   # the cycle record's (docs/performance.md)


@pytest.mark.parametrize("cached", [0, 1, 4, None])
def test_the_cold_start_compiles_into_an_empty_installation_cache_and_else_into_a_private_one(tmp_path, monkeypatch,
                                                                                              cached):
    import dp_hev.studies.bench as bench
    envs = []

    def child(args, env=None):
        envs.append(env)
        return {}, 1.0
    monkeypatch.setattr(bench, "route_kernels_cached", lambda: cached)
    monkeypatch.setattr(bench, "_child", child)
    out = bench.cold_warm(tmp_path)
    assert len(envs) == 2 and envs[0] == envs[1]          # the warm start reads what the cold one compiled
    if cached != 0:
        # a warm (or partly warm, or unreadable) installation cache: an empty private one, so the cold start is cold
        assert out["cache"] == "a private empty one" and envs[0]["NUMBA_CACHE_DIR"].startswith(str(tmp_path))
    else:
        # a fresh one: its own cache, compiled once for the whole bench
        assert out["cache"] == "this installation's (empty)" and "NUMBA_CACHE_DIR" not in envs[0]


@pytest.mark.slow
def test_the_route_kernels_read_as_cached_only_where_they_are(tmp_path):
    import os
    import subprocess
    import sys
    code = "from dp_hev.studies.bench import route_kernels_cached; print(route_kernels_cached())"
    empty = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                           env={**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)})
    assert empty.stdout.strip() == "0"
    from dp_hev.dp.grid import load_grid
    from dp_hev.dp.solver import solve
    from dp_hev.mission.scenario import load_scenario
    from dp_hev.studies.bench import route_kernels_cached
    solve(load_scenario("straight-1km", transmission="ft"), load_grid("coarse"))    # (loads or compiles them)
    assert route_kernels_cached() == 4
