"""Stores written by dp_hev 0.2.0 (``tests/data``, made by ``make_legacy_stores.py`` at that release)
still open, and roll out from their stored value functions alone to the result stored in them."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

import dp_hev
from tests.helpers import run_cli

DATA = Path(__file__).parent.parent / "data"
STORES = {"route": DATA / "store-0.2.0-route.zarr", "cycle": DATA / "store-0.2.0-cycle.zarr"}


@pytest.fixture(params=sorted(STORES))
def legacy_store(request, tmp_path):
    """A private copy (rolling out rewrites the store's ``trajectory`` group)."""
    dest = tmp_path / STORES[request.param].name
    shutil.copytree(STORES[request.param], dest)
    return dest


def test_written_by_0_2_0(legacy_store):
    tree = dp_hev.open_run(legacy_store)
    assert tree.attrs["dp_hev_version"] == "0.2.0"
    assert "value_function" in tree.to_dataset(inherit=False)


def test_rolls_out_to_the_stored_result(legacy_store):
    stored = dp_hev.open_trajectory(legacy_store).load()
    stored_fuel_g = dp_hev.open_run(legacy_store).attrs["summary"]["fuel_g"]
    traj, summary = dp_hev.rollout_store(legacy_store, write=False)
    assert summary["fuel_g"] == pytest.approx(stored_fuel_g, rel=1e-9)
    assert float(traj.fuel_mass[-1]) * 1e3 == pytest.approx(stored_fuel_g, rel=1e-9)
    np.testing.assert_allclose(traj.soc.values, stored.soc.values, rtol=0, atol=1e-12)
    np.testing.assert_allclose(traj.speed.values, stored.speed.values, rtol=0, atol=1e-12)


def test_cli_rollout_of_a_0_2_0_store(legacy_store):
    stored_fuel_g = dp_hev.open_run(legacy_store).attrs["summary"]["fuel_g"]
    proc = run_cli("rollout", str(legacy_store), "--json")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["fuel_g"] == pytest.approx(stored_fuel_g, rel=1e-9)
    assert dp_hev.open_trajectory(legacy_store).fuel_mass[-1] * 1e3 == pytest.approx(stored_fuel_g, rel=1e-9)
