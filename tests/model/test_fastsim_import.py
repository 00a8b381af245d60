"""`dp-hev vehicle import fastsim`: a FASTSim-3 vehicle (NREL's 2016 Prius Two, its keys kept in tests/data) becomes a
parameter file that extends series-hev: what maps is converted as stated, the rest is the base's, bad files are
one-line errors and nothing is written unless the set it makes loads."""
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from dp_hev import load_parameters
from dp_hev.model.fastsim_import import AIR_DENSITY_KG_PER_M3, MOTOR_MAP_SPEED_STEP_RAD_PER_S, MOTOR_MAP_TORQUE_STEP_N_M
from dp_hev.model.traction_maps import traction_map_from_dq

from tests.helpers import assert_one_line_error, run_cli

PRIUS = Path(__file__).resolve().parents[1] / "data" / "fastsim-2016-prius-two.yaml"


def _import(tmp_path, src=PRIUS, *extra, out="prius.toml"):
    return run_cli("vehicle", "import", "fastsim", str(src), "--out", str(tmp_path / out), *extra)


def test_the_prius_maps_as_stated(tmp_path):
    proc = _import(tmp_path, PRIUS, "--json")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["wrote"] == str(tmp_path / "prius.toml")
    p = load_parameters(tmp_path / "prius.toml")
    base = load_parameters("series-hev")
    src = yaml.safe_load(PRIUS.read_text())
    ch, fc = src["chassis"], src["pt_type"]["HEV"]["fc"]
    assert p.name == "prius" and p.vehicle.mass_kg == 1635.0
    assert p.vehicle.rolling_resistance_N == pytest.approx(0.0064 * 1635.0 * 9.81, rel=1e-5)
    assert p.vehicle.drag_coefficient_N_s2_per_m2 == pytest.approx(0.5 * AIR_DENSITY_KG_PER_M3 * 0.306 * 2.22, rel=1e-5)
    assert p.vehicle.wheel_radius_m == ch["wheel_radius_meters"] and p.vehicle.wheelbase_m == ch["wheel_base_meters"]
    assert p.primary_source.model == "table"
    assert p.primary_source.generator_power_max_W == pytest.approx(0.93 * 71e3, rel=1e-6)
    # the fuel table at FASTSim's own points: shaft power / its efficiency, over QHV; electrical = 0.93 x shaft
    grid = np.asarray(fc["eff_interp_from_pwr_out"]["data"]["grid"][0]["data"])
    eff = np.asarray(fc["eff_interp_from_pwr_out"]["data"]["values"]["data"])
    pg, q = p.primary_source.operating_line()
    qhv = base.primary_source.fuel_heating_value_J_per_kg
    at = np.interp(0.93 * grid[1:] * 71e3, pg, q)
    np.testing.assert_allclose(at, grid[1:] * 71e3 / eff[1:] / qhv, rtol=1e-6)
    # between them FASTSim's efficiency is linear in the power, so the fuel is not: the table follows it closely
    f = np.linspace(0.21, 0.39, 7)
    exact = f * 71e3 / np.interp(f, grid, eff) / qhv
    np.testing.assert_allclose(np.interp(0.93 * f * 71e3, pg, q), exact, rtol=2e-4)
    assert q[0] == 0.0                       # FASTSim's pwr_idle_fuel_watts = 0: no fuel at zero output
    assert p.battery.capacity_C == pytest.approx(2.7e6 / 300.0) and (p.battery.soc_min, p.battery.soc_max) == (0.25, 0.95)
    assert p.transmission.ft_efficiency == 0.98
    # the electric machine as a loss map: the loss at every node is FASTSim's efficiency at that node's power fraction
    # (motoring 1/eta - 1, generating 1 - eta), the envelope the base motor's capped at the machine's 53 kW
    em = src["pt_type"]["HEV"]["em"]["eff_interp_achieved"]["data"]
    frac, eta_em = np.asarray(em["grid"][0]["data"]), np.asarray(em["values"]["data"])
    m = p.motor.map
    assert p.motor.model == "map" and p.inverter.efficiency == 1.0
    w, t = np.asarray(m.speed_rad_per_s)[:, None], np.asarray(m.torque_N_m)[None, :]
    pm = np.abs(w * t)
    eta = np.interp(np.minimum(pm / 53e3, 1.0), frac, eta_em)
    np.testing.assert_allclose(m.loss_grid(), np.where(t > 0, pm * (1 / eta - 1), pm * (1 - eta)), rtol=1e-5, atol=1e-3)
    ref = traction_map_from_dq(base, MOTOR_MAP_SPEED_STEP_RAD_PER_S, MOTOR_MAP_TORQUE_STEP_N_M)
    lo, hi = m.envelope()
    ref_lo, ref_hi = ref.envelope()
    ws = w.ravel()
    cap = np.where(ws > 0, 53e3 / np.maximum(ws, 1e-12), np.inf)
    np.testing.assert_allclose(hi, np.minimum(ref_hi, cap), rtol=1e-5)
    np.testing.assert_allclose(lo, np.maximum(ref_lo, -cap), rtol=1e-5)
    assert np.max(ws * hi) == pytest.approx(53e3, rel=1e-5) and np.max(hi) == pytest.approx(np.max(ref_hi), rel=1e-5)
    # at a node inside the envelope the map's electrical power is FASTSim's: P_out / eta(P_out / P_max)
    i, j = 10, int(np.searchsorted(m.torque_N_m, 50.0))
    p_out = m.speed_rad_per_s[i] * m.torque_N_m[j]
    assert p_out + m.loss_grid()[i, j] == pytest.approx(p_out / np.interp(p_out / 53e3, frac, eta_em), rel=1e-5)
    # what FASTSim does not give is the base set's
    assert p.mission == base.mission
    assert p.battery.open_circuit_voltage_V == base.battery.open_circuit_voltage_V
    text = (tmp_path / "prius.toml").read_text()
    assert "ASSUMPTION" in text and "FASTSim has no torque limit" in text and 'extends = "series-hev"' in text


