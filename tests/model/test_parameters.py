
import pytest

from dp_hev.errors import FieldError, InputError
from dp_hev.model.parameters import PARAMS_DIR, load_parameters

from tests.helpers import assert_one_line_error, run_cli_in_process

SHIPPED = (PARAMS_DIR / "series-hev.toml").read_text()


def test_shipped_values_match_model(params):
    assert params.vehicle.mass_kg == 1500
    assert params.primary_source.idle_fuel_rate_kg_per_s == pytest.approx(0.23e-3)
    assert params.battery.capacity_C == 18000
    assert params.battery.charge_current_max_A == 40 and params.battery.discharge_current_max_A == 80
    assert params.transmission.ft_ratio == 5.44
    assert params.motor.torque_constant_N_m_per_A == pytest.approx(1.2)
    assert params.motor.speed_no_load_max_rad_per_s == pytest.approx(505.18, abs=0.01)


def test_assumptions_are_marked_in_the_file():
    for key in ("wheel_radius_m", "generator_power_max_W", "pole_pairs", "flux_linkage_Wb", "resistance_ohm",
                "inductance_q_H", "speed_min_m_per_s", "accel_long_max_m_per_s2", "accel_lat_max_m_per_s2",
                "soc_initial"):
        line = next(l for l in SHIPPED.splitlines() if l.startswith(key))
        assert "ASSUMPTION" in line, key


def test_parameter_set_is_frozen(params):
    with pytest.raises(Exception):
        params.vehicle.mass_kg = 1.0


def test_replace_validates(params):
    assert params.replace(**{"vehicle.mass_kg": 1600.0}).vehicle.mass_kg == 1600.0
    with pytest.raises(FieldError, match="mass_kg"):
        params.replace(**{"vehicle.mass_kg": -1.0})


@pytest.mark.parametrize("old,new,fragments", [
    ("mass_kg = 1500.0", "mass_kg = -1500.0", ["[vehicle]", "mass_kg = -1500.0", "> 0"]),
    ("soc_min = 0.5", "soc_min = 0.9", ["[battery]", "soc_max = 0.8", "> soc_min = 0.9"]),
    ("mass_kg = 1500.0", "mass_kgg = 1500.0", ["unknown key 'mass_kgg'", "did you mean 'mass_kg'"]),
    ("efficiency = 0.96                            # eta_dc, both directions", "efficiency = nan",
     ["[dcdc]", "efficiency = nan"]),
    ("pole_pairs = 4 ", "pole_pairs = 4.5 ", ["pole_pairs = 4.5", "an integer"]),
    ("[mission]", "[missions]", ["unknown key 'missions'"]),
])
def test_bad_parameter_file_gives_one_line_error(tmp_path, old, new, fragments):
    assert old in SHIPPED
    bad = tmp_path / "bad.toml"
    bad.write_text(SHIPPED.replace(old, new, 1))
    with pytest.raises(InputError) as err:
        load_parameters(bad)
    msg = str(err.value)
    assert msg.startswith(str(bad))
    for f in fragments:
        assert f in msg
    # and through the CLI, via a scenario that names the file
    sc = tmp_path / "sc.toml"
    sc.write_text(f'parameters = "{bad}"\ntransmission = "ft"\naverage_speed_km_per_h = 50.0\n'
                  '[route]\nstraight_length_m = 500.0\n[speed_limit]\nkm_per_h = 80.0\n')
    assert_one_line_error(run_cli_in_process("info", str(sc)), *fragments)


def test_malformed_toml(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[vehicle\nmass_kg = 1")
    with pytest.raises(InputError, match="malformed TOML"):
        load_parameters(bad)


def test_a_set_that_extends_another_changes_one_key_solves_and_its_store_records_the_merged_set(tmp_path):
    import zarr
    (tmp_path / "heavy.toml").write_text('extends = "series-hev"\n[vehicle]\nmass_kg = 1600.0\n')
    heavy = load_parameters(tmp_path / "heavy.toml")
    base = load_parameters("series-hev")
    assert heavy.vehicle.mass_kg == 1600.0 and heavy.name == "heavy"
    assert heavy.replace(**{"vehicle.mass_kg": 1500.0}).to_dict() | {"name": "x", "description": ""} == \
        base.to_dict() | {"name": "x", "description": ""}
    out = tmp_path / "s.zarr"
    proc = run_cli_in_process("solve", "straight-1km", "--grid", "coarse", "--parameters", tmp_path / "heavy.toml",
                              "--out", out, "--quiet")
    assert proc.returncode == 0, proc.stderr
    stored = zarr.open_group(out, mode="r").attrs["parameters"]
    assert stored["vehicle"]["mass_kg"] == 1600.0 and stored["battery"] == base.to_dict()["battery"]


def test_extends_chains_relative_paths_and_refuses_cycles_and_unknown_bases(tmp_path):
    (tmp_path / "heavy.toml").write_text('extends = "series-hev"\n[vehicle]\nmass_kg = 1600.0\n')
    (tmp_path / "heavier.toml").write_text('extends = "heavy.toml"\nname = "heavier"\n[battery]\nsoc_min = 0.45\n')
    p = load_parameters(tmp_path / "heavier.toml")
    assert (p.name, p.vehicle.mass_kg, p.battery.soc_min) == ("heavier", 1600.0, 0.45)
    (tmp_path / "a.toml").write_text('extends = "b.toml"\n')
    (tmp_path / "b.toml").write_text('extends = "a.toml"\n')
    (tmp_path / "c.toml").write_text('extends = "no-such-set"\n')
    (tmp_path / "d.toml").write_text('extends = "heavy.toml"\n[vehicle]\nmass_kg = -3.0\n')
    for name, fragments in [("a", ["makes a cycle", "a.toml -> b.toml -> a.toml"]),
                            ("c", ["c.toml: extends = 'no-such-set'", "unknown parameter set", "series-hev"]),
                            ("d", ["d.toml", "mass_kg"])]:
        proc = run_cli_in_process("info", "straight-1km", "--parameters", tmp_path / f"{name}.toml")
        assert_one_line_error(proc, *fragments)
