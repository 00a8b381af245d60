"""The kernels that evaluate a whole battery-current grid at once (ECMS, the closed loop, the cycle rollout)
against the NumPy twins, their test oracles."""

import numpy as np
import pytest

from dp_hev.model import powertrain_reference as ref
from dp_hev.model.powertrain import battery_alone_currents, split_fuel_currents


@pytest.mark.parametrize("seed", range(6))
def test_split_fuel_and_battery_alone_match_the_twin(c_ft, seed):
    rng = np.random.default_rng(seed)
    ib = np.linspace(1.1 * c_ft.ib_min_A, 1.1 * c_ft.ib_max_A, 301)      # beyond both C-rate limits
    p_lo = rng.uniform(-3e4, 4e4)
    p_hi = p_lo + rng.uniform(0.0, 2e4)
    dt = rng.uniform(0.1, 3.0)
    fuel, pg, ok = split_fuel_currents(ib, 0.65, p_lo, p_hi, dt, c_ft)
    fuel_r, pg_r, ok_r = ref.split_fuel(ib, 0.65, p_lo, p_hi, dt, c_ft)
    np.testing.assert_array_equal(ok, ok_r)
    np.testing.assert_allclose(fuel[ok], fuel_r[ok_r], rtol=1e-12)
    np.testing.assert_allclose(pg[ok], pg_r[ok_r], rtol=1e-12, atol=1e-9)
    assert np.isinf(fuel[~ok]).all()
    np.testing.assert_array_equal(battery_alone_currents(ib, 0.65, p_lo, p_hi, c_ft), ref.battery_alone(ib, 0.65, p_lo, p_hi, c_ft))


@pytest.mark.parametrize("name", ["series-hev", "series-hev-battery-table", "series-hev-engine-map"])
def test_the_grid_kernels_are_the_scalar_kernels_bit_for_bit(name):
    # the grid kernels read the constants once and inline the scalar arithmetic: the same values to the last bit
    # (the rollouts and controllers call them; the golden results depend on it)
    from dp_hev.model.parameters import load_parameters
    from dp_hev.model.powertrain import battery_alone, split_fuel
    c = load_parameters(name).kernel_constants("cvt")
    rng = np.random.default_rng(11)
    ib = np.concatenate([np.linspace(1.1 * c.ib_min_A, 1.1 * c.ib_max_A, 257), [0.0, c.ib_min_A, c.ib_max_A]])
    feasible = []
    for soc in (0.55, 0.6, 0.6512, 0.7):
        p_lo = rng.uniform(-3e4, 3e4)
        p_hi = p_lo + rng.uniform(0.0, 2e4)
        dt = rng.uniform(0.1, 3.0)
        fuel, pg, ok = split_fuel_currents(ib, soc, p_lo, p_hi, dt, c)
        exp = [split_fuel(x, soc, p_lo, p_hi, dt, c) for x in ib]
        assert fuel.tolist() == [e[0] for e in exp] and ok.tolist() == [e[2] for e in exp]
        np.testing.assert_array_equal(pg, [e[1] for e in exp])          # NaN where infeasible, as the scalar's
        assert battery_alone_currents(ib, soc, p_lo, p_hi, c).tolist() == [battery_alone(x, soc, p_lo, p_hi, c)
                                                                              for x in ib]
        feasible.append(ok.mean())
    assert 0.0 < max(feasible) and min(feasible) < 1.0     # feasible and infeasible currents both checked
