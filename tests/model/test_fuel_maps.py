"""Map-based engine-generator models (docs/model.md §7): the fuel table, the engine map and its least-fuel line
(against brute force over the map), map files (CSV, MATLAB) and the one-line errors of bad maps."""
import math
from pathlib import Path

import numpy as np
import pytest

from dp_hev import load_parameters
from dp_hev.errors import InputError
from dp_hev.model import powertrain as pt
from dp_hev.model import powertrain_reference as ref
from dp_hev.model.fuel_maps import EngineMap, bilinear, least_fuel_line

PARAMS = Path(__file__).resolve().parents[2] / "dp_hev" / "model" / "params"


def _illustrative():
    """The formula the shipped illustrative map states in its header."""
    w = np.linspace(105.0, 630.0, 11)
    t = np.linspace(0.0, 150.0, 16)
    tmax = 150 - 10 * ((w - 400) / 230) ** 2
    eta = 0.40 - 0.06 * ((w - 300) / 300) ** 2
    fuel = (w[:, None] * t[None, :] + (w * (25 + 0.02 * w))[:, None]) / (eta[:, None] * 44e6)
    return w, t, fuel, tmax


def _write(tmp_path, text, name="car.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_shipped_illustrative_map_is_its_stated_formula():
    em = load_parameters("series-hev-engine-map").primary_source.engine_map
    w, t, fuel, tmax = _illustrative()
    np.testing.assert_allclose(em.speed_rad_per_s, w, rtol=1e-6)
    np.testing.assert_allclose(em.torque_N_m, t, rtol=1e-6)
    np.testing.assert_allclose(em.fuel_rate_kg_per_s, fuel, rtol=1e-5)
    np.testing.assert_allclose(em.torque_max_N_m, tmax, rtol=1e-5)


def test_least_fuel_line_against_brute_force_over_the_map():
    """Every point of the map inside its full-load curve burns at least the line's fuel at its power (the line is
    a lower envelope), and every point of the line is an operating point of the map (it is attained)."""
    ps = load_parameters("series-hev-engine-map").primary_source
    em, line = ps.engine_map, ps.derived_line()
    ws, ts, grid = (np.asarray(a) for a in (em.speed_rad_per_s, em.torque_N_m, em.fuel_rate_kg_per_s))
    rng = np.random.default_rng(7)
    w = rng.uniform(ws[0], ws[-1], 200_000)
    t = rng.uniform(0.0, 1.0, w.size) * np.interp(w, ws, em.torque_max_N_m)
    t[:2000] = np.interp(w[:2000], ws, em.torque_max_N_m)               # full-load points too
    pg = em.generator_efficiency * w * t
    fuel = bilinear(ws, ts, grid, w, t)
    on_line = np.interp(pg, line.electrical_power_W, line.fuel_rate_kg_per_s)
    assert np.all(on_line <= fuel * (1 + 1e-4))
    # the brute force's own least fuel per power bin is close above the line (nothing much lower was missed, and the
    # line is not far below what the map can do)
    bins = np.linspace(0.0, line.electrical_power_W[-1], 41)
    which = np.digitize(pg, bins)
    for b in range(1, bins.size):
        sel = which == b
        k = np.argmin(fuel[sel])
        assert fuel[sel][k] >= np.interp(pg[sel][k], line.electrical_power_W, line.fuel_rate_kg_per_s) * (1 - 3e-4)
    # attained: the line's speed and torque are inside the map and give its power and fuel
    assert np.all(line.torque_N_m <= np.interp(line.speed_rad_per_s, ws, em.torque_max_N_m) * (1 + 1e-9))
    np.testing.assert_allclose(em.generator_efficiency * line.speed_rad_per_s * line.torque_N_m,
                               line.electrical_power_W, atol=1e-3)
    np.testing.assert_allclose(bilinear(ws, ts, grid, line.speed_rad_per_s, line.torque_N_m), line.fuel_rate_kg_per_s,
                               rtol=1e-4)
    assert np.all(np.diff(line.fuel_rate_kg_per_s) >= 0)
    # the top: the most the map gives (generator x full load), never extrapolated
    top = np.max(em.generator_efficiency * w[:2000] * t[:2000])
    assert top <= line.electrical_power_W[-1] * (1 + 1e-9)


def test_a_generator_map_lowers_the_line_where_it_is_less_efficient():
    w, t, fuel, tmax = _illustrative()
    em = EngineMap(tuple(w), tuple(t), tuple(tmax), tuple(map(tuple, fuel)), generator_efficiency=0.92)
    from dp_hev.model.fuel_maps import GeneratorMap
    eff = np.full((w.size, t.size), 0.92)
    eff[:, t > 100] = 0.80                                   # worse at high torque
    gm = GeneratorMap(tuple(w), tuple(t), tuple(map(tuple, eff)))
    a, b = least_fuel_line(em), least_fuel_line(em, gm)
    assert b.electrical_power_W[-1] < a.electrical_power_W[-1]          # less electrical output at full load
    p = np.linspace(1e3, 0.9 * b.electrical_power_W[-1], 50)
    qa = np.interp(p, a.electrical_power_W, a.fuel_rate_kg_per_s)
    qb = np.interp(p, b.electrical_power_W, b.fuel_rate_kg_per_s)
    assert np.all(qb >= qa * (1 - 1e-9)) and np.any(qb > qa * 1.01)


def test_fuel_table_kernel_against_its_twin_and_the_linear_line():
    params = load_parameters("series-hev-engine-map")
    c = params.kernel_constants("ft")
    assert c.fuel_model == 1.0 and c.fuel_pg_W[0] == 0.0 and c.fuel_pg_W[-1] == pytest.approx(80e3)
    pg = np.concatenate([np.linspace(0.0, 80e3, 997), c.fuel_pg_W])
    kernel = np.array([pt.fuel_rate(p, c) for p in pg])
    np.testing.assert_allclose(kernel, ref.fuel_rate(pg, c), rtol=1e-14, atol=0)
    assert c.idle_fuel_kg_per_s == c.fuel_q_kg_per_s[0]
    # the linear model is a two-point line through the same formula
    lin = load_parameters("series-hev").kernel_constants("ft")
    assert lin.fuel_model == 0.0 and lin.fuel_pg_W.tolist() == [0.0, 80e3]
    assert pt.fuel_rate(12345.0, lin) == lin.idle_fuel_kg_per_s + 12345.0 / lin.fuel_J_per_kg_eff


def test_linear_record_unchanged_so_run_identities_stay():
    d = load_parameters("series-hev").to_dict()["primary_source"]
    assert set(d) == {"idle_fuel_rate_kg_per_s", "fuel_heating_value_J_per_kg", "conversion_coefficient",
                      "rectifier_efficiency", "generator_power_max_W", "fuel_density_kg_per_L", "start_stop",
                      "start_penalty_kg"}


def test_map_set_records_the_map_itself_and_round_trips(tmp_path):
    """A store records the merged set: the arrays of the map file, not its path (self-describing)."""
    from dp_hev.model.parameters import parameters_from_dict
    params = load_parameters("series-hev-engine-map")
    d = params.to_dict()
    assert d["primary_source"]["model"] == "map" and "file" not in d["primary_source"]["engine_map"]
    again = parameters_from_dict(d, where="record")
    assert again == params
    np.testing.assert_array_equal(again.primary_source.operating_line()[1], params.primary_source.operating_line()[1])


def test_csv_and_mat_files_give_the_same_set(tmp_path):
    from scipy.io import savemat
    w, t, fuel, tmax = _illustrative()
    savemat(tmp_path / "engine.mat", {"speed_rpm": w * 30 / math.pi, "torque_N_m": t,
                                      "fuel_rate_g_per_s": (fuel * 1e3).T,        # (torques, speeds): transposed
                                      "torque_max_N_m": tmax})
    a = load_parameters(_write(tmp_path, 'extends = "series-hev"\n[primary_source]\nmodel = "map"\n'
                               '[primary_source.engine_map]\nfile = "engine.mat"\ngenerator_efficiency = 0.92\n'))
    b = load_parameters("series-hev-engine-map")
    np.testing.assert_allclose(a.primary_source.engine_map.fuel_rate_kg_per_s, b.primary_source.engine_map.fuel_rate_kg_per_s,
                               rtol=1e-5)
    np.testing.assert_allclose(a.primary_source.operating_line()[1], b.primary_source.operating_line()[1], rtol=1e-5)
    # a table from a CSV in kW and g/s, rows in any order
    (tmp_path / "line.csv").write_text("electrical_power_kW,fuel_rate_g_per_s\n80,6.0\n0,0.25\n40,3.0\n")
    c = load_parameters(_write(tmp_path, 'extends = "series-hev"\n[primary_source]\nmodel = "table"\n'
                               '[primary_source.fuel_table]\nfile = "line.csv"\n', "t.toml"))
    p, q = c.primary_source.operating_line()
    assert p.tolist() == [0.0, 40e3, 80e3] and q.tolist() == pytest.approx([0.25e-3, 3.0e-3, 6.0e-3])


@pytest.mark.parametrize("body, message", [
    ('model = "table"\n', "model = 'table': allowed with a [primary_source.fuel_table] table"),
    ('model = "tabel"\n', 'allowed "linear" or "table" or "map"'),
    ('[primary_source.fuel_table]\nelectrical_power_W = [0, 80000]\nfuel_rate_kg_per_s = [0.0002, 0.006]\n',
     'fuel_table = \'a table\': allowed only with model = "table" (model = "linear")'),
    ('model = "table"\n[primary_source.fuel_table]\nelectrical_power_W = [0, 50000]\nfuel_rate_kg_per_s = [0.0002, 0.004]\n',
     "generator_power_max_W = 80000.0: allowed <= 50000 W, the most the fuel_table give"),
    ('model = "table"\n[primary_source.fuel_table]\nelectrical_power_W = [0, 90000, 80000]\nfuel_rate_kg_per_s = [0.0002, 0.004, 0.005]\n',
     "[primary_source.fuel_table]: electrical_power_W = [0.0, 90000.0, 80000.0]: allowed strictly increasing values"),
    ('model = "table"\n[primary_source.fuel_table]\nelectrical_power_W = [0, 90000]\nfuel_rate_kg_per_s = [0.005, 0.004]\n',
     "allowed values that do not fall as the power grows"),
    ('model = "table"\n[primary_source.fuel_table]\nelectrical_power_W = [10, 90000]\nfuel_rate_kg_per_s = [0.0002, 0.004]\n',
     "allowed a first point at 0 W"),
    ('model = "table"\n[primary_source.fuel_table]\nfile = "missing.csv"\n', "missing.csv: map file not found"),
    ('model = "table"\n[primary_source.fuel_table]\nfile = "line.txt"\n', "allowed a .csv or .mat file"),
    ('model = "map"\n[primary_source.engine_map]\nspeed_rad_per_s = [100, 600]\ntorque_N_m = [0, 150]\n'
     'fuel_rate_kg_per_s = [[0.0002, 0.003], [0.001, 0.008]]\ntorque_max_N_m = [140, 140]\n',
     "engine_map.generator_efficiency = None: allowed a number in (0, 1], or a [primary_source.generator_map] table"),
    ('model = "map"\n[primary_source.engine_map]\nspeed_rad_per_s = [100, 600]\ntorque_N_m = [0, 150]\n'
     'fuel_rate_kg_per_s = [[0.0002, 0.003]]\ntorque_max_N_m = [140, 140]\ngenerator_efficiency = 0.9\n',
     "[primary_source.engine_map]: fuel_rate_kg_per_s = 'an array of shape (1, 2)': allowed shape (speeds, torques) = (2, 2)"),
    ('model = "map"\n[primary_source.engine_map]\nspeed_rad_per_s = [100, 600]\ntorque_N_m = [0, 150]\n'
     'fuel_rate_kg_per_s = [[0.0002, 0.003], [0.001, 0.008]]\ntorque_max_N_m = [140, 160]\ngenerator_efficiency = 0.9\n',
     "allowed values <= the map's largest torque 150 N m (never extrapolated)"),
    ('model = "map"\n[primary_source.engine_map]\nspeed_rad_per_s = [100, 600]\ntorque_N_m = [0, 150]\n'
     'fuel_rate_kg_per_s = [[0.0002, 0.003], [0.001, 0.0008]]\ntorque_max_N_m = [140, 140]\ngenerator_efficiency = 0.9\n',
     "allowed fuel rates that do not fall as the torque grows"),
    ('model = "map"\n[primary_source.engine_map]\nspeed_rad_per_s = [100, 600]\ntorque_N_m = [0, 150]\n'
     'fuel_rate_kg_per_s = [[0.0002, 0.003], [0.001, 0.008]]\ntorque_max_N_m = [140, 140]\ngenerator_efficiency = 0.9\n',
     "generator_power_max_W = 80000.0: allowed <= 75600 W, the most the engine and generator maps give"),
])
def test_bad_maps_are_one_line_errors(tmp_path, body, message):
    path = _write(tmp_path, 'extends = "series-hev"\n[primary_source]\n' + body)
    with pytest.raises(InputError) as err:
        load_parameters(path)
    assert message in str(err.value) and "\n" not in str(err.value), str(err.value)
    assert str(path) in str(err.value) or "missing.csv" in str(err.value)


def test_bad_map_files_are_one_line_errors(tmp_path):
    cases = {
        "speed_rad_per_s,torque_N_m,fuel_rate_kg_per_s,torque_max_N_m\n100,0,0.1,100\n100,100,0.2,100\n600,0,0.3,100\n":
            "3 rows are not a full grid of 2 speeds x 2 torques",
        "speed_rad_per_s,torque_N_m,fuel_rate_kg_per_s\n100,0,0.1\n100,x,0.2\n":
            "row 3, column 'torque_N_m': 'x' is not a number",
        "speed_rad_per_s,torque_N_m,fuel_rate_kg_per_s\n100,0,0.1\n100,100,0.2\n600,0,0.3\n600,100,0.4\n":
            "no column or variable 'torque_max_N_m'",
    }
    for text, message in cases.items():
        (tmp_path / "m.csv").write_text(text)
        path = _write(tmp_path, 'extends = "series-hev"\n[primary_source]\nmodel = "map"\n'
                                '[primary_source.engine_map]\nfile = "m.csv"\ngenerator_efficiency = 0.9\n')
        with pytest.raises(InputError) as err:
            load_parameters(path)
        assert message in str(err.value) and "\n" not in str(err.value), str(err.value)


def _as_bsfc(w, t, fuel):
    """The illustrative map as BSFC (g/kWh) at its torques > 0 and the fuel rate at zero torque."""
    bsfc = fuel[:, 1:] / (w[:, None] * t[None, 1:]) * 3.6e9
    return bsfc, fuel[:, 0]


def test_a_bsfc_map_is_the_fuel_rate_map_it_describes():
    w, t, fuel, tmax = _illustrative()
    bsfc, q0 = _as_bsfc(w, t, fuel)
    a = EngineMap(tuple(w), tuple(t), tuple(tmax), tuple(map(tuple, fuel)), generator_efficiency=0.92)
    b = EngineMap(tuple(w), tuple(t[1:]), tuple(tmax), bsfc_g_per_kWh=tuple(map(tuple, bsfc)),
                  fuel_rate_zero_torque_kg_per_s=tuple(q0), generator_efficiency=0.92)
    _, tb, fb = b.fuel_grid()
    np.testing.assert_allclose(tb, t, rtol=0, atol=0)
    np.testing.assert_allclose(fb, fuel, rtol=1e-13)
    la, lb = least_fuel_line(a), least_fuel_line(b)
    np.testing.assert_allclose(lb.electrical_power_W, la.electrical_power_W, rtol=1e-12)
    np.testing.assert_allclose(lb.fuel_rate_kg_per_s, la.fuel_rate_kg_per_s, rtol=1e-12)


def test_a_bsfc_map_from_a_csv(tmp_path):
    w, t, fuel, tmax = _illustrative()
    bsfc, q0 = _as_bsfc(w, t, fuel)
    rows = ["speed_rpm,torque_N_m,bsfc_g_per_kWh,torque_max_N_m,fuel_rate_zero_torque_g_per_s"]
    for i in range(w.size):
        for j in range(1, t.size):
            rows.append(f"{w[i] * 30 / np.pi:.12g},{t[j]:.12g},{bsfc[i, j - 1]:.12g},{tmax[i]:.12g},{q0[i] * 1e3:.12g}")
    (tmp_path / "bsfc.csv").write_text("\n".join(rows) + "\n")
    path = _write(tmp_path, 'extends = "series-hev"\n[primary_source]\nmodel = "map"\n'
                            '[primary_source.engine_map]\nfile = "bsfc.csv"\ngenerator_efficiency = 0.92\n')
    em = load_parameters(path).primary_source.engine_map
    assert em.fuel_rate_kg_per_s is None and em.bsfc_g_per_kWh is not None
    np.testing.assert_allclose(em.fuel_grid()[2], fuel, rtol=1e-9)


@pytest.mark.parametrize("body, message", [
    ('torque_N_m = [0, 150]\nfuel_rate_kg_per_s = [[0.0002, 0.003], [0.001, 0.008]]\n'
     'bsfc_g_per_kWh = [[300, 250], [280, 240]]\n', "exactly one of fuel_rate_kg_per_s and bsfc_g_per_kWh"),
    ('torque_N_m = [0, 150]\n', "exactly one of fuel_rate_kg_per_s and bsfc_g_per_kWh"),
    ('torque_N_m = [0, 150]\nbsfc_g_per_kWh = [[300, 250], [280, 240]]\nfuel_rate_zero_torque_kg_per_s = [1e-4, 3e-4]\n',
     "torques > 0 with bsfc_g_per_kWh"),
    ('torque_N_m = [50, 150]\nbsfc_g_per_kWh = [[300, 250], [280, 240]]\n', "fuel_rate_zero_torque_kg_per_s = 'missing'"),
    ('torque_N_m = [50, 150]\nbsfc_g_per_kWh = [[300, 250], [280, -240]]\nfuel_rate_zero_torque_kg_per_s = [1e-4, 3e-4]\n',
     "allowed finite values > 0"),
    ('torque_N_m = [50, 150]\nbsfc_g_per_kWh = [[300, 250], [280, 240]]\nfuel_rate_zero_torque_kg_per_s = [1e-4, 2e-4, 3e-4]\n',
     "allowed one value per map speed (2)"),
    ('torque_N_m = [0, 150]\nfuel_rate_kg_per_s = [[0.0002, 0.003], [0.001, 0.008]]\nfuel_rate_zero_torque_kg_per_s = [1e-4, 3e-4]\n',
     "allowed only with bsfc_g_per_kWh"),
])
def test_bad_bsfc_maps_are_one_line_errors(tmp_path, body, message):
    path = _write(tmp_path, 'extends = "series-hev"\n[primary_source]\nmodel = "map"\n[primary_source.engine_map]\n'
                            'speed_rad_per_s = [100, 600]\ntorque_max_N_m = [140, 140]\ngenerator_efficiency = 0.9\n'
                            + body)
    with pytest.raises(InputError) as err:
        load_parameters(path)
    assert message in str(err.value) and "\n" not in str(err.value), str(err.value)
