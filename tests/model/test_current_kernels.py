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
