"""The Bellman kernels against their NumPy twins, and the DP against brute-force enumeration."""
import itertools

import numpy as np
import pytest

from dp_hev.dp import bellman as bl
from dp_hev.dp import bellman_reference as blr
from dp_hev.model import powertrain_reference as pref
from dp_hev.dp.backward import stage_table
from dp_hev.dp.discretisation import discretise
from dp_hev.dp.grid import Grid
from dp_hev.mission.scenario import load_scenario


def _random_values(rng, shape, p_inf=0.15):
    v = np.cumsum(rng.random(shape), axis=-1)[..., ::-1] * 0.01
    v[rng.random(shape) < p_inf] = np.inf
    return v


@pytest.fixture(scope="module")
def tiny_disc():
    sc = load_scenario("straight-1km")
    g = Grid("t", distance_step_m=10.0, soc_step=0.0025, speed_step_m_per_s=1.0, ratio_step=2.0,
             ratio_search_step=0.5, battery_current_points=9, rollout_current_points=41)
    return sc, g


@pytest.mark.parametrize("mu", [0.0, 6e-4, -1e-4])
def test_backup_speed_matches_twin(tiny_disc, mu):
    sc, g = tiny_disc
    d = discretise(sc, g)
    t = stage_table(d, 10)
    rng = np.random.default_rng(3)
    vn = _random_values(rng, (d.speeds_m_per_s.size, d.socs.size))
    out = np.empty_like(vn)
    counts = np.zeros(vn.shape[0], np.int64)
    bl.backup_speed(vn, t.code, t.p_lo, t.p_hi, t.dt, t.ib_ev, d.ib_grid_A, d.pb_grid_W, d.battery_nodes, d.soc_step, mu,
                    d.constants, out, counts)
    exp = blr.backup_speed(vn, t.code, t.p_lo, t.p_hi, t.dt, t.ib_ev, d.ib_grid_A, d.socs, mu, d.constants)
    np.testing.assert_array_equal(np.isinf(out), np.isinf(exp))
    fin = np.isfinite(exp)
    np.testing.assert_allclose(out[fin], exp[fin], rtol=1e-13, atol=1e-15)
    assert fin.mean() > 0.3 and counts.sum() > 0
    assert not np.isnan(out).any()


def test_backup_state_matches_twin(tiny_disc):
    sc, g = tiny_disc
    d = discretise(sc.with_transmission("cvt"), g, "state")
    t = stage_table(d, 5)
    rng = np.random.default_rng(4)
    vn = _random_values(rng, (d.ratios.size, d.speeds_m_per_s.size, d.socs.size))
    out = np.empty_like(vn)
    counts = np.zeros(vn.shape[0] * vn.shape[1], np.int64)
    bl.backup_ratio_state(vn, t.code, t.p_lo, t.p_hi, t.dt, t.ib_ev, d.ib_grid_A, d.pb_grid_W, d.battery_nodes, d.soc_step, 4e-4,
                          d.constants, out, counts)
    exp = blr.backup_ratio_state(vn, t.code, t.p_lo, t.p_hi, t.dt, t.ib_ev, d.ib_grid_A, d.socs, 4e-4,
                                 d.constants)
    np.testing.assert_array_equal(np.isinf(out), np.isinf(exp))
    fin = np.isfinite(exp)
    np.testing.assert_allclose(out[fin], exp[fin], rtol=1e-13, atol=1e-15)


def test_infinity_propagates_without_nan(tiny_disc):
    sc, g = tiny_disc
    d = discretise(sc, g)
    t = stage_table(d, 3)
    vn = np.full((d.speeds_m_per_s.size, d.socs.size), np.inf)
    out = np.empty_like(vn)
    bl.backup_speed(vn, t.code, t.p_lo, t.p_hi, t.dt, t.ib_ev, d.ib_grid_A, d.pb_grid_W, d.battery_nodes, d.soc_step, 0.0,
                    d.constants, out, np.zeros(vn.shape[0], np.int64))
    assert np.isposinf(out).all()


def test_terminal_value_is_exact_under_interpolation():
    socs = 0.5 + 0.0025 * np.arange(121)
    v = bl.terminal_value(1, 3, socs, 0.65, 5.0)
    assert np.isinf(v[0, 1:]).all()
    x = np.linspace(0.5, 0.8, 977)
    exact = 5.0 * np.maximum(0, 0.65 - x) + bl.SURPLUS_SLOPE_FRACTION * 5.0 * np.maximum(0, x - 0.65)
    np.testing.assert_allclose(np.interp(x, socs, v[0, 0]), exact, atol=1e-12)
    assert v[0, 0, 60] == 0.0 and socs[60] == 0.65


def _short_straight(tmp_path, length=40.0, limit_kmh=20.0):
    p = tmp_path / "short.toml"
    p.write_text(f'transmission = "ft"\naverage_speed_km_per_h = 10.0\n[route]\nstraight_length_m = {length}\n'
                 f'[speed_limit]\nkm_per_h = {limit_kmh}\n')
    return load_scenario(p)


@pytest.mark.parametrize("mode", ["fixed", "state"])
def test_dp_equals_brute_force_enumeration(tmp_path, mode):
    """With the battery held at zero current the DP over speed (and ratio) is exact: compare it with the
    enumeration of every node sequence."""
    sc = _short_straight(tmp_path)
    if mode == "state":
        sc = sc.with_transmission("cvt")
    g = Grid("bf", distance_step_m=10.0, soc_step=0.05, speed_step_m_per_s=1.0, ratio_step=5.0,
             ratio_search_step=0.5, battery_current_points=2, rollout_current_points=3)
    d = discretise(sc, g, mode)
    c = d.constants
    K, nr, nv = d.n_stages, d.ratios.size, d.speeds_m_per_s.size
    mu = 3e-4
    tables = [stage_table(d, k) for k in range(K)]
    zero = np.zeros(1)
    V = bl.terminal_value(nr, nv, d.socs, float(d.socs[d.soc_index0]), 5.0)
    for k in range(K - 1, -1, -1):
        t = tables[k]
        t.ib_ev[:] = 0.0
        out = np.empty_like(V)
        if mode == "state":
            bl.backup_ratio_state(V, t.code, t.p_lo, t.p_hi, t.dt, t.ib_ev, zero, zero, d.battery_nodes, d.soc_step, mu, c, out,
                                  np.zeros(nr * nv, np.int64))
        else:
            bl.backup_speed(V[0], t.code, t.p_lo, t.p_hi, t.dt, t.ib_ev, zero, zero, d.battery_nodes, d.soc_step, mu, c, out[0],
                            np.zeros(nv, np.int64))
        V = out
    dp = V[:, 0, d.soc_index0].min()

    costs = []
    for t in tables:
        fuel, _, ok = pref.split_fuel(0.0, 0.65, t.p_lo, t.p_hi, t.dt, c)
        cost = np.where((t.code == 0) & ok, fuel + mu * np.nan_to_num(t.dt), np.inf)
        costs.append(cost if mode == "state" else cost[None, :, :, None])

    def step_cost(k, a, i, j, b):
        return costs[k][a, i, j, b]

    best = np.inf
    n_seq = 0
    for speeds in itertools.product(range(nv), repeat=K - 1):
        vs = (0, *speeds, 0)
        for rs in itertools.product(range(nr), repeat=K + 1):
            n_seq += 1
            total = sum(step_cost(k, rs[k], vs[k], vs[k + 1], rs[k + 1]) for k in range(K))
            best = min(best, total)
    assert n_seq >= 125
    assert np.isfinite(best)
    assert dp == pytest.approx(best, rel=1e-12)
