"""`dp-hev solve --rtol`: refine until the error estimate meets the tolerance, or stop at a named limit
with one line and the finest level stored."""

import json

import pytest

import dp_hev
from tests.helpers import assert_one_line_error, coarse_grid_file, run_cli


@pytest.mark.slow
def test_rtol_refines_until_the_estimate_meets_it(tmp_path):
    out = tmp_path / "s.zarr"
    proc = run_cli("solve", "straight-1km", "--grid", "coarse", "--rtol", "0.03", "--out", str(out), "--json")
    assert proc.returncode == 0, proc.stderr
    s = json.loads(proc.stdout)
    assert s["rtol_reached"] is True
    assert s["fuel_error_estimate_g"] <= 0.03 * s["fuel_g"]
    levels = s["refinement_levels"]
    assert [lv["grid"] for lv in levels][:2] == ["coarse-coarse", "coarse"] and len(levels) >= 3
    assert levels[-1]["grid"] == s["grid"] and levels[-1]["fuel_error_estimate_g"] == s["fuel_error_estimate_g"]
    assert levels[1]["fuel_error_estimate_g"] > 0.03 * levels[1]["fuel_g"]      # the given grid alone was not enough
    assert dp_hev.open_run(out).attrs["summary"]["grid"] == s["grid"]


@pytest.mark.slow
def test_rtol_time_limit_is_one_line_and_keeps_the_finest_level(tmp_path):
    out = tmp_path / "s.zarr"
    proc = run_cli("solve", "straight-1km", "--grid", "coarse", "--rtol", "1e-4", "--max-time", "1",
                   "--out", str(out))
    assert_one_line_error(proc, "--rtol 0.0001 not reached", "stopped by the time limit", str(out), varies=True)
    assert dp_hev.open_run(out).attrs["summary"]["rtol_reached"] is False


def test_rtol_finest_grid_limit(tmp_path):
    grid = coarse_grid_file(tmp_path, "fine-ratio", [("ratio_step = 1.0", "ratio_step = 0.015")])
    proc = run_cli("solve", "straight-1km", "--grid", str(grid), "--rtol", "1e-4", "--out", str(tmp_path / "s.zarr"))
    assert_one_line_error(proc, "stopped by the finest-grid limit", "ratio_step")


def test_rtol_a_finer_level_found_infeasible_stops_there_and_keeps_the_level_before(tmp_path, monkeypatch):
    """A mission at the edge of what the car can do can fit on one level and not on the next (a bend or a limit
    resolved more closely): the refinement stops at the feasibility limit, naming the level and its reason, and keeps
    the levels before it (measured: rural-6.8km CVT at 65 km/h on default-x4, fastest 64.7 km/h)."""
    from dp_hev.dp import tolerance
    from dp_hev.errors import InfeasibleMissionError

    def infeasible(scenario, grid, *a, **k):
        raise InfeasibleMissionError(f"{scenario.name}: mission infeasible: (a stand-in for the level's own reason)")
    monkeypatch.setattr(tolerance, "with_estimate", infeasible)
    out = tmp_path / "s.zarr"
    proc = run_cli("solve", "straight-1km", "--grid", "coarse", "--rtol", "1e-4", "--out", str(out))
    assert_one_line_error(proc, "stopped by the feasibility limit: on grid coarse-x2 straight-1km: mission infeasible",
                          str(out))
    s = dp_hev.open_run(out).attrs["summary"]
    assert s["rtol_reached"] is False and s["grid"] == "coarse" and s["refinement_stopped_by"] == "feasibility"


def test_rtol_bad_values(tmp_path):
    assert_one_line_error(run_cli("solve", "straight-1km", "--rtol", "0", "--out", str(tmp_path / "a.zarr")),
                          "rtol", "allowed in [1e-06, 0.5]")
    assert_one_line_error(run_cli("solve", "straight-1km", "--rtol", "0.01", "--resume", "--out", str(tmp_path / "b.zarr")),
                          "--resume does not apply with --rtol")


@pytest.mark.slow
def test_rtol_on_a_banded_grid_adds_levels(tmp_path):
    """On a banded grid --rtol deepens the refinement (one more level per step; the global pass stays)."""
    grid, s = _solved_on_a_banded_grid(tmp_path)
    assert s["rtol_reached"] is True and s["fuel_error_estimate_g"] <= 0.01 * s["fuel_g"]
    levels = s["refinement_levels"]
    assert levels[0]["grid"] == "banded" and levels[0]["fuel_error_estimate_g"] > 0.01 * levels[0]["fuel_g"]
    assert len(levels) >= 2 and len(s["banded_levels"]) == len(levels) + 1      # band_levels grew by one each time
    assert s["banded_levels"][0]["speed_step_m_per_s"] == 1.0                    # the global pass stayed
    proc = run_cli("solve", "straight-1km", "--grid", str(grid), "--rtol", "1e-5", "--max-time", "1",
                   "--out", str(tmp_path / "t.zarr"))
    assert_one_line_error(proc, "--rtol 1e-05 not reached", "stopped by the time limit", varies=True)


