import os
import tempfile
import subprocess
import sys

import pytest

from dp_hev.parameters import load_parameters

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


def run_cli(*args, cwd=None):
    """Run the real CLI in a subprocess; returns CompletedProcess (text)."""
    env = dict(os.environ)
    return subprocess.run([sys.executable, "-m", "dp_hev", *args], capture_output=True, text=True, cwd=cwd, env=env,
                          timeout=900)


def assert_one_line_error(proc, *fragments):
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    err = proc.stderr.strip()
    assert "Traceback" not in proc.stderr
    assert len(err.splitlines()) == 1, err
    assert err.startswith("dp-hev: error: ")
    for f in fragments:
        assert f in err, (f, err)
