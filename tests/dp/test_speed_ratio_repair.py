"""The rate-limit repair in speed and ratio (dp_hev.dp.speed_ratio_repair): its kernels against their NumPy twins,
its DP against brute-force enumeration, and what it guarantees: a rate-feasible path at the relaxation's charges,
no worse than the ratio-only repair it starts from."""

import dataclasses
import itertools

import numpy as np
import pytest

from dp_hev import load_grid, load_scenario, solve
from dp_hev.dp import rate_repair as rr
from dp_hev.dp import speed_ratio_repair as sr
from dp_hev.dp import speed_ratio_repair_reference as sref
from dp_hev.dp.solver import SolverSettings


@pytest.fixture(scope="module")
def relaxed():
    """A free-ratio solve of the straight road on a small banded grid, and its ratio-only repair."""
    sc = load_scenario("straight-1km", transmission="cvt")
    g = dataclasses.replace(load_grid("coarse"), name="banded", band_levels=2, speed_step_m_per_s=0.25,
                            rate_limit_method="repair")
    free = solve(sc, g, SolverSettings(ratio_mode="free"))
    path = rr.path_from_trajectory(free.trajectory, free.disc.n_engine)
    repaired, _ = rr.repair_path(free.disc, path, free.disc.search_ratios)
    return free, repaired


def _windows(disc, path, dv=0.25, half=2, r_half=3):
    pinned = disc.stop_mask.copy()
    pinned[[0, -1]] = True
    v_nodes, v_ok, mid = sr.speed_windows(path["v"], pinned, dv, half, float(disc.speeds_m_per_s[0]))
    nodes = disc.search_ratios
    n_r = 2 * r_half + 1
    r_off = np.clip(path["ir"] - r_half, 0, nodes.size - n_r).astype(np.int64)
    step = nodes[1] - nodes[0]
    return v_nodes, v_ok, mid, r_off, n_r, nodes[0] + (r_off[:-1] + r_off[1:]) * 0.5 * step, 0.5 * step


def test_speed_ratio_costs_match_the_twin(relaxed):
    free, path = relaxed
    disc = free.disc
    v_nodes, v_ok, mid, r_off, n_r, op_base, half = _windows(disc, path)
    K = disc.n_stages
    on = np.ones(K)
    on[3:6] = 0.0                                   # engine-stopped stages: the battery covers the demand
    c = disc.constants._replace(pg_max_W=30e3)      # a generator whose limit binds at the launch
    dq = path["ib"] * path["dt"]
    soc = np.ascontiguousarray(path["soc"][:K])
    lam = rr.charge_value_kg_per_As(disc, path["ib"], soc, on, path["dt"])
    args = (v_nodes, v_ok, dq, soc, on, disc.stage_length_m, disc.curvature_points_per_m, disc.speed_limit_m_per_s,
            disc.sin_grade, op_base, half, 2 * n_r - 1, c, lam)
    fuel, dt = np.empty((K, v_nodes.shape[1], v_nodes.shape[1], 2 * n_r - 1)), np.empty((K,) + v_nodes.shape[1:] * 2)
    sr.speed_ratio_costs(*args, fuel, dt)
    f_ref, dt_ref = sref.speed_ratio_costs(*args)
    np.testing.assert_array_equal(np.isfinite(dt), np.isfinite(dt_ref))
    np.testing.assert_allclose(dt[np.isfinite(dt)], dt_ref[np.isfinite(dt)], rtol=1e-12)
    np.testing.assert_array_equal(np.isfinite(fuel), np.isfinite(f_ref))
    fin = np.isfinite(fuel)
    assert 0.05 < fin.mean() < 0.95                    # both kinds occur
    assert fin[3:6].any()                              # a stopped engine serves some transitions
    np.testing.assert_allclose(fuel[fin], f_ref[fin], rtol=1e-9, atol=1e-12)


def _random_problem(seed, K=4, n_w=3, n_r=3):
    rng = np.random.default_rng(seed)
    fuel = rng.uniform(0.0, 1.0, (K, n_w, n_w, 2 * n_r - 1))
    fuel[rng.uniform(size=fuel.shape) < 0.15] = np.inf
    dt = rng.uniform(0.4, 1.6, (K, n_w, n_w))             # 0 to 3 lattice steps per stage at 1 /s, step 0.5
    dt[rng.uniform(size=dt.shape) < 0.1] = np.nan          # kinematically infeasible
    r_off = rng.integers(0, 3, K + 1).astype(np.int64)
    return fuel, dt, r_off


