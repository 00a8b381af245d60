import numpy as np
import xarray as xr

from tests.helpers import run_cli


def test_motor_map_cli(tmp_path):
    out, png = tmp_path / "map.zarr", tmp_path / "map.png"
    proc = run_cli("motor-map", "--out", str(out), "--png", str(png))
    assert proc.returncode == 0, proc.stderr
    ds = xr.open_zarr(out, consolidated=False).load()
    eff = ds.efficiency
    assert eff.attrs["units"] == "1"
    assert ds.attrs["motor.pole_pairs"] == 4
    assert np.isnan(eff).any() and np.isfinite(eff).any()
    assert 0.90 < float(eff.max()) < 0.97                  # shipped calibration: 0.925 (docs/data.md)
    # high-efficiency island around 150-200 rad/s
    w = float(eff.where(eff == eff.max(), drop=True).speed[0])
    assert 130 < w < 260
    # infeasible beyond the torque limit and above the voltage-limited speed
    assert np.isnan(eff.sel(speed=300, torque=245, method="nearest"))
    assert np.isnan(eff.sel(speed=550, torque=50, method="nearest"))
    assert png.stat().st_size > 10_000
