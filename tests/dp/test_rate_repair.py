"""The rate-limited CVT by relaxation and repair (dp_hev.dp.rate_repair): the kernels against their NumPy
twins, the ratio DP against brute force, a ratio-only repair that keeps the relaxation's speeds, currents, SoC and
time, and a repaired solve that obeys the rate limit, accounts for its cost in the error estimate and rolls out from
its store."""

import dataclasses
import itertools

import numpy as np
import pytest

from dp_hev import load_grid, load_scenario, solve
from dp_hev.dp import rate_repair as rr
from dp_hev.dp import rate_repair_reference as rref
from dp_hev.dp.discretisation import discretise
from dp_hev.dp.solver import SolverSettings
from dp_hev.errors import FieldError
from dp_hev.runs.rollout import rollout_store
from dp_hev.runs.store import write_run


def _banded(**kw):
    """A small banded grid (seconds) with the repair."""
    return dataclasses.replace(load_grid("coarse"), name="banded", band_levels=2, speed_step_m_per_s=0.25,
                               ratio_step=0.5, rate_limit_method="repair", **kw)


@pytest.fixture(scope="module")
def straight():
    sc = load_scenario("straight-1km", transmission="cvt")
    g = _banded()
    return sc, g, solve(sc, g, SolverSettings(ratio_mode="state")), solve(sc, g, SolverSettings(ratio_mode="free"))


