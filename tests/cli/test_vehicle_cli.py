"""``dp-hev vehicle``: the merged parameter set as used, its curves, and the reference of every key."""

import dataclasses
import typing
import json

import numpy as np
import pytest

from dp_hev.base.records import block_type
from dp_hev.model.parameter_reference import parameter_keys
from dp_hev.model.parameters import SECTIONS, load_parameters

from tests.helpers import assert_one_line_error, run_cli_in_process


def test_show_prints_the_merged_set(tmp_path):
    (tmp_path / "heavy.toml").write_text('extends = "series-hev"\n[vehicle]\nmass_kg = 1600.0\n')
    proc = run_cli_in_process("vehicle", "show", tmp_path / "heavy.toml", "--json")
    assert proc.returncode == 0, proc.stderr
    d = json.loads(proc.stdout)
    assert d["vehicle"]["mass_kg"] == 1600.0
    assert d["battery"] == load_parameters("series-hev").to_dict()["battery"]
    text = run_cli_in_process("vehicle", "show", tmp_path / "heavy.toml").stdout
    assert "[vehicle]\nmass_kg = 1600.0" in text and "[motor]" in text


def test_keys_cover_every_field_each_with_its_meaning():
    rows = parameter_keys()
    def keys(section, cls):             # every field, and a nested block's own keys as [section.block] rows
        for f in dataclasses.fields(cls):
            yield section, f.name
            block = block_type(typing.get_type_hints(cls)[f.name])
            if block is not None:
                yield from keys(f"{section}.{f.name}", block)
    assert [(r["section"], r["key"]) for r in rows] == [k for s, cls in SECTIONS.items() for k in keys(s, cls)]
    assert ("primary_source.engine_map", "torque_max_N_m") in {(r["section"], r["key"]) for r in rows}
    assert all(r["meaning"] for r in rows), [r["key"] for r in rows if not r["meaning"]]
    by = {(r["section"], r["key"]): r for r in rows}
    assert by[("vehicle", "mass_kg")]["unit"] == "kg" and by[("vehicle", "mass_kg")]["required"]
    assert by[("motor", "field_weakening")]["default"] is False
    proc = run_cli_in_process("vehicle", "keys")
    assert proc.returncode == 0 and proc.stdout.count("\n| `[") == len(rows)


@pytest.mark.slow
def test_show_png_draws_the_curves_with_a_runs_operating_points(tmp_path):
    store = tmp_path / "s.zarr"
    assert run_cli_in_process("solve", "straight-1km", "--grid", "coarse", "--out", store, "--quiet").returncode == 0
    proc = run_cli_in_process("vehicle", "show", "--png", tmp_path / "fig", "--run", store)
    assert proc.returncode == 0, proc.stderr
    for name in ("motor-map.png", "fuel-line.png", "battery.png"):
        assert (tmp_path / "fig" / name).stat().st_size > 10_000
    # the run's operating points lie on the set's fuel line (what the figure shows)
    import xarray as xr
    t = xr.open_zarr(store, group="trajectory", consolidated=False)
    p = load_parameters("series-hev").primary_source
    fuel_line = p.idle_fuel_rate_kg_per_s + t.generator_power.values / (p.fuel_heating_value_J_per_kg
                                                                         * p.conversion_coefficient)
    np.testing.assert_allclose(t.fuel_mass_rate.values, fuel_line, rtol=1e-9)


def test_bad_vehicle_arguments_are_one_line(tmp_path):
    assert_one_line_error(run_cli_in_process("vehicle", "show", "no-such-set"), "unknown parameter set", "series-hev")
    assert_one_line_error(run_cli_in_process("vehicle", "show", "--run", tmp_path / "x.zarr"), "give --png DIR")
    assert_one_line_error(run_cli_in_process("vehicle", "show", "--png", tmp_path / "no" / "dir"), "does not exist")
