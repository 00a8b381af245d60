"""Multi-level (banded) refinement (dp_hev.dp.band, dp_hev.dp.refinement): a band is a restriction of the
lattice, so it can only raise the value; where it contains the lattice's optimum it changes nothing; where it
covers the whole lattice the banded solve *is* the full-grid DP; a band that binds is detected and widened."""

import dataclasses

import numpy as np
import pytest

from dp_hev import load_grid, load_scenario, solve
from dp_hev.dp.backward import backward_pass
from dp_hev.dp.band import Band, band_around, binding_boundaries
from dp_hev.dp.discretisation import discretise
from dp_hev.dp.level import solve_level
from dp_hev.dp.paths import path_fuel_kg, rollout_path_arrays
from dp_hev.dp.settings import SolverSettings
from dp_hev.runs.rollout import rollout_store
from dp_hev.runs.store import write_run


def _lattice(scenario="straight-1km", transmission="ft", mode=None, speed_step=0.5):
    sc = load_scenario(scenario, transmission=transmission)
    g = dataclasses.replace(load_grid("coarse"), name="lattice", speed_step_m_per_s=speed_step)
    return sc, g, discretise(sc, g, mode)


def _pinned(disc):
    p = disc.stop_mask.copy()
    p[[0, -1]] = True
    return p


def _start_value(disc, mu):
    V, _ = backward_pass(disc, mu, 5.0)
    return V, float(V[0, :, 0, disc.soc_index0].min())


@pytest.mark.parametrize("transmission, mode", [("ft", "fixed"), ("cvt", "state")])
@pytest.mark.slow
def test_band_is_a_restriction_and_exact_around_the_optimum(transmission, mode):
    sc, g, full = _lattice(transmission=transmission, mode=mode)
    mu = 4.5e-4
    V, v0 = _start_value(full, mu)
    path, done = rollout_path_arrays(full, V, np.full(full.n_stages, mu))
    assert done == full.n_stages
    ratio_path = full.ratios[path["ir"]] if mode == "state" else None
    ratios = full.ratios if mode == "state" else None
    # a wide band around the lattice's own optimum: the same optimum, the same rolled-out path. (Not exactly
    # the same value: V_0 also depends, through the SoC interpolation, on the optimal paths from neighbouring
    # SoC nodes, which may leave a band; measured 7e-16 (FT) and 4e-11 (CVT) relative with these windows,
    # 4e-8 and 5e-6 with +-6 speed nodes)
    wide = dataclasses.replace(full, band=band_around(path["v"], full.speeds_m_per_s, 10, _pinned(full),
                                                      ratio_path, ratios, 6))
    assert wide.n_speed_window < full.speeds_m_per_s.size and np.any(wide.band.speed_offset > 0)
    Vw, v0w = _start_value(wide, mu)
    assert v0 * (1 - 1e-15) <= v0w <= v0 * (1 + 1e-9)
    pw, _ = rollout_path_arrays(wide, Vw, np.full(full.n_stages, mu))
    np.testing.assert_allclose(pw["v"], path["v"], atol=1e-12)
    assert path_fuel_kg(wide, pw) == pytest.approx(path_fuel_kg(full, path), rel=1e-12)
    # a narrow band around a displaced path: a restriction can only raise the optimum
    shifted = np.where(_pinned(full), path["v"], path["v"] + 2.0)
    narrow = dataclasses.replace(full, band=band_around(shifted, full.speeds_m_per_s, 1, _pinned(full),
                                                        ratio_path, ratios, 1))
    _, v0n = _start_value(narrow, mu)
    assert v0n > v0 * (1 + 1e-6)


def test_band_covering_the_lattice_is_the_full_grid_dp():
    """The acceptance case: with a band as wide as the lattice the refined solve equals the full-grid DP."""
    sc, g, full = _lattice()
    cover = dataclasses.replace(full, band=band_around(np.full(full.n_stages + 1, 5.0), full.speeds_m_per_s,
                                                       full.speeds_m_per_s.size, _pinned(full)))
    assert cover.n_speed_window == full.speeds_m_per_s.size
    settings = SolverSettings(error_estimate=False)
    a = solve_level(sc, g, settings, False, None, (4.5e-4, None), disc=full)
    b = solve_level(sc, g, settings, False, None, (4.5e-4, None), disc=cover)
    np.testing.assert_array_equal(a.values, b.values)
    assert a.summary["fuel_g"] == b.summary["fuel_g"] and a.mu == b.mu
    # and solve() on a banded grid whose bands cover every level's lattice: its finest level is the plain DP
    # of the finest lattice at the multiplier it found (same value functions, same rolled-out fuel)
    banded = dataclasses.replace(g, name="banded", band_levels=1, band_half_width_steps=50.0)
    sol = solve(sc, banded)
    lv = sol.summary["banded_levels"]
    assert [x["speed_nodes_per_boundary"] for x in lv] == [discretise(sc, banded.level_grid(0)).speeds_m_per_s.size,
                                                          full.speeds_m_per_s.size]
    assert lv[1]["transition_fraction_kept"] == 1.0
    finest = discretise(sc, banded.level_grid(1))      # the finest level's lattice (and its rollout settings)
    V, _ = backward_pass(finest, sol.mu, settings.terminal_penalty_kg)
    np.testing.assert_array_equal(sol.values, V)
    path, _ = rollout_path_arrays(finest, V, np.full(finest.n_stages, sol.mu))
    assert path_fuel_kg(finest, path) * 1e3 == pytest.approx(sol.summary["fuel_g"], rel=1e-12)