def test_a_vehicle_without_an_electric_machine_keeps_the_base_motor_and_a_bad_curve_is_one_line(tmp_path):
    src = yaml.safe_load(PRIUS.read_text())
    del src["pt_type"]["HEV"]["em"]
    plain = tmp_path / "no-em.yaml"
    plain.write_text(yaml.safe_dump(src))
    assert _import(tmp_path, plain, out="no-em.toml").returncode == 0
    p = load_parameters(tmp_path / "no-em.toml")
    assert p.motor == load_parameters("series-hev").motor and p.inverter == load_parameters("series-hev").inverter
    assert "the motor, the battery" in (tmp_path / "no-em.toml").read_text()
    src = yaml.safe_load(PRIUS.read_text())
    src["pt_type"]["HEV"]["em"]["eff_interp_achieved"]["data"]["values"]["data"][3] = 1.2
    bad = tmp_path / "bad-em.yaml"
    bad.write_text(yaml.safe_dump(src))
    assert_one_line_error(_import(tmp_path, bad, out="bad.toml"), "pt_type.*.em.eff_interp_achieved",
                          "allowed in (0, 1)")
    assert not (tmp_path / "bad.toml").exists()


@pytest.mark.slow
def test_the_imported_prius_solves(tmp_path):
    """End to end: the imported set (an engine that idles for free) solves the 300 m straight and its stored run
    burns fuel on the imported line."""
    from dp_hev.runs.store import open_trajectory
    assert _import(tmp_path).returncode == 0
    scenario = Path(__file__).resolve().parents[1] / "data" / "legacy-straight-300m.toml"
    proc = run_cli("solve", str(scenario), "--grid", "coarse", "--parameters", str(tmp_path / "prius.toml"),
                   "--out", str(tmp_path / "p.zarr"), "--json", "--quiet")
    assert proc.returncode == 0, proc.stderr
    res = json.loads(proc.stdout)
    assert res["fuel_g"] > 0 and res["fuel_error_estimate_g"] > 0
    t = open_trajectory(tmp_path / "p.zarr")
    pg, q = load_parameters(tmp_path / "prius.toml").primary_source.operating_line()
    np.testing.assert_allclose(t.fuel_mass_rate.values, np.interp(t.generator_power.values, pg, q), rtol=1e-12)


def _variant(tmp_path, change):
    d = yaml.safe_load(PRIUS.read_text())
    change(d)
    path = tmp_path / "car.yaml"
    path.write_text(yaml.safe_dump(d))
    return path


@pytest.mark.parametrize("change, fragments", [
    (lambda d: d.update(pt_type={"BEV": {"res": {}}}), ["pt_type BEV has no fuel converter", "allowed HEV"]),
    (lambda d: d["chassis"].pop("drag_coef"), ["no chassis.drag_coef", "allowed a number > 0"]),
    (lambda d: d.update(mass_kilograms=None), ["mass_kilograms = None: allowed a number > 0"]),
    (lambda d: d["pt_type"]["HEV"]["fc"]["eff_interp_from_pwr_out"].update(strategy="Nearest"),
     ["strategy = 'Nearest': allowed 'Linear'"]),
    (lambda d: d["chassis"].update(wheel_radius_meters=2.0),
     ["the imported set does not load", "wheel_radius_m = 2.0: allowed in [0.1, 1]"]),
], ids=["a battery-electric car", "no drag coefficient", "mass not a number", "a nearest-neighbour efficiency curve",
        "a wheel radius the set refuses"])
def test_bad_fastsim_files_are_one_line_errors_and_write_nothing(tmp_path, change, fragments):
    proc = _import(tmp_path, _variant(tmp_path, change))
    assert_one_line_error(proc, *fragments)
    assert not (tmp_path / "prius.toml").exists() and not list(tmp_path.glob(".prius*"))


