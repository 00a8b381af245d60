import os
import tempfile

import pytest

from dp_hev.model.parameters import load_parameters

# The dp_hev_baseline fixture (dp_hev's own pytest plugin) caches baselines here, not in the checkout.
os.environ.setdefault("DP_HEV_BASELINE_CACHE", tempfile.mkdtemp(prefix="dp_hev_baselines_"))


@pytest.fixture(scope="session")
def params():
    return load_parameters()


@pytest.fixture(scope="session")
def c_ft(params):
    return params.kernel_constants("ft")


@pytest.fixture(scope="session")
def c_hand(params):
    """FT kernel constants with round motor/wheel values (Rm = 0.05 ohm, rw = 0.30 m) that the
    hand-computed expectations in test_powertrain use, independent of the shipped calibration."""
    return params.replace(**{"motor.resistance_ohm": 0.05, "vehicle.wheel_radius_m": 0.30}).kernel_constants("ft")


@pytest.fixture(scope="session")
def c_cvt(params):
    return params.kernel_constants("cvt")


def pytest_collection_modifyitems(config, items):
    """The notebooks (collected by nbmake from notebooks/) are their own tier: ``-m notebook`` runs them, and
    they are ``slow`` too, so the fast tier ``-m "not slow"`` leaves them out (notebook 01 alone runs the coarse
    reproduction)."""
    for item in items:
        if item.path.suffix == ".ipynb":
            item.add_marker(pytest.mark.notebook)
            item.add_marker(pytest.mark.slow)
