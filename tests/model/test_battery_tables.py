"""The battery given as open-circuit voltage and resistances over SoC (docs/model.md §9): loading and checks, the
kernels against their NumPy twins, the Bellman backup exact on the SoC nodes, and a solve whose trajectory re-simulates."""
import numpy as np
import pytest

from dp_hev.dp import bellman as bl
from dp_hev.dp import bellman_reference as blr
from dp_hev.dp.backward import stage_table
from dp_hev.dp.discretisation import discretise
from dp_hev.dp.grid import Grid
from dp_hev.errors import InputError
from dp_hev.mission.scenario import load_scenario
from dp_hev.model import powertrain as pt
from dp_hev.model import powertrain_reference as ref
from dp_hev.model.parameters import load_parameters

TABLE = "series-hev-battery-table"


@pytest.fixture(scope="module")
def table_params():
    return load_parameters(TABLE)


def _write(tmp_path, text, name="car.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_the_shipped_table_loads_with_its_file_inlined(table_params):
    b = table_params.battery
    assert b.model == "table" and len(b.table.soc) == 11
    voc, r_dis, r_chg = b.at([0.65])
    assert voc[0] == pytest.approx(300.0, rel=1e-4) and r_dis[0] == pytest.approx(0.2056)
    # the record holds the arrays (a store records the table itself), and the constant model is written as before
    d = table_params.to_dict()
    assert d["battery"]["model"] == "table" and len(d["battery"]["table"]["open_circuit_voltage_V"]) == 11
    assert "model" not in load_parameters().to_dict()["battery"]


def test_stored_energy_is_the_integral_of_the_voltage(table_params):
    b = table_params.battery
    s = np.linspace(0.52, 0.77, 20001)
    numeric = b.capacity_C * np.trapezoid(b.at(s)[0], s)
    assert b.stored_energy_J(0.52, 0.77) == pytest.approx(numeric, rel=1e-7)
    assert b.stored_energy_J(0.77, 0.52) == pytest.approx(-numeric, rel=1e-7)
    p = load_parameters()
    assert p.battery.stored_energy_J(0.6, 0.7) == pytest.approx(300.0 * 18000.0 * 0.1)


@pytest.mark.parametrize("table, message", [
    ('soc = [0.55, 0.9]\nopen_circuit_voltage_V = [290.0, 310.0]\nresistance_discharge_ohm = [0.2, 0.2]',
     "inside [battery.table] soc"),
    ('soc = [0.0, 0.5, 1.0]\nopen_circuit_voltage_V = [290.0, 300.0]\nresistance_discharge_ohm = [0.2, 0.2, 0.2]',
     "one value per SoC point"),
    ('soc = [0.0, 1.0]\nopen_circuit_voltage_V = [290.0, 310.0]\nresistance_discharge_ohm = [0.2, -0.1]',
     "values > 0"),
    ('soc = [1.0, 0.0]\nopen_circuit_voltage_V = [290.0, 310.0]\nresistance_discharge_ohm = [0.2, 0.2]',
     "strictly increasing"),
    ('soc = [0.0, 1.0]\nopen_circuit_voltage_V = [20.0, 30.0]\nresistance_discharge_ohm = [0.2, 0.2]',
     "discharge_current_max_A"),
])
def test_bad_tables_are_one_line_errors(tmp_path, table, message):
    p = _write(tmp_path, f'extends = "series-hev"\n[battery]\nmodel = "table"\n[battery.table]\n{table}\n')
    with pytest.raises(InputError) as err:
        load_parameters(p)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_a_table_needs_the_table_model_and_the_model_its_table(tmp_path):
    p = _write(tmp_path, 'extends = "series-hev"\n[battery]\nmodel = "table"\n')
    with pytest.raises(InputError, match=r"with a \[battery.table\] table"):
        load_parameters(p)
    p = _write(tmp_path, 'extends = "series-hev"\n[battery.table]\nsoc = [0.0, 1.0]\n'
                         'open_circuit_voltage_V = [290.0, 310.0]\nresistance_discharge_ohm = [0.2, 0.2]\n')
    with pytest.raises(InputError, match='only with model = "table"'):
        load_parameters(p)


def test_a_csv_table_beside_the_file(tmp_path, table_params):
    (tmp_path / "pack.csv").write_text("soc,open_circuit_voltage_V,resistance_discharge_ohm\n"
                                       "1.0,320,0.25\n0.0,280,0.3\n0.5,300,0.2\n")
    p = _write(tmp_path, 'extends = "series-hev"\n[battery]\nmodel = "table"\n[battery.table]\nfile = "pack.csv"\n')
    b = load_parameters(p).battery
    assert b.table.soc == (0.0, 0.5, 1.0)                        # sorted by SoC
    assert b.at([0.75])[0][0] == pytest.approx(310.0)
    assert b.at([0.25])[2][0] == pytest.approx(0.25)             # the charge resistance defaults to the discharge one


def test_kernels_match_the_twins_at_random_socs(table_params):
    c = table_params.kernel_constants("ft")
    rng = np.random.default_rng(7)
    soc = rng.uniform(0.45, 0.85, 3000)                          # beyond the window too (the table's values hold)
    ib = rng.uniform(c.ib_min_A, c.ib_max_A, soc.size)
    got = np.array([pt.battery_voc_rb(i, s, c) for i, s in zip(ib, soc)])
    want = np.array(ref.battery_voc_rb(ib, soc, c)).T
    np.testing.assert_allclose(got, want, rtol=1e-13)
    pbl = np.array([pt.battery_low_side_power(i, s, c) for i, s in zip(ib, soc)])
    np.testing.assert_allclose(pbl, ref.battery_low_side_power(ib, soc, c), rtol=1e-12, atol=1e-9)
    back = np.array([pt.battery_current(p, s, c) for p, s in zip(pbl, soc)])
    np.testing.assert_allclose(back, ib, rtol=1e-9, atol=1e-9)    # the current is the power's inverse
    np.testing.assert_allclose(back, ref.battery_current(pbl, soc, c), rtol=1e-10, atol=1e-10)
    # the backups' per-node battery is the kernel's, node by node
    socs = np.linspace(0.5, 0.8, 121)
    nodes = bl.battery_nodes(socs, c)
    want = np.array([[*pt.battery_voc_rb(1.0, s, c), pt.battery_voc_rb(-1.0, s, c)[1]] for s in socs]).T
    np.testing.assert_allclose(nodes[:, :-2], want, rtol=1e-13)
    np.testing.assert_array_equal(nodes[:, -2], want.min(axis=1))
    # the charge resistance acts while charging: at SoC 0.8 it is 0.225 ohm, the discharge one 0.21 ohm
    assert pt.battery_voc_rb(-10.0, 0.8, c)[1] == pytest.approx(0.225)
    assert pt.battery_voc_rb(10.0, 0.8, c)[1] == pytest.approx(0.21)


@pytest.fixture(scope="module")
def tiny_table_disc(table_params):
    sc = load_scenario("straight-1km").with_parameters(table_params)
    g = Grid("t", distance_step_m=10.0, soc_step=0.0025, speed_step_m_per_s=1.0, ratio_step=2.0,
             ratio_search_step=0.5, battery_current_points=9, rollout_current_points=41)
    return sc, g


def _values(rng, shape):
    v = np.cumsum(rng.random(shape), axis=-1)[..., ::-1] * 0.01
    v[rng.random(shape) < 0.15] = np.inf
    return v


@pytest.mark.parametrize("fuel", ["linear", "map"])
@pytest.mark.parametrize("engine", [1.0, 0.0])
@pytest.mark.parametrize("mu", [0.0, 6e-4])
def test_backup_is_exact_on_the_soc_nodes(tiny_table_disc, table_params, mu, engine, fuel):
    """The kernel's per-node battery (voltage, resistance, pure-electric current) against the twin, which evaluates
    the battery at every node by np.interp over the table; with the paper's fuel line (the branch-free loop) and
    with an engine map's operating line (the loop through stage_cost)."""
    sc, g = tiny_table_disc
    if fuel == "map":
        em = load_parameters("series-hev-engine-map")
        sc = sc.with_parameters(em.replace(**{"battery.model": "table",
                                              "battery.table": table_params.to_dict()["battery"]["table"]}))
        assert sc.parameters.primary_source.model == "map" and sc.parameters.battery.model == "table"
    d = discretise(sc, g)
    t = stage_table(d, 10)
    vn = _values(np.random.default_rng(3), (d.speeds_m_per_s.size, d.socs.size))
    out = np.empty_like(vn)
    counts = np.zeros(vn.shape[0], np.int64)
    bl.backup_speed(vn, t.code, t.p_lo, t.p_hi, t.dt, t.ib_ev, d.ib_grid_A, d.pb_grid_W, d.battery_nodes, d.soc_step,
                    mu, d.constants, out, counts, engine)
    exp = blr.backup_speed(vn, t.code, t.p_lo, t.p_hi, t.dt, t.ib_ev, d.ib_grid_A, d.socs, mu, d.constants, engine)
    np.testing.assert_array_equal(np.isinf(out), np.isinf(exp))
    fin = np.isfinite(exp)
    np.testing.assert_allclose(out[fin], exp[fin], rtol=1e-12, atol=1e-15)
    assert fin.mean() > 0.3 and counts.sum() > 0


def test_ratio_state_backup_matches_the_twin(tiny_table_disc):
    sc, g = tiny_table_disc
    d = discretise(sc.with_transmission("cvt"), g, "state")
    t = stage_table(d, 5)
    vn = _values(np.random.default_rng(4), (d.ratios.size, d.speeds_m_per_s.size, d.socs.size))
    out = np.empty_like(vn)
    counts = np.zeros(vn.shape[0] * vn.shape[1], np.int64)
    bl.backup_ratio_state(vn, t.code, t.p_lo, t.p_hi, t.dt, t.ib_ev, d.ib_grid_A, d.pb_grid_W, d.battery_nodes,
                          d.soc_step, 4e-4, d.constants, out, counts)
    exp = blr.backup_ratio_state(vn, t.code, t.p_lo, t.p_hi, t.dt, t.ib_ev, d.ib_grid_A, d.socs, 4e-4, d.constants)
    np.testing.assert_array_equal(np.isinf(out), np.isinf(exp))
    fin = np.isfinite(exp)
    np.testing.assert_allclose(out[fin], exp[fin], rtol=1e-12, atol=1e-15)


def test_a_flat_table_is_the_constant_battery(tiny_table_disc):
    """A table whose voltage and resistances are the constants: the per-node path gives the constant path's values."""
    sc, g = tiny_table_disc
    const = load_parameters()
    b = const.battery
    flat = const.replace(**{"battery.model": "table", "battery.table": {
        "soc": [0.0, 1.0], "open_circuit_voltage_V": [b.open_circuit_voltage_V] * 2,
        "resistance_discharge_ohm": [b.internal_resistance_ohm] * 2}})
    outs = []
    for p in (const, flat):
        d = discretise(sc.with_parameters(p), g)
        t = stage_table(d, 12)
        vn = _values(np.random.default_rng(5), (d.speeds_m_per_s.size, d.socs.size))
        out = np.empty_like(vn)
        bl.backup_speed(vn, t.code, t.p_lo, t.p_hi, t.dt, t.ib_ev, d.ib_grid_A, d.pb_grid_W, d.battery_nodes,
                        d.soc_step, 3e-4, d.constants, out, np.zeros(vn.shape[0], np.int64))
        outs.append(out)
    np.testing.assert_array_equal(np.isinf(outs[0]), np.isinf(outs[1]))
    fin = np.isfinite(outs[0])
    np.testing.assert_allclose(outs[1][fin], outs[0][fin], rtol=1e-12)


def test_the_compare_command_refuses_a_table_in_one_line(table_params):
    from dp_hev.continuous.nlp import check_nlp_model
    with pytest.raises(InputError, match="constant-voltage battery only") as err:
        check_nlp_model(table_params)
    assert "\n" not in str(err.value)
