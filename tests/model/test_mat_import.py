"""`dp-hev vehicle import mat`: maps kept in a MATLAB .mat file under ADVISOR's variable names become a parameter file
that extends series-hev, each map the same arrays as its source; bad files are one-line errors naming the variable,
and nothing is written unless the set it makes loads."""
import numpy as np
import pytest
from scipy.io import savemat

from dp_hev import load_parameters
from dp_hev.model.traction_maps import traction_map_from_dq

from tests.helpers import assert_one_line_error, run_cli


def _maps():
    """The shipped illustrative engine map and battery table, and the paper's d-q motor sampled as a map, under
    ADVISOR's names (the motor's loss as ``mc_loss_map``, its generating envelope as magnitudes)."""
    e = load_parameters("series-hev-engine-map").primary_source.engine_map
    b = load_parameters("series-hev-battery-table").battery.table
    m = traction_map_from_dq(load_parameters("series-hev"), 10.0, 8.0)
    return {"fc_map_spd": np.asarray(e.speed_rad_per_s), "fc_map_trq": np.asarray(e.torque_N_m),
            "fc_fuel_map": 1e3 * np.asarray(e.fuel_rate_kg_per_s), "fc_max_trq": np.asarray(e.torque_max_N_m),
            "mc_map_spd": np.asarray(m.speed_rad_per_s), "mc_map_trq": np.asarray(m.torque_N_m),
            "mc_loss_map": np.asarray(m.loss_W), "mc_max_trq": np.asarray(m.torque_max_N_m),
            "mc_max_gen_trq": -np.asarray(m.torque_min_N_m),
            "ess_soc": np.asarray(b.soc), "ess_voc": np.asarray(b.open_circuit_voltage_V),
            "ess_r_dis": np.asarray(b.resistance_discharge_ohm), "ess_r_chg": np.asarray(b.resistance_charge_ohm)}


def _import(tmp_path, variables, out="car.toml"):
    src = tmp_path / "maps.mat"
    savemat(src, variables)
    return run_cli("vehicle", "import", "mat", str(src), "--out", str(tmp_path / out), "--generator-efficiency", "0.92")


def test_every_map_imports_as_its_source(tmp_path):
    v = _maps()
    proc = _import(tmp_path, v)
    assert proc.returncode == 0, proc.stderr
    assert "engine-generator map, motor map, battery table" in proc.stdout
    p = load_parameters(tmp_path / "car.toml")
    e, m, b = p.primary_source.engine_map, p.motor.map, p.battery.table
    assert p.primary_source.model == "map" and p.motor.model == "map" and p.battery.model == "table"
    assert p.vehicle == load_parameters("series-hev").vehicle              # the rest is the base's
    np.testing.assert_array_equal(e.speed_rad_per_s, v["fc_map_spd"])
    np.testing.assert_allclose(e.fuel_rate_kg_per_s, v["fc_fuel_map"] / 1e3, rtol=1e-15)
    assert e.generator_efficiency == 0.92
    np.testing.assert_array_equal(m.loss_W, v["mc_loss_map"])
    np.testing.assert_array_equal(m.torque_min_N_m, -v["mc_max_gen_trq"])   # magnitudes made generating torques
    np.testing.assert_array_equal(b.open_circuit_voltage_V, v["ess_voc"])
    np.testing.assert_array_equal(b.resistance_charge_ohm, v["ess_r_chg"])
    # the imported engine derives the same least-fuel operating line as the shipped set it came from
    ref = load_parameters("series-hev-engine-map").primary_source.operating_line()
    got = p.primary_source.operating_line()
    np.testing.assert_allclose(got[0], ref[0], rtol=1e-12)
    np.testing.assert_allclose(got[1], ref[1], rtol=1e-12)


def test_one_group_alone_keeps_the_base_for_the_rest(tmp_path):
    v = {k: x for k, x in _maps().items() if k.startswith("ess_") and k != "ess_r_chg"}
    proc = _import(tmp_path, v)
    assert proc.returncode == 0, proc.stderr
    p, base = load_parameters(tmp_path / "car.toml"), load_parameters("series-hev")
    assert p.battery.model == "table" and p.motor == base.motor and p.primary_source == base.primary_source
    assert p.battery.table.resistance_charge_ohm is None          # none given: the set's default, the discharge's


@pytest.mark.parametrize("change, fragments", [
    (lambda v: v.pop("fc_max_trq"), ["the engine variables", "without fc_max_trq", "the whole group or none"]),
    (lambda v: v.pop("mc_loss_map"), ["without mc_eff_map or mc_loss_map"]),
    (lambda v: v.update(ess_voc=np.vstack([v["ess_voc"], v["ess_voc"]])), ["ess_voc has shape 2x", "1-D",
                                                                            "one temperature's row"]),
    (lambda v: v.update(fc_fuel_map=v["fc_fuel_map"][:, :-1]), ["the imported set does not load", "fuel_rate_kg_per_s"]),
    (lambda v: v.update(fc_map_spd=v["fc_map_spd"][::-1].copy()), ["the imported set does not load", "speed_rad_per_s"]),
    (lambda v: [v.pop(k) for k in list(v)] and v.update(speed=np.ones(3)), ["no engine (fc_), motor (mc_) or battery",
                                                                           "it has: speed"]),
], ids=["an engine without its full-load torque", "a motor without efficiency or loss", "a battery over temperature",
        "a fuel map of the wrong shape", "engine speeds falling", "no map variables"])
def test_bad_map_files_are_one_line_errors_and_write_nothing(tmp_path, change, fragments):
    v = _maps()
    change(v)
    assert_one_line_error(_import(tmp_path, v), *fragments)
    assert not (tmp_path / "car.toml").exists() and not list(tmp_path.glob(".car*"))


def test_not_a_mat_file(tmp_path):
    bad = tmp_path / "maps.mat"
    bad.write_text("not a mat file")
    assert_one_line_error(run_cli("vehicle", "import", "mat", str(bad), "--out", str(tmp_path / "c.toml")),
                          "not a readable MATLAB .mat file")
    assert_one_line_error(run_cli("vehicle", "import", "mat", str(tmp_path / "none.mat"), "--out",
                                  str(tmp_path / "c.toml")), "MATLAB map file not found")