def test_operating_ratio_costs_match_the_numpy_twin(straight):
    sc, g, _, free = straight
    disc = free.disc
    path = rr.path_from_trajectory(free.trajectory, disc.n_engine)
    nodes = disc.search_ratios
    op = nodes[0] + 0.5 * (nodes[1] - nodes[0]) * np.arange(2 * nodes.size - 1)
    on = np.ones(disc.n_stages)
    on[5:9] = 0.0                                         # engine-stopped stages: the battery covers all or nothing
    # a smaller generator, so that its limit binds at the launch (the branch where the battery covers the excess)
    c = disc.constants._replace(pg_max_W=30e3)
    soc = np.ascontiguousarray(path["soc"][:disc.n_stages])
    lam = rr.charge_value_kg_per_As(disc, path["ib"], soc, on, path["dt"])
    # the generator's fuel for the power Voc x 1 A over 1 s, within the battery's and the DC/DC's losses
    assert 0.5 < lam / (c.voc_V / (c.eta_r * c.fuel_J_per_kg_eff)) < 1.5
    cost, lo, hi, ib = (np.empty((disc.n_stages, op.size)) for _ in range(4))
    rr.operating_ratio_costs(path["v"], path["ib"], soc, on, disc.stage_length_m, disc.curvature_points_per_m, disc.speed_limit_m_per_s,
                             disc.sin_grade, op, c, lam, cost, lo, hi, ib)
    c_ref, lo_ref, hi_ref, ib_ref = rref.operating_ratio_costs(path["v"], path["ib"], soc, on, disc.stage_length_m,
                                                               disc.curvature_points_per_m, disc.speed_limit_m_per_s,
                                                               disc.sin_grade, op, c, lam)
    np.testing.assert_array_equal(np.isfinite(cost), np.isfinite(c_ref))
    assert np.isfinite(cost).mean() > 0.3 and (~np.isfinite(cost)).any()   # both kinds occur
    assert np.isfinite(cost[5:9]).any()                  # a stopped engine: the battery serves some ratios
    fin = np.isfinite(cost)
    np.testing.assert_allclose(cost[fin], c_ref[fin], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(lo[fin], lo_ref[fin], rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(hi[fin], hi_ref[fin], rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(ib[fin], ib_ref[fin], rtol=1e-9, atol=1e-9)
    kept = np.broadcast_to(path["ib"][:, None], cost.shape)
    running = fin & (on[:, None] == 1.0)
    moved = running & (ib != kept)
    assert moved.any() and np.all(ib[moved] > kept[moved])
    np.testing.assert_array_equal(ib[running & ~moved], kept[running & ~moved])


def _random_problem(seed, K=6, n=5):
    rng = np.random.default_rng(seed)
    nodes = 2.0 + 0.5 * np.arange(n)
    cost = rng.uniform(0.0, 1.0, (K, 2 * n - 1))
    cost[rng.uniform(size=cost.shape) < 0.2] = np.inf
    dt = rng.uniform(0.4, 1.6, K)                          # 0 to 3 lattice steps per stage at 1 /s
    return cost, dt, nodes


@pytest.mark.parametrize("seed", range(4))
def test_ratio_path_dp_matches_its_twin_and_brute_force(seed):
    cost, dt, nodes = _random_problem(seed)
    K, n = cost.shape[0], nodes.size
    J = np.empty(n)
    choice = np.empty((K, n), np.int64)
    rr.ratio_path_dp(cost, dt, nodes, 1.0, J, choice)
    J_ref, choice_ref = rref.ratio_path_dp(cost, dt, nodes, 1.0)
    np.testing.assert_array_equal(np.isfinite(J), np.isfinite(J_ref))
    np.testing.assert_allclose(J[np.isfinite(J)], J_ref[np.isfinite(J)], rtol=1e-12)
    # every node path, by brute force: the DP's optimum and its traced path
    paths = np.array(list(itertools.product(range(n), repeat=K + 1)))           # (n**(K+1), K+1)
    ok = np.all(np.abs(np.diff(nodes[paths], axis=1)) <= dt * (1 + 1e-9), axis=1)
    totals = cost[np.arange(K), paths[:, :-1] + paths[:, 1:]].sum(axis=1)
    best = totals[ok].min() if ok.any() else np.inf
    assert J.min() == pytest.approx(best, rel=1e-12) if np.isfinite(best) else not np.isfinite(J).any()
    if np.isfinite(best):
        p = rr.trace_ratio_path(J, choice)
        assert np.all(np.abs(np.diff(nodes[p])) <= dt * (1 + 1e-9))
        assert cost[np.arange(K), p[:-1] + p[1:]].sum() == pytest.approx(best, rel=1e-12)


def test_ratio_repair_keeps_the_relaxation_path_and_obeys_the_rate_limit(straight):
    """The ratio-only repair keeps the relaxation's speeds, currents, SoC and time and moves the ratio at the limit."""
    sc, g, _, free = straight
    disc, tf = free.disc, free.trajectory
    relaxed = rr.path_from_trajectory(tf, disc.n_engine)
    p, info = rr.repair_path(disc, relaxed, disc.search_ratios)
    for name in ("v", "soc", "dt"):
        np.testing.assert_allclose(p[name], relaxed[name], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(p["ib"], relaxed["ib"])
    N = disc.search_ratios[p["ir"]]
    assert np.all(np.abs(np.diff(N)) <= sc.parameters.transmission.cvt_ratio_rate_max_per_s * p["dt"] * (1 + 1e-9))
    np.testing.assert_allclose(p["ratio_op"], 0.5 * (N[:-1] + N[1:]), rtol=1e-12)
    assert info["rate_limited_stages"] > 0
    assert not np.all(np.abs(np.diff(tf.ratio.values)) <= tf.stage_time.values[1:])   # the relaxation broke it


def test_repaired_solve_obeys_the_rate_limit_and_keeps_the_relaxations_bound(straight):
    """The solve's repair (ratio, then speeds and ratio together) keeps the relaxation's SoC path and trip time, obeys
    the rate limit, is no worse than the ratio-only repair, and the bracket keeps the relaxation's lower end."""
    from dp_hev.dp.speed_ratio_repair import TIME_TOLERANCE
    sc, g, sol, free = straight
    s, t, tf = sol.summary, sol.trajectory, free.trajectory
    rl = s["rate_limit"]
    assert rl["method"] == "repair" and s["ratio_mode"] == "state"
    assert rl["relaxation_fuel_g"] == free.summary["fuel_g"]               # the relaxation is the free solve
    assert s["fuel_g"] == pytest.approx(rl["relaxation_fuel_g"] + rl["repair_cost_g"], rel=1e-12)
    # the launch needs a faster ratio change than the limit: the repair costs fuel, and the estimate says so
    assert rl["repair_cost_g"] > 0 and rl["rate_limited_stages"] > 0
    assert s["fuel_g"] <= rl["ratio_repair_fuel_g"] + 1e-9 and len(rl["speed_ratio_rounds"]) >= 1
    assert s["fuel_lower_estimate_g"] == pytest.approx(free.summary["fuel_lower_estimate_g"], rel=1e-12)
    assert s["fuel_error_estimate_g"] == pytest.approx(
        min(s["fuel_g"], s["fuel_at_target_trip_time_g"]) - free.summary["fuel_lower_estimate_g"], rel=1e-12)
    # the charge of every stage is kept: the SoC at every boundary is the relaxation's
    np.testing.assert_allclose(t.soc.values, tf.soc.values, rtol=0, atol=1e-12)
    assert abs(s["trip_time_s"] - free.summary["trip_time_s"]) <= TIME_TOLERANCE * free.summary["trip_time_s"]
    N = t.ratio_node.values
    assert np.all(np.abs(np.diff(N)) <= sc.parameters.transmission.cvt_ratio_rate_max_per_s
                  * t.stage_time.values * (1 + 1e-9))
    np.testing.assert_allclose(t.ratio.values, 0.5 * (N[:-1] + N[1:]), rtol=1e-12)
    tr = sc.parameters.transmission
    assert N.min() >= tr.cvt_ratio_min - 1e-12 and N.max() <= tr.cvt_ratio_max + 1e-12


def test_repaired_store_rolls_out_to_its_fuel(straight, tmp_path):
    sc, g, sol, _ = straight
    path = write_run(tmp_path / "r.zarr", sol)
    traj, summary = rollout_store(path, write=False)
    assert summary["fuel_g"] == pytest.approx(sol.summary["fuel_g"], rel=1e-12)
    np.testing.assert_array_equal(traj.ratio_node.values, sol.trajectory.ratio_node.values)
    assert traj.attrs["ratio_mode"] == "state"


@pytest.mark.slow
def test_an_infeasible_repair_falls_back_to_the_lattice_ratio_state(monkeypatch):
    from dp_hev.dp import refinement

    def fail(*a, **k):
        raise rr.RepairInfeasible("no rate-feasible CVT ratio path (test)")
    monkeypatch.setattr(refinement, "rate_limited_path", fail)
    sc = load_scenario("straight-1km", transmission="cvt")
    s = solve(sc, _banded(), SolverSettings(ratio_mode="state")).summary
    assert s["rate_limit"]["method"] == "lattice" and "test" in s["rate_limit"]["repair_failed"]
    assert [lv["ratio_mode"] for lv in s["banded_levels"]][-1] == "state"


def test_rate_limit_method_is_validated():
    with pytest.raises(FieldError, match="rate_limit_method"):
        _banded().__class__(**{**_banded().to_dict(), "rate_limit_method": "exact"})
    with pytest.raises(FieldError, match="band_levels"):
        dataclasses.replace(load_grid("coarse"), rate_limit_method="repair")
    # the level grids of a repairing grid are plain
    assert _banded().level_grid(1).rate_limit_method == "lattice"
    assert discretise(load_scenario("straight-1km", transmission="cvt"), _banded(), "state").ratio_mode == "state"


@pytest.mark.slow
def test_repair_with_engine_start_stop_restores_the_charge():
    """With start/stop the battery alone serves the stopped stages' repaired ratio; the charge that moves is
    restored in the running stages, so the trip ends at the relaxation's SoC, and the engine states are kept."""
    from dp_hev import load_parameters
    sc = load_scenario("straight-1km", transmission="cvt").with_parameters(load_parameters("series-hev-epower"))
    grid = load_grid("default")        # the small banded grid's trip time jumps across the target here
    sol = solve(sc, grid, SolverSettings(ratio_mode="state"))
    free = solve(sc, grid, SolverSettings(ratio_mode="free"))
    s, t, tf = sol.summary, sol.trajectory, free.trajectory
    assert s["rate_limit"]["method"] == "repair"
    assert (tf.engine_on.values == 0).any()
    np.testing.assert_array_equal(t.engine_on.values, tf.engine_on.values)
    assert s["soc_final"] == pytest.approx(free.summary["soc_final"], abs=1e-12)
    assert s["fuel_g"] == pytest.approx(s["rate_limit"]["relaxation_fuel_g"] + s["rate_limit"]["repair_cost_g"])
    N = t.ratio_node.values
    assert np.all(np.abs(np.diff(N)) <= t.stage_time.values * (1 + 1e-9))
