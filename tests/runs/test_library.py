"""The run library reuses a stored run of the same problem, on plain and banded grids alike, and only then."""

import dataclasses

import zarr

import dp_hev
from dp_hev.base.identity import run_key
from dp_hev.dp.settings import SolverSettings
from dp_hev.runs.library import RunLibrary, RunSpec


def test_a_banded_run_is_reused_and_its_store_records_the_settings_asked_for(tmp_path):
    """Fails on 0.3: a banded solve recorded its last level's settings (error_estimate = False), so the library
    never matched it and ``dp-hev reproduce`` on the default grid solved every run again."""
    grid = dataclasses.replace(dp_hev.load_grid("coarse"), band_levels=1, name="coarse-banded")
    lib = RunLibrary(tmp_path, grid)
    spec = RunSpec("s-ft", "straight-1km", "ft", "fixed")
    first = lib.result(spec)
    again = lib.result(spec)
    assert not first.reused and again.reused
    assert again.summary["fuel_g"] == first.summary["fuel_g"]
    attrs = zarr.open_group(first.store, mode="r").attrs
    assert attrs["solver"] == dataclasses.asdict(SolverSettings(ratio_mode="fixed"))
    assert attrs["run_key"] == run_key(dp_hev.load_scenario("straight-1km", transmission="ft"), grid,
                                       SolverSettings(ratio_mode="fixed"))
    # another grid is another problem: the store under the same label is not taken for it
    other = RunLibrary(tmp_path, dataclasses.replace(grid, soc_step=0.005, name="coarse-banded-b")).result(spec)
    assert not other.reused
