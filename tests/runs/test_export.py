"""Results out of the tool (dp-hev export, traj.hev.to_dataframe): every format read back by the library people use
for it (pandas, pyarrow, xarray, SciPy) with the same values and the units; a route and a drive-cycle store."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import xarray as xr

from dp_hev.runs.export import FORMATS, export_run
from dp_hev.runs.store import open_run_group, open_trajectory
from tests.helpers import assert_one_line_error, run_cli

DATA = Path(__file__).parent.parent / "data"
STORES = {"route": DATA / "store-0.2.0-route.zarr", "cycle": DATA / "store-0.2.0-cycle.zarr"}


@pytest.fixture(scope="module")
def fresh_store(tmp_path_factory):
    """A run store of this version (straight FT, coarse grid)."""
    from dp_hev import load_grid, load_scenario, solve
    from dp_hev.runs.store import write_run
    sc = load_scenario("straight-1km")
    return write_run(tmp_path_factory.mktemp("export") / "s.zarr", solve(sc, load_grid("coarse")))


def _stores(fresh_store):
    return {**STORES, "fresh": fresh_store}


def _point_dim(traj):
    return "distance" if "distance" in traj.dims else "time"


@pytest.mark.parametrize("kind", ["route", "cycle", "fresh"])
def test_to_dataframe_is_one_row_per_point_with_units(kind, fresh_store):
    traj = open_trajectory(_stores(fresh_store)[kind]).load()
    df = traj.hev.to_dataframe()
    p = _point_dim(traj)
    interval = "segment" if p == "distance" else "step"
    assert len(df) == traj.sizes[p]
    assert df.columns[0] == f"{p} [{traj[p].attrs['units']}]"
    seg = next(n for n, v in traj.data_vars.items() if v.dims == (interval,))
    col = f"{seg} [{traj[seg].attrs['units']}]"
    np.testing.assert_array_equal(df[col].to_numpy()[:-1], traj[seg].values)
    assert np.isnan(df[col].to_numpy()[-1])
    assert all("[" in c for c in df.columns)                 # every column says its unit


@pytest.mark.parametrize("fmt", FORMATS)
@pytest.mark.parametrize("kind", ["route", "cycle", "fresh"])
def test_each_format_round_trips(kind, fmt, fresh_store, tmp_path):
    store = _stores(fresh_store)[kind]
    traj = open_trajectory(store).load()
    summary = open_run_group(store).attrs["summary"]
    p = _point_dim(traj)
    speed = "speed" if "speed" in traj else next(iter(traj.data_vars))
    out = tmp_path / f"t{ {'csv': '.csv', 'parquet': '.parquet', 'netcdf': '.nc', 'mat': '.mat'}[fmt]}"
    files = export_run(store, fmt, out)
    assert files[0] == out and out.exists()
    unit = traj[speed].attrs["units"]
    if fmt in ("csv", "parquet"):
        df = pd.read_csv(out) if fmt == "csv" else pd.read_parquet(out)
        np.testing.assert_allclose(df[f"{speed} [{unit}]"].to_numpy(), traj[speed].values, rtol=1e-15)
        np.testing.assert_allclose(df[f"{p} [{traj[p].attrs['units']}]"].to_numpy(), traj[p].values, rtol=1e-15)
        if fmt == "csv":
            back = json.loads(Path(str(out) + ".summary.json").read_text())
        else:
            import pyarrow.parquet as pq
            meta = json.loads(pq.read_schema(out).metadata[b"dp_hev"])
            assert meta["units"][f"{speed} [{unit}]"] == unit
            back = meta["summary"]
        assert back["fuel_g"] == pytest.approx(summary["fuel_g"], rel=1e-15)
    elif fmt == "netcdf":
        with xr.open_dataset(out, engine="scipy") as ds:
            np.testing.assert_allclose(ds[speed].values, traj[speed].values, rtol=1e-15)
            assert ds[speed].attrs["units"] == unit
            assert ds.attrs["Conventions"].startswith("CF-") and "dp_hev" in ds.attrs["source"]
            assert ds.attrs["summary_fuel_g"] == pytest.approx(summary["fuel_g"], rel=1e-15)
            assert json.loads(ds.attrs["summary_json"])["fuel_g"] == pytest.approx(summary["fuel_g"], rel=1e-15)
            assert "time" in ds.coords                           # a coordinate, not a data variable
            if p == "distance":
                np.testing.assert_allclose(ds["time"].values, traj["time"].values, rtol=1e-15)
    else:
        from scipy.io import loadmat
        m = loadmat(out, simplify_cells=True)
        np.testing.assert_allclose(m[speed], traj[speed].values, rtol=1e-15)
        assert m["units"][speed] == unit
        assert m["summary"]["fuel_g"] == pytest.approx(summary["fuel_g"], rel=1e-15)


def test_export_command_and_its_errors(fresh_store, tmp_path):
    out = tmp_path / "run.nc"
    proc = run_cli("export", fresh_store, "--format", "netcdf", "--out", out)
    assert proc.returncode == 0 and str(out) in proc.stdout, proc.stderr
    before = out.read_bytes()
    # an existing file is kept unless --overwrite
    assert_one_line_error(run_cli("export", fresh_store, "--format", "netcdf", "--out", out), "exists; use --overwrite")
    assert out.read_bytes() == before
    assert run_cli("export", fresh_store, "--format", "netcdf", "--out", out, "--overwrite").returncode == 0
    assert_one_line_error(run_cli("export", tmp_path / "nope.zarr", "--format", "csv"), "store not found")
    bad = run_cli("export", fresh_store, "--format", "xlsx")
    assert bad.returncode == 2 and "invalid choice: 'xlsx'" in bad.stderr and "Traceback" not in bad.stderr
    assert not list(tmp_path.glob(".*tmp*"))                     # no temporary file left


@pytest.mark.parametrize("kind", ["route", "cycle", "fresh"])
def test_a_whole_run_tree_round_trips_through_netcdf4(kind, fresh_store, tmp_path):
    """``open_run(...).hev.to_netcdf``: every group, values, units and the nested attributes (as JSON) come back."""
    import dp_hev
    store = _stores(fresh_store)[kind]
    tree = dp_hev.open_run(store)
    out = tmp_path / "run.nc"
    tree.hev.to_netcdf(out)
    back = xr.open_datatree(out, engine="h5netcdf")
    assert {n.path for n in back.subtree} == {n.path for n in tree.subtree}
    for node in tree.subtree:
        ds, got = node.to_dataset(inherit=False), back[node.path].to_dataset(inherit=False)
        assert set(got.variables) == set(ds.variables), node.path
        for name, var in ds.variables.items():
            np.testing.assert_array_equal(got[name].values, var.values, err_msg=f"{node.path}/{name}")
            if "units" in var.attrs:
                assert got[name].attrs["units"] == var.attrs["units"]
    assert json.loads(back.attrs["parameters"]) == json.loads(json.dumps(tree.attrs["parameters"]))
    assert json.loads(back.attrs["summary"])["fuel_g"] == pytest.approx(tree.attrs["summary"]["fuel_g"], rel=1e-15)
    assert back.attrs["Conventions"].startswith("CF-") and back.attrs["title"].startswith("dp_hev run")
    # the same through the command line, one file; and a single trajectory through the Dataset accessor
    cli = tmp_path / "cli.nc"
    proc = run_cli("export", store, "--format", "netcdf", "--group", "all", "--out", cli)
    assert proc.returncode == 0, proc.stderr
    assert {n.path for n in xr.open_datatree(cli, engine="h5netcdf").subtree} == {n.path for n in tree.subtree}
    traj = open_trajectory(store).load()
    traj.hev.to_netcdf(tmp_path / "traj.nc")
    with xr.open_dataset(tmp_path / "traj.nc", engine="scipy") as ds:
        np.testing.assert_array_equal(ds["fuel_mass"].values, traj["fuel_mass"].values)
        assert ds["fuel_mass"].attrs["units"] == traj["fuel_mass"].attrs["units"]


def test_a_whole_run_needs_netcdf4_and_says_so(fresh_store, tmp_path, monkeypatch):
    """--group all with another format, or without a netCDF-4 library: one line each, nothing written."""
    import importlib.util

    from dp_hev.errors import InputError
    with pytest.raises(InputError, match="only --format netcdf holds a whole run"):
        export_run(fresh_store, "csv", tmp_path / "x.csv", group="all")
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name in ("h5netcdf", "h5py", "netCDF4") else real(name, *a))
    with pytest.raises(InputError, match="pip install h5netcdf"):
        export_run(fresh_store, "netcdf", tmp_path / "x.nc", group="all")
    assert not list(tmp_path.iterdir())