def test_import_refuses_an_existing_file_malformed_yaml_and_other_formats(tmp_path):
    (tmp_path / "prius.toml").write_text("keep me")
    assert_one_line_error(_import(tmp_path), "already exists; pass --overwrite")
    assert (tmp_path / "prius.toml").read_text() == "keep me"
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    assert_one_line_error(_import(tmp_path, bad, out="x.toml"), "malformed YAML")
    assert_one_line_error(run_cli("vehicle", "import", "advisor", str(PRIUS), "--out", str(tmp_path / "y.toml")),
                          "allowed the format fastsim")
    assert_one_line_error(_import(tmp_path, PRIUS, out="y.txt"), "allowed a .toml file")
    assert_one_line_error(run_cli("vehicle", "show", "series-hev", "--out", str(tmp_path / "z.toml")),
                          "go with import only")


class _FakeFastsim:
    """A stand-in for the optional ``fastsim`` package: its vehicle lookup, serving the Prius fixture's YAML with its
    arrays as plain lists (the form FASTSim 3.1's ``Vehicle.to_yaml`` writes), so the lookup by name runs in CI
    without the package."""
    __version__ = "3.1.0"

    class Vehicle:
        @staticmethod
        def list_resources():
            return [Path("2016_TOYOTA_Prius_Two.yaml"), Path("2022 Tesla Model 3 RWD thrml.yaml")]

        @staticmethod
        def from_resource(name):
            d = yaml.safe_load(PRIUS.read_text())
            if name.startswith("2022 Tesla"):                 # a battery-electric car: no fuel converter
                d["pt_type"] = {"BEV": {"res": d["pt_type"]["HEV"]["res"]}}
            else:
                assert name == "2016_TOYOTA_Prius_Two.yaml", name
                hev = d["pt_type"]["HEV"]
                for interp in (hev["fc"]["eff_interp_from_pwr_out"]["data"], hev["em"]["eff_interp_achieved"]["data"]):
                    interp["grid"] = [interp["grid"][0]["data"]]
                    interp["values"] = interp["values"]["data"]

            class V:
                def to_yaml(self):
                    return yaml.safe_dump(d)
            return V()


def test_a_vehicle_fastsim_ships_imports_by_its_name(tmp_path, monkeypatch):
    import sys
    monkeypatch.setitem(sys.modules, "fastsim", _FakeFastsim)
    by_name = run_cli("vehicle", "import", "fastsim", "2016 toyota prius two", "--out", str(tmp_path / "prius.toml"))
    assert by_name.returncode == 0, by_name.stderr
    by_file = _import(tmp_path, PRIUS, out="prius-file.toml")
    assert by_file.returncode == 0, by_file.stderr
    text = (tmp_path / "prius.toml").read_text()
    assert "2016_TOYOTA_Prius_Two.yaml (shipped with FASTSim 3.1.0)" in text.splitlines()[0]
    body = [ln for ln in text.splitlines() if not ln.startswith(("#", "name ="))]
    assert body == [ln for ln in (tmp_path / "prius-file.toml").read_text().splitlines()
                    if not ln.startswith(("#", "name ="))]              # the same set as from the vehicle's file
    assert_one_line_error(run_cli("vehicle", "import", "fastsim", "2017 prius", "--out", str(tmp_path / "x.toml")),
                          "ships no vehicle of that name", "2016_TOYOTA_Prius_Two, 2022 Tesla Model 3 RWD thrml")
    assert_one_line_error(run_cli("vehicle", "import", "fastsim", "2022 Tesla Model 3 RWD thrml", "--out",
                                  str(tmp_path / "x.toml")), "has no fuel converter")
    monkeypatch.setitem(sys.modules, "fastsim", None)                    # not installed
    assert_one_line_error(run_cli("vehicle", "import", "fastsim", "2016_TOYOTA_Prius_Two", "--out",
                                  str(tmp_path / "x.toml")), "FASTSim", "is not installed", "dp_hev[fastsim]")
    assert not (tmp_path / "x.toml").exists()


def test_fastsims_own_prius_imports_as_the_fixture_does(tmp_path):
    """With the real package (the dev extra): FASTSim's shipped 2016 Prius Two gives the set the fixture's keys give."""
    pytest.importorskip("fastsim")
    proc = run_cli("vehicle", "import", "fastsim", "2016_TOYOTA_Prius_Two", "--out", str(tmp_path / "prius.toml"))
    assert proc.returncode == 0, proc.stderr
    assert _import(tmp_path, PRIUS, out="prius-file.toml").returncode == 0
    strip = lambda p: [ln for ln in p.read_text().splitlines() if not ln.startswith(("#", "name ="))]  # noqa: E731
    assert strip(tmp_path / "prius.toml") == strip(tmp_path / "prius-file.toml")


def test_the_shipped_second_vehicle_is_what_the_importer_writes(tmp_path):
    """prius-2016 (the shipped second vehicle) is the importer's output for the fixture, unedited: re-imported now, the
    same set key for key (its own name aside)."""
    assert _import(tmp_path, PRIUS, out="prius-2016.toml").returncode == 0
    now, shipped = load_parameters(tmp_path / "prius-2016.toml"), load_parameters("prius-2016")
    assert now.to_dict() == shipped.to_dict()