@pytest.mark.parametrize("seed", range(4))
def test_speed_ratio_dp_matches_its_twin_and_brute_force(seed):
    fuel, dt, r_off = _random_problem(seed)
    K, n_w, n_r, step, rate, mu, start, end = fuel.shape[0], fuel.shape[1], 3, 0.5, 1.0, 0.3, 1, 0
    J = np.empty((K + 1, n_w, n_r))
    choice = np.empty((K, n_w, n_r), np.int64)
    sr.speed_ratio_dp(fuel, dt, r_off, step, rate, mu, end, J, choice)
    J_ref, choice_ref = sref.speed_ratio_dp(fuel, dt, r_off, step, rate, mu, end, n_r)
    np.testing.assert_array_equal(np.isfinite(J), np.isfinite(J_ref))
    np.testing.assert_allclose(J[np.isfinite(J)], J_ref[np.isfinite(J_ref)], rtol=1e-12)
    np.testing.assert_array_equal(choice, choice_ref)

    def total(js, bs):
        out = 0.0
        for k in range(K):
            d = dt[k, js[k], js[k + 1]]
            if not np.isfinite(d) or abs((r_off[k + 1] + bs[k + 1]) - (r_off[k] + bs[k])) * step > rate * d * (1 + 1e-9):
                return np.inf
            out += fuel[k, js[k], js[k + 1], bs[k] + bs[k + 1]] + mu * d
        return out

    best = min((total((start,) + mids + (end,), bs) for mids in itertools.product(range(n_w), repeat=K - 1)
                for bs in itertools.product(range(n_r), repeat=K + 1)), default=np.inf)
    assert J[0, start].min() == pytest.approx(best, rel=1e-12) if np.isfinite(best) else not np.isfinite(J[0, start]).any()
    if np.isfinite(best):
        js, bs = sr.trace_speed_ratio_path(J, choice, start)
        assert js[0] == start and js[-1] == end
        assert total(js, bs) == pytest.approx(best, rel=1e-12)


def test_the_repair_is_rate_feasible_at_the_relaxations_charges_and_no_worse(relaxed):
    free, path = relaxed
    disc = free.disc
    out, info = sr.speed_ratio_repair(disc, path, disc.search_ratios, free.mu)
    assert info["fuel_g"] <= info["fuel_before_g"] + 1e-12 and info["rounds"]
    assert info["fuel_g"] < info["fuel_before_g"] - 1e-3      # the launch re-shaped: it pays off here
    np.testing.assert_allclose(out["ib"] * out["dt"], path["ib"] * path["dt"], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(out["soc"], path["soc"], rtol=0, atol=1e-12)
    assert abs(out["dt"].sum() - path["dt"].sum()) <= sr.TIME_TOLERANCE * path["dt"].sum()
    N = disc.search_ratios[out["ir"]]
    assert np.all(np.abs(np.diff(N)) <= disc.constants.ratio_rate_max_per_s * out["dt"] * (1 + 1e-9))
    assert out["v"][0] == out["v"][-1] == disc.speeds_m_per_s[0]
    assert not np.allclose(out["v"], path["v"])              # the speeds moved, not only the ratio


def test_a_window_whose_charge_cannot_be_restored_leaves_the_ratio_only_path(relaxed, monkeypatch):
    """With start/stop a re-shaped path can move charge in engine-off stages that the running ones cannot restore
    (measured on the rural route with series-hev-epower, where it sent the whole solve to the lattice state, 6 min
    instead of 40 s): that window's round is recorded as failed and the best path so far stands."""
    free, path = relaxed

    def refuse(*args, **kwargs):
        raise rr.RepairInfeasible("the running stages cannot restore the charge")

    monkeypatch.setattr(sr, "restore_charge", refuse)
    # force every candidate to need a restore: a path whose charges the windows' currents cannot meet exactly
    out, info = sr.speed_ratio_repair(free.disc, path, free.disc.search_ratios, free.mu)
    failed = [r for r in info["rounds"] if "failed" in r]
    assert failed and "cannot restore" in failed[0]["failed"]
    assert info["fuel_g"] == pytest.approx(info["fuel_before_g"]) and out is path


def test_finer_rounds_follow_while_a_round_gains_and_stop_when_it_does_not(relaxed, monkeypatch):
    """After the fixed windows the speed step keeps shrinking by FINER_FACTOR while the last round lowered the
    fuel by more than FINER_GAIN_RTOL of it (the repair's own lattice converged, not left at the grid's step), at
    most MAX_FINER_ROUNDS of them, never worse; with the rule off (tolerance infinite) no finer round runs."""
    free, path = relaxed
    disc = free.disc
    dv = float(disc.speeds_m_per_s[1] - disc.speeds_m_per_s[0])
    fixed = [f * dv for f, _ in sr.SPEED_WINDOWS]

    def levels(info):
        """The distinct speed steps of the rounds, in order (a step's re-centrings are one level)."""
        steps = []
        for r in info["rounds"]:
            if "failed" not in r and (not steps or r["speed_step_m_per_s"] != steps[-1]):
                steps.append(r["speed_step_m_per_s"])
        return steps

    _, info = sr.speed_ratio_repair(disc, path, disc.search_ratios, free.mu)
    steps = levels(info)
    assert steps[:len(fixed)] == pytest.approx(fixed)
    finer = steps[len(fixed):]
    assert finer, "the straight's launch gains from a finer speed step than the grid's quarter"
    assert len(finer) <= sr.MAX_FINER_ROUNDS
    np.testing.assert_allclose(np.array(steps[len(fixed) - 1:-1]) / np.array(steps[len(fixed):]), sr.FINER_FACTOR)
    assert info["fuel_g"] <= info["fuel_before_g"] + 1e-12

    monkeypatch.setattr(sr, "FINER_GAIN_RTOL", np.inf)
    _, coarse = sr.speed_ratio_repair(disc, path, disc.search_ratios, free.mu)
    assert levels(coarse) == pytest.approx(fixed)
    assert info["fuel_g"] <= coarse["fuel_g"] + 1e-12           # the finer rounds never make it worse
