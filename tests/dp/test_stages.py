"""Graded stages (dp_hev.dp.stages): where the boundaries go, and what the levels and the estimate do with them."""
import dataclasses

import numpy as np
import pytest

from dp_hev import load_grid, load_scenario
from dp_hev.dp.discretisation import discretise, limit_changes
from dp_hev.dp.level import Iterate, search_multiplier
from dp_hev.dp.stages import curve_speed_size, graded_edges


def test_equal_stages_without_grading():
    e = graded_edges(1000.0, 20.0, 0.0, 1.5)
    np.testing.assert_allclose(np.diff(e), 20.0)
    assert e[0] == 0.0 and e[-1] == 1000.0


@pytest.mark.parametrize("growth", [1.5, 2.0])
def test_graded_towards_every_standstill_point(growth):
    """The first stage at each standstill point is the given length, neighbours grow by at most the growth ratio,
    nothing exceeds the cruise stage, and every stop and break is a boundary."""
    stops, breaks = [300.0, 312.0, 700.0], [505.5]
    e = graded_edges(1000.0, 20.0, 0.625, growth, stops, breaks)
    h = np.diff(e)
    for p in [0.0, 1000.0, *stops, *breaks]:
        assert np.min(np.abs(e - p)) < 1e-9
    assert h.max() <= 20.0 + 1e-9 and h.min() > 0.0
    ratio = np.maximum(h[1:] / h[:-1], h[:-1] / h[1:])
    # the largest step ratio is the growth (a break cuts a stage anywhere: its neighbours may differ more)
    cut = np.searchsorted(e, breaks[0])
    ratio[cut - 1] = 1.0
    assert ratio.max() <= growth * 1.05
    for p in [0.0, *stops]:                     # the stage that starts at a standstill point
        k = int(np.argmin(np.abs(e - p)))
        assert h[k] == pytest.approx(0.625, rel=0.05)
    # in cruise between the stops: the cruise length
    assert np.median(h[(e[:-1] > 350) & (e[:-1] < 450)]) == pytest.approx(20.0, rel=0.05)


def test_curve_term_shortens_stages_where_the_curve_speed_changes():
    s = np.linspace(0.0, 400.0, 401)
    theta = np.where((s > 150) & (s < 250), 0.03, 0.0)                 # an arc of 33 m radius
    theta = np.convolve(theta, np.ones(21) / 21, mode="same")          # entered over ~20 m
    size = curve_speed_size(s, theta, 4.0, 22.2, 1.0)
    assert np.isinf(size[:100]).all()                                  # straight: no term
    e = graded_edges(400.0, 20.0, 0.0, 2.0, size_s_m=s, size_m=size)
    h = np.diff(e)
    mid = 0.5 * (e[:-1] + e[1:])
    assert h[(mid > 130) & (mid < 170)].min() < 5.0                      # the curve's entry: short stages
    assert h[mid < 60].min() > 15.0                                      # far from it: cruise stages


def test_discretisation_of_a_graded_grid(tmp_path):
    """Stops sit exactly on boundaries, the limit changes are boundaries, the curvature points bound the stage's
    curvature, and the levels of a banded grid refine the graded part of the stages with the other steps."""
    sc = load_scenario("monaco-stops-3.8km")
    g = load_grid("default")
    d = discretise(sc, g, "fixed")
    assert d.stop_edges.size == 12
    np.testing.assert_allclose(d.edges_m[d.stop_edges], [st.distance_m for st in sc.stops], atol=1e-9)
    for x in limit_changes(sc):
        assert np.min(np.abs(d.edges_m - x)) < 1e-9
    assert d.curvature_points_per_m.shape[1] == int(np.ceil(d.stage_length_m.max() / g.curvature_step_m)) + 1
    np.testing.assert_array_equal(d.curvature_per_m, sc.route.segment_max_abs_curvature(d.edges_m))
    # level L: the grid's stages; L - 1 and below: the graded part twice, then four times as long
    last, before, below = (g.level_grid(g.band_levels - i) for i in range(3))
    assert last.min_distance_step_m == g.min_distance_step_m
    assert before.min_distance_step_m == 2 * g.min_distance_step_m
    assert below.min_distance_step_m == 4 * g.min_distance_step_m == g.level_grid(0).min_distance_step_m
    assert before.distance_step_m == last.distance_step_m == g.distance_step_m      # cruise kept
    assert before.curve_speed_step_m_per_s == 2 * g.curve_speed_step_m_per_s
    n = [discretise(sc, gg, "fixed").n_stages for gg in (last, before, below)]
    assert n[0] > n[1] > n[2]
    # equal stages (the legacy grid) keep their layout at every refinement
    legacy = load_grid("legacy")
    assert not legacy.graded and legacy.refined(2).stages_scaled(0.5) == legacy.refined(2)


def test_a_stop_too_near_the_start_is_refused(tmp_path):
    from dp_hev.errors import InputError
    from dp_hev.mission.scenario import Stop
    sc = dataclasses.replace(load_scenario("straight-1km"), stops=(Stop(6.0, 0.0),))
    with pytest.raises(InputError, match="within half a stage"):
        discretise(sc, load_grid("default"), "fixed")


def _fake_search(times, aim=0.25):
    """search_multiplier on a synthetic trip time T(mu) (a step function: ``times`` is a list of (mu_upper, T))."""
    calls = []

    def f(mu):
        t = next(T for m, T in times if mu <= m)
        calls.append(mu)
        return Iterate(mu, t - 100.0, {}, 0.0)

    class Sc:
        dwell_time_s = 0.0
        name = "synthetic"
        average_speed_m_per_s = 10.0
        length_m = 1000.0
    res = search_multiplier(f, 0.2, 100.0, Sc(), mu0=0.0, slope=-1e3, aim=aim)
    return res, calls


def test_the_search_aims_at_a_share_of_the_tolerance_and_returns_the_faster_side_of_a_jump():
    # smooth T(mu): the result lands within the aim (0.05 s), not just the 0.2 s tolerance
    grid = [(m, 100.0 + 0.3 - 1e3 * m) for m in np.linspace(0.0, 1e-3, 2001)[1:]] + [(np.inf, 99.0)]
    res, _ = _fake_search(grid)
    assert isinstance(res, Iterate) and abs(res.gap_s) <= 0.05
    # T jumps from 100.15 to 99.92 s: both sides within the tolerance but not the aim: the nearer one, evaluated last
    res, calls = _fake_search([(5e-4, 100.15), (np.inf, 99.92)])
    assert isinstance(res, Iterate) and res.gap_s == pytest.approx(-0.08) and calls[-1] == res.mu
    assert calls.count(res.mu) == 2
    # ... and not evaluated again where it already was the last pass (no pass repeated back to back)
    for jump in ([(3e-4, 100.15), (np.inf, 99.92)], [(9e-4, 100.3), (np.inf, 99.9)]):
        res, calls = _fake_search(jump)
        assert isinstance(res, Iterate) and calls[-1] == res.mu
        assert all(a != b for a, b in zip(calls[:-1], calls[1:])), calls
    # T jumps across the whole band (100.5 -> 99.5 s): the pair is returned (the solve then takes the faster side)
    res, _ = _fake_search([(5e-4, 100.5), (np.inf, 99.5)])
    slow, fast = res
    assert slow.gap_s == pytest.approx(0.5) and fast.gap_s == pytest.approx(-0.5)