@pytest.mark.slow
def test_rtol_below_the_rate_limit_repair_cost_stops_at_once(tmp_path):
    """State mode by relaxation and repair: the repair cost is part of the estimate and does not shrink with
    the grid, so a tolerance below it stops at the first level where it exceeds rtol x fuel, saying so in one line.
    (On this coarse grid's first level the repair, on its own finer speeds, beats the relaxation on the grid's
    0.5 m/s speeds, R < 0, so the stop comes at the second level.)"""
    grid = coarse_grid_file(tmp_path, "repair", [("speed_step_m_per_s = 1.0", "speed_step_m_per_s = 0.5")],
                            'band_levels = 1\nrate_limit_method = "repair"\n')
    out = tmp_path / "s.zarr"
    proc = run_cli("solve", "straight-1km", "--transmission", "cvt", "--grid", str(grid), "--rtol", "0.001",
                   "--out", str(out))
    assert_one_line_error(proc, "--rtol 0.001 not reached", "stopped by the repair-cost limit",
                          'rate_limit_method = "lattice"')
    s = dp_hev.open_run(out).attrs["summary"]
    assert s["refinement_stopped_by"] == "repair-cost" and len(s["refinement_levels"]) <= 2
    assert s["rate_limit"]["repair_cost_g"] > 0.001 * s["fuel_g"]


@pytest.mark.slow
def test_rtol_a_banded_level_found_infeasible_tries_its_windows_widened(tmp_path, monkeypatch):
    """A banded level whose nested windows hold it away from the profile the trip needs is solved again with windows
    twice as wide before the mission is called infeasible there, and the levels after it keep them (measured:
    rural-6.8km CVT at 65 km/h, default-x4 infeasible with +-2.5 steps, 246.197 +- 0.476 g with +-5). Here the narrow
    level is made infeasible by a stand-in; the widened one is solved for real."""
    from dp_hev.dp import tolerance
    from dp_hev.errors import InfeasibleMissionError
    real, tried = tolerance.solve_banded, []

    def narrow_fails(scenario, grid, *a, **k):
        tried.append((grid.name, grid.band_half_width_steps, grid.band_max_widenings))
        if grid.name.endswith("-x2"):
            raise InfeasibleMissionError(f"{scenario.name}: mission infeasible: (a stand-in for the windows)")
        return real(scenario, grid, *a, **k)
    monkeypatch.setattr(tolerance, "solve_banded", narrow_fails)
    grid, s = _solved_on_a_banded_grid(tmp_path)
    base = next(t for t in tried if t[0] == "banded")
    assert ("banded-x2", base[1], base[2]) in tried
    assert ("banded-x2-wide", 2 * base[1], min(2 * base[2], 10)) in tried
    names = [lv["grid"] for lv in s["refinement_levels"]]
    assert names[:2] == ["banded", "banded-x2-wide"] and all(n.endswith("-wide") for n in names[1:]), names
    assert s["grid"] == names[-1] and s["rtol_reached"] is True
    assert all(t[0].endswith("-wide") for t in tried[tried.index(("banded-x2", base[1], base[2])) + 1:])
    # both fail: the feasibility limit names the widened level
    monkeypatch.setattr(tolerance, "solve_banded", lambda sc, g, *a, **k: (real if g.name == "banded" else
                        (_ for _ in ()).throw(InfeasibleMissionError(f"{sc.name}: mission infeasible: (stand-in)")))(sc, g, *a, **k))
    proc = run_cli("solve", "straight-1km", "--grid", str(grid), "--rtol", "1e-4", "--out", str(tmp_path / "t.zarr"))
    assert_one_line_error(proc, "stopped by the feasibility limit: on grid banded-x2-wide (the windows of banded-x2 "
                                "widened) straight-1km: mission infeasible")


def _solved_on_a_banded_grid(tmp_path):
    """``solve straight-1km --rtol 0.01`` on a one-level banded coarse grid: (the grid file, the JSON summary)."""
    grid = coarse_grid_file(tmp_path, "banded", [("speed_step_m_per_s = 1.0", "speed_step_m_per_s = 0.5")],
                            "band_levels = 1\n")
    proc = run_cli("solve", "straight-1km", "--grid", str(grid), "--rtol", "0.01", "--out", str(tmp_path / "s.zarr"),
                   "--json")
    assert proc.returncode == 0, proc.stderr
    return grid, json.loads(proc.stdout)
