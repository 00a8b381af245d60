"""Every solve carries a discretisation-error estimate (two-grid GCI, dp_hev.dp.error_estimate), and its bracket
holds the continuous optimum of the target trip time solved on meshes of its own (dp_hev.continuous.reference)."""

import dataclasses

import pytest

from dp_hev import load_grid, load_parameters, load_scenario, solve
from dp_hev.continuous.reference import reference_optimum
from dp_hev.dp.cycle_solver import solve_cycle
from dp_hev.dp.error_estimate import SAFETY_FACTOR, two_grid_estimate
from dp_hev.dp.solver import SolverSettings
from dp_hev.mission.drive_cycle import load_cycle

from tests.helpers import rural_segment


def test_two_grid_estimate_moves_both_fuels_to_the_target_trip_time():
    # fine: 100 g at 99 s (1 s early, mu = 2 g/s: worth +2 g at 100 s); coarse: 103 g at 101 s (-2 g)
    fine = {"fuel_g": 100.0, "mu_kg_per_s": 2e-3, "trip_time_s": 99.0}
    coarse = {"fuel_g": 103.0, "mu_kg_per_s": 2e-3, "trip_time_s": 101.0}
    e = two_grid_estimate(fine, coarse, 100.0, "g2")
    assert e["fuel_at_target_trip_time_g"] == pytest.approx(98.0)
    assert e["fuel_coarse_at_target_trip_time_g"] == pytest.approx(105.0)
    assert e["fuel_error_estimate_g"] == pytest.approx(SAFETY_FACTOR * 7.0)
    # the bracket starts below both the fuel at the rolled-out trip time and the fuel moved to the target
    assert e["fuel_lower_estimate_g"] == pytest.approx(min(100.0, 98.0) - 21.0)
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

#: A 1.2 km straight with four stops (the start, the end and every stop pin the speed to v_min: the launches and
#: stops are where the stage length matters most).
STOPS_TOML = ('name = "four-stops"\ntransmission = "ft"\naverage_speed_km_per_h = 30.0\n'
              '[route]\nstraight_length_m = 1200.0\n[speed_limit]\nkm_per_h = 60.0\n'
              + "".join(f"[[stops]]\ndistance_m = {d}\ndwell_s = 5.0\n" for d in (240.0, 480.0, 720.0, 960.0)))


def _reference(sc, sol, mode):
    """The continuous optimum at the target trip time on its own meshes (two are enough to bound it from below with
    the first-order extrapolation); its lower end: the smaller of its finest fuel and its extrapolation."""
    ref = reference_optimum(sc, sol.trajectory, mode, max_meshes=2)
    assert ref.solution.summary["ipopt_status"] == "Solve_Succeeded" and ref.solution.summary["all_constraints_ok"]
    assert ref.solution.summary["trip_time_s"] == pytest.approx(sc.trip_time_s, rel=1e-6)
    return min(ref.fuel_g, ref.extrapolated_fuel_g), ref


def _stops_scenario(tmp_path):
    p = tmp_path / "four-stops.toml"
    p.write_text(STOPS_TOML)
    return load_scenario(p)


@pytest.mark.slow
@pytest.mark.parametrize("scenario, transmission, mode", [CASES[0], CASES[1], ("four-stops", "ft", "fixed")])
def test_coarse_bracket_holds_the_continuous_reference_on_its_own_mesh(scenario, transmission, mode, tmp_path):
    """On the coarse grid the bracket [F - E, F] holds the continuous optimum of the target trip time, solved on
    meshes of its own (not the DP's stages): the estimate covers the stage-length error at launches and stops."""
    sc = _stops_scenario(tmp_path) if scenario == "four-stops" else load_scenario(scenario, transmission=transmission)
    sol = solve(sc, load_grid("coarse"), SolverSettings(ratio_mode=mode))
    s = sol.summary
    low, ref = _reference(sc, sol, mode)
    assert s["fuel_lower_estimate_g"] <= low
    assert s["fuel_at_target_trip_time_g"] >= ref.fuel_g * (1 - 1e-4)   # the DP does not beat the optimum
    assert s["error_estimate_grid"] == "coarse-coarse" and sol.coarse.values is None
    # its coarse level doubled the stage lengths too
    assert sol.disc.stage_length_m.min() < 2.0 and s["stages"] == sol.disc.n_stages


def banded_ci_grid():
    """A CI-sized banded grid on the coarse grid's graded stages: global pass at 1 m/s, two banded levels down to
    0.25 m/s (the default has five, down to 0.03125 m/s)."""
    return dataclasses.replace(load_grid("coarse"), name="coarse-banded", band_levels=2, speed_step_m_per_s=0.25,
                               soc_step=0.000625)


@pytest.mark.slow
@pytest.mark.parametrize("scenario, transmission, mode, method",
                         [CASES[0] + ("lattice",), ("rural-segment", "ft", "fixed", "lattice"), CASES[1] + ("repair",),
                          ("rural-segment", "cvt", "state", "repair")])
def test_banded_bracket_holds_the_continuous_reference_on_its_own_mesh(scenario, transmission, mode, method, tmp_path):
    """The banded solve's bracket (its last two levels, whose stages differ by two as well; with the rate-limit
    repair, plus its cost) holds the mesh-converged continuous optimum of the target trip time, on the straight and
    on a curved real road (the whole rural route's six cases are `dp-hev compare`'s, on the default grid)."""
    path = rural_segment(tmp_path) if scenario == "rural-segment" else scenario
    sc = load_scenario(path, transmission=transmission)
    grid = dataclasses.replace(banded_ci_grid(), rate_limit_method=method)
    sol = solve(sc, grid, SolverSettings(ratio_mode=mode))
    s = sol.summary
    assert s["error_estimate_grid"] == "coarse-banded-L1" and s["band_bound"] is False
    assert (s.get("rate_limit") or {}).get("method", "lattice") == method
    low, ref = _reference(sc, sol, mode)
    assert s["fuel_lower_estimate_g"] <= low
    assert s["fuel_at_target_trip_time_g"] >= ref.fuel_g * (1 - 1e-4)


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