def test_binding_is_detected_and_widening_removes_it():
    sc, g, full = _lattice()
    n = full.speeds_m_per_s.size
    K = full.n_stages
    band = Band(np.full(K + 1, 4, np.int64), 5, np.zeros(K + 1, np.int64), 1)
    idx = np.full(K + 1, 6.0)                 # in the middle of window [4, 8]
    assert binding_boundaries(band, idx, n)[0].size == 0
    idx[3] = 4.5                               # within one node of the lower edge (not the lattice's)
    idx[7] = 7.2                               # ... of the upper edge
    np.testing.assert_array_equal(binding_boundaries(band, idx, n)[0], [3, 7])
    lattice_edge = Band(np.zeros(K + 1, np.int64), 5, np.zeros(K + 1, np.int64), 1)
    assert binding_boundaries(lattice_edge, np.full(K + 1, 0.0), n)[0].size == 0   # v_min is the lattice's edge
    # a solve whose first band is far too narrow re-centres/widens until nothing binds, and records it
    narrow = dataclasses.replace(g, name="narrow", band_levels=2, speed_step_m_per_s=0.25, band_half_width_steps=0.5,
                                 band_max_widenings=6)
    s = solve(sc, narrow).summary
    assert s["band_widenings"] >= 1 and s["band_bound"] is False
    assert any(h["speed_bound_at"] > 0 for h in s["band_widening_history"])
    # with no widening allowed the same band stays bound, and the summary says so
    stuck = dataclasses.replace(narrow, band_max_widenings=0)
    assert solve(sc, stuck).summary["band_bound"] is True


@pytest.mark.slow
def test_banded_store_rolls_out_to_its_fuel(tmp_path):
    sc = load_scenario("straight-1km", transmission="cvt")
    grid = dataclasses.replace(load_grid("coarse"), name="banded", band_levels=2, speed_step_m_per_s=0.25,
                               ratio_step=0.5)
    sol = solve(sc, grid, SolverSettings(ratio_mode="state"))
    assert sol.disc.band is not None and sol.values.shape[1:3] == (sol.disc.n_ratio_window, sol.disc.n_speed_window)
    s = sol.summary
    assert s["fuel_error_estimate_g"] is not None and s["error_estimate_grid"] == "banded-L1"
    assert [lv["ratio_mode"] for lv in s["banded_levels"]] == ["free", "state", "state"]
    path = write_run(tmp_path / "b.zarr", sol)
    traj, summary = rollout_store(path, write=False)
    assert summary["fuel_g"] == pytest.approx(s["fuel_g"], rel=1e-12)
    np.testing.assert_array_equal(traj.ratio_node.values, sol.trajectory.ratio_node.values)


def _banded_straight():
    sc = load_scenario("straight-1km", transmission="ft")
    g = dataclasses.replace(load_grid("coarse"), name="banded", speed_step_m_per_s=0.5, band_levels=1)
    return sc, g


@pytest.mark.slow
def test_a_level_whose_windows_cannot_meet_the_trip_time_is_solved_again_with_them_widened(monkeypatch):
    """A banded level whose windows hold it away from the profile the trip needs (the level before met it) is solved
    again with both windows doubled before the mission is called infeasible (measured: rural-6.8km CVT at 65 km/h,
    default-x4's narrow windows). Here a stand-in makes the first try of level 1 miss the trip time; the widened try
    is solved for real."""
    from dp_hev.dp import refinement
    from dp_hev.errors import InfeasibleMissionError
    real, windows = refinement.solve_level, []

    def first_try_misses(scenario, g, settings, *a, disc=None, **k):
        if disc is not None and disc.band is not None:
            windows.append(disc.band.speed_count)
            if len(windows) == 1:
                raise InfeasibleMissionError(f"{scenario.name}: mission infeasible: (a stand-in for the windows)")
        return real(scenario, g, settings, *a, disc=disc, **k)
    monkeypatch.setattr(refinement, "solve_level", first_try_misses)
    sc, g = _banded_straight()
    sol = solve(sc, g)
    assert len(windows) >= 2 and windows[1] > windows[0]                   # the same level, its window wider
    hist = sol.summary["band_widening_history"]
    assert hist[0]["level"] == 1 and hist[0]["trip_time_unreachable"] is True
    assert sol.summary["banded_levels"][1]["band_widenings"] >= 1
    assert abs(sol.summary["trip_time_s"] - sc.trip_time_s) <= 0.01 * sc.trip_time_s

    # a level that misses it however wide (within TRIP_TIME_WIDENINGS): the mission is infeasible there
    windows.clear()
    monkeypatch.setattr(refinement, "solve_level", lambda scenario, g, settings, *a, disc=None, **k: (
        windows.append(disc.band.speed_count) or (_ for _ in ()).throw(InfeasibleMissionError("stand-in")))
        if disc is not None and disc.band is not None else real(scenario, g, settings, *a, disc=disc, **k))
    with pytest.raises(InfeasibleMissionError, match="stand-in"):
        solve(sc, g)
    assert len(windows) == 1 + refinement.TRIP_TIME_WIDENINGS
