
import pytest

from dp_hev.errors import FieldError, InputError
from dp_hev.model.parameters import PARAMS_DIR, load_parameters

from tests.helpers import assert_one_line_error, run_cli, run_cli_in_process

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
