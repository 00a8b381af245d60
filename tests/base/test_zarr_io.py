"""The multi-group atomic store write: every group and the root's attributes land together, an existing store is
replaced, and a failed write leaves the old store as it was."""
import numpy as np
import pytest
import xarray as xr
import zarr

from dp_hev.base.zarr_io import write_groups_atomically


def _ds(n, value):
    return xr.Dataset({"x": ("distance", np.full(n, value))})


def test_groups_and_attrs_are_written_and_replace_the_old_store(tmp_path):
    path = tmp_path / "s.zarr"
    write_groups_atomically(path, {"a": _ds(3, 1.0), "b": _ds(5, 2.0)}, {"format": "test", "complete": True})
    assert zarr.open_group(path, mode="r").attrs["format"] == "test"
    assert xr.open_zarr(path, group="a", consolidated=False).x.values.tolist() == [1.0] * 3
    assert xr.open_zarr(path, group="b", consolidated=False).sizes["distance"] == 5
    write_groups_atomically(path, {"c": _ds(2, 3.0)})
    assert sorted(p.name for p in path.iterdir() if p.is_dir()) == ["c"]
    assert not list(tmp_path.glob(".*partial*"))


def test_a_failed_write_keeps_the_old_store(tmp_path):
    path = tmp_path / "s.zarr"
    write_groups_atomically(path, {"a": _ds(3, 1.0)}, {"n": 1})

    class Broken:
        def to_zarr(self, *args, **kwargs):
            raise OSError("disk full")

    with pytest.raises(OSError):
        write_groups_atomically(path, {"a": _ds(3, 9.0), "b": Broken()}, {"n": 2})
    assert zarr.open_group(path, mode="r").attrs["n"] == 1
    assert xr.open_zarr(path, group="a", consolidated=False).x.values.tolist() == [1.0] * 3
    assert not list(tmp_path.glob(".*partial*"))
