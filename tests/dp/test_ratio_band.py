"""The ratio state's bands (dp_hev.dp.refinement, dp_hev.dp.band): which levels solve the ratio state, the
rate-feasible centre of the first one, and the even window that keeps a ratio path which alternates between
two neighbouring nodes inside it."""

import dataclasses
from pathlib import Path

import numpy as np

import pytest

from dp_hev import load_grid, load_scenario, solve
from dp_hev.dp.band import band_around, binding_boundaries
from dp_hev.dp.refinement import STATE_LEVELS, first_state_level, rate_feasible_ratios
from dp_hev.dp.solver import SolverSettings


def test_rate_feasible_ratios_obey_the_limit_and_keep_a_feasible_path():
    rng = np.random.default_rng(3)
    K = 200
    dt = rng.uniform(0.5, 3.0, K)
    raw = rng.uniform(2.0, 13.0, K + 1)                  # jumps far beyond the rate limit
    out = rate_feasible_ratios(raw, dt, 1.0, 2.13, 12.7)
    assert np.all(np.abs(np.diff(out)) <= dt + 1e-12)
    assert out.min() >= 2.13 and out.max() <= 12.7
    feasible = 6.0 + np.concatenate([[0.0], np.cumsum(0.5 * dt * np.sin(np.arange(K)))])
    np.testing.assert_allclose(rate_feasible_ratios(feasible, dt, 1.0, 2.13, 12.7), feasible, atol=1e-12)


def test_an_alternating_ratio_path_stays_inside_an_even_window():
    nodes = 2.13 + 0.48 * np.arange(23)
    K = 40
    path = np.where(np.arange(K + 1) % 2 == 0, nodes[4], nodes[5])      # N alternates to operate at 4.5
    speeds = np.linspace(0.0, 20.0, 81)
    v = np.full(K + 1, 10.0)
    pinned = np.zeros(K + 1, bool)
    centre = np.full(K + 1, 0.5 * (nodes[4] + nodes[5]))              # the ratio it operates at
    idx = np.rint((path - nodes[0]) / 0.48).astype(np.int64)
    flipped = np.where(idx == 4, 5, 4)                                 # the same pattern, the other phase
    even = band_around(v, speeds, 2, pinned, centre, nodes, 1.5)
    assert even.ratio_count == 4
    np.testing.assert_array_equal(even.ratio_offset, 3)                # nodes 3..6: 4 and 5 are interior
    for r in (idx, flipped):
        assert binding_boundaries(even, np.full(K + 1, 40.0), speeds.size, r, nodes.size)[1].size == 0
    # three nodes centred on the raw path hold it, but the other phase (as the next level may choose) lies
    # on the window's edge at every boundary
    odd = band_around(v, speeds, 2, pinned, path, nodes, 1.0)
    assert binding_boundaries(odd, np.full(K + 1, 40.0), speeds.size, idx, nodes.size)[1].size == 0
    assert binding_boundaries(odd, np.full(K + 1, 40.0), speeds.size, flipped, nodes.size)[1].size == K + 1


def test_first_state_level():
    assert [first_state_level(L) for L in (1, 2, 3, 4, 6)] == [1, 1, 1, 4 - STATE_LEVELS + 1, 6 - STATE_LEVELS + 1]


@pytest.mark.slow
def test_levels_below_the_state_levels_solve_the_free_relaxation():
    """A banded grid of four levels (the default's five, one level less: CI time) with the lattice ratio state on
    the 300 m straight (CI time): free-ratio passes place the speed band, the last STATE_LEVELS levels solve the ratio
    state, no band binds at the end, the estimate is guarded."""
    sc = load_scenario(Path(__file__).resolve().parents[1] / "data" / "legacy-straight-300m.toml", transmission="cvt")
    grid = dataclasses.replace(load_grid("coarse"), name="coarse-banded-4", band_levels=4, speed_step_m_per_s=0.0625,
                               soc_step=0.000625, rate_limit_method="lattice")
    assert grid.band_levels + 1 - STATE_LEVELS == 2          # two free levels: the global pass and one banded
    s = solve(sc, grid, SolverSettings(ratio_mode="state")).summary
    modes = [lv["ratio_mode"] for lv in s["banded_levels"]]
    assert modes == ["free"] * (grid.band_levels + 1 - STATE_LEVELS) + ["state"] * STATE_LEVELS
    assert s["ratio_mode"] == "state" and s["band_bound"] is False
    assert s["fuel_error_estimate_g"] > 0 and s.get("fuel_coarser_at_target_trip_time_g") is not None
    assert "rate_limit" not in s
