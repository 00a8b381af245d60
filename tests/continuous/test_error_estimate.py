"""Every solve carries a discretisation-error estimate (two-grid GCI, dp_hev.dp.error_estimate), and on
the four `dp-hev compare` cases the measured gap to the continuous optimum lies inside it."""

import dataclasses

import pytest

from dp_hev import load_grid, load_parameters, load_scenario, solve
from dp_hev.continuous.nlp import solve_continuous
from dp_hev.dp.cycle_solver import solve_cycle
from dp_hev.dp.discretisation import discretise
from dp_hev.dp.error_estimate import SAFETY_FACTOR, two_grid_estimate
from dp_hev.dp.solver import SolverSettings
from dp_hev.mission.drive_cycle import load_cycle


def test_two_grid_estimate_moves_both_fuels_to_the_target_trip_time():
    # fine: 100 g at 99 s (1 s early, mu = 2 g/s: worth +2 g at 100 s); coarse: 103 g at 101 s (-2 g)
    fine = {"fuel_g": 100.0, "mu_kg_per_s": 2e-3, "trip_time_s": 99.0}
    coarse = {"fuel_g": 103.0, "mu_kg_per_s": 2e-3, "trip_time_s": 101.0}
    e = two_grid_estimate(fine, coarse, 100.0, "g2")
    assert e["fuel_at_target_trip_time_g"] == pytest.approx(98.0)
    assert e["fuel_coarse_at_target_trip_time_g"] == pytest.approx(105.0)
    assert e["fuel_error_estimate_g"] == pytest.approx(SAFETY_FACTOR * 7.0)
    assert e["fuel_lower_estimate_g"] == pytest.approx(100.0 - 21.0)
    assert e["fuel_extrapolated_g"] == pytest.approx(98.0 - 7.0)
    # a drive cycle (no trip-time multiplier): fuels as they are
    e = two_grid_estimate({"fuel_g": 10.0}, {"fuel_g": 10.5}, None, "g2")
    assert e["fuel_error_estimate_g"] == pytest.approx(1.5)
    # a third level guards against a last difference small by chance: at first order the 4h -> 2h difference
    # (here 2 g) predicts 1 g for 2h -> h, more than the 0.5 g seen
    e = two_grid_estimate({"fuel_g": 10.0}, {"fuel_g": 10.5}, None, "g2", coarser={"fuel_g": 12.5})
    assert e["fuel_error_estimate_g"] == pytest.approx(SAFETY_FACTOR * 1.0)
    assert e["fuel_coarser_at_target_trip_time_g"] == 12.5 and "max" in e["error_estimate_method"]
    e = two_grid_estimate({"fuel_g": 10.0}, {"fuel_g": 10.5}, None, "g2", coarser={"fuel_g": 10.8})
    assert e["fuel_error_estimate_g"] == pytest.approx(1.5)      # the last pair dominates


CASES = [("straight-1km", "ft", "fixed"), ("straight-1km", "cvt", "state"),
         ("rural-6.8km", "ft", "fixed"), ("rural-6.8km", "cvt", "state")]


@pytest.mark.slow
@pytest.mark.parametrize("scenario, transmission, mode", CASES)
def test_estimate_brackets_the_gap_to_the_continuous_optimum(scenario, transmission, mode):
    sc = load_scenario(scenario, transmission=transmission)
    sol = solve(sc, load_grid("coarse"), SolverSettings(ratio_mode=mode))
    s = sol.summary
    cs = solve_continuous(sc, sol.disc, sol.trajectory, trip_time_s=s["trip_time_s"], soc_final=s["soc_final"])
    assert cs.summary["ipopt_status"] == "Solve_Succeeded" and cs.summary["all_constraints_ok"]
    gap = s["fuel_g"] - cs.summary["fuel_g"]
    assert gap > 0                                   # the DP is above the continuous optimum ...
    assert gap <= s["fuel_error_estimate_g"]          # ... by no more than its estimate says
    assert s["fuel_lower_estimate_g"] <= cs.summary["fuel_g"] <= s["fuel_g"]
    assert s["error_estimate_grid"] == "coarse-coarse" and sol.coarse.values is None


def banded_ci_grid():
    """A CI-sized banded grid: global pass at 1 m/s, two banded levels down to 0.25 m/s (the default has four,
    down to 0.0625 m/s)."""
    return dataclasses.replace(load_grid("coarse"), name="coarse-banded", band_levels=2, speed_step_m_per_s=0.25,
                               soc_step=0.000625)


@pytest.mark.slow
@pytest.mark.parametrize("scenario, transmission, mode, method",
                         [c + ("lattice",) for c in CASES] + [c + ("repair",) for c in CASES if c[2] == "state"])
def test_banded_estimate_brackets_the_gap_to_the_continuous_optimum(scenario, transmission, mode, method):
    """The banded solve's estimate (its last two levels; with the rate-limit repair, plus its cost) contains the
    measured gap on the four compare cases."""
    sc = load_scenario(scenario, transmission=transmission)
    grid = dataclasses.replace(banded_ci_grid(), rate_limit_method=method)
    sol = solve(sc, grid, SolverSettings(ratio_mode=mode))
    s = sol.summary
    assert s["error_estimate_grid"] == "coarse-banded-L1" and s["band_bound"] is False
    assert (s.get("rate_limit") or {}).get("method", "lattice") == method
    # the continuous problem of the mode (a repaired solve keeps its free-ratio relaxation's discretisation)
    cs = solve_continuous(sc, discretise(sc, grid, mode), sol.trajectory, trip_time_s=s["trip_time_s"],
                          soc_final=s["soc_final"])
    assert cs.summary["ipopt_status"] == "Solve_Succeeded" and cs.summary["all_constraints_ok"]
    gap = s["fuel_g"] - cs.summary["fuel_g"]
    assert 0 < gap <= s["fuel_error_estimate_g"]
    assert s["fuel_lower_estimate_g"] <= cs.summary["fuel_g"] <= s["fuel_g"]


def test_no_coarse_level_gives_a_note_not_a_failure():
    # the FT does not use the ratio step; doubled it leaves its range, so there is no coarse level
    grid = dataclasses.replace(load_grid("coarse"), name="wide", ratio_step=3.0)
    sol = solve(load_scenario("straight-1km"), grid)
    assert sol.summary["fuel_error_estimate_g"] is None
    assert "ratio_step" in sol.summary["error_estimate_note"]
    off = solve(load_scenario("straight-1km"), load_grid("coarse"), SolverSettings(error_estimate=False))
    assert off.summary["fuel_error_estimate_g"] is None and "disabled" in off.summary["error_estimate_note"]
    assert off.coarse is None


def test_drive_cycle_solves_carry_the_estimate():
    cyc = load_cycle("nedc").until(200.0)
    sol = solve_cycle(cyc, load_parameters("series-hev"), "cvt", load_grid("coarse"))
    s = sol.summary
    assert s["fuel_error_estimate_g"] >= 0 and s["fuel_lower_estimate_g"] <= s["fuel_g"]
    assert s["error_estimate_grid"] == "coarse-coarse"
