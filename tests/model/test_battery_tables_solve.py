"""A battery table through the whole tool (docs/model.md §9): a flat table solves to the constant battery's optimum
(route and cycle), the shipped illustrative table's optimum re-simulates through the exact model at its own SoC path,
and the CLI records and draws the table."""
import numpy as np
import pytest

from dp_hev import load_parameters
from dp_hev.dp.cycle_solver import solve_cycle
from dp_hev.dp.grid import load_grid
from dp_hev.dp.solver import SolverSettings, solve
from dp_hev.mission.drive_cycle import load_cycle
from dp_hev.mission.scenario import load_scenario
from dp_hev.validate.evaluate import evaluate

from tests.helpers import run_cli_in_process

pytestmark = pytest.mark.slow

SETTINGS = SolverSettings(error_estimate=False)      # the same problem twice: the estimate is not compared


def _flat(params):
    b = params.battery
    return params.replace(**{"battery.model": "table", "battery.table": {
        "soc": [0.0, 0.5, 1.0], "open_circuit_voltage_V": [b.open_circuit_voltage_V] * 3,
        "resistance_discharge_ohm": [b.internal_resistance_ohm] * 3}})


def test_a_flat_table_solves_to_the_constant_batterys_optimum():
    """Every path that reads the battery (the backups per node, the rollout, the trajectory's powers and losses)
    gives the constant battery's numbers when the table is flat."""
    const = load_parameters()
    sols = [solve(load_scenario("straight-1km", transmission="ft", parameters=p), load_grid("coarse"), SETTINGS)
            for p in (const, _flat(const))]
    a, b = (s.summary for s in sols)
    assert b["fuel_g"] == pytest.approx(a["fuel_g"], rel=1e-9)
    assert b["soc_final"] == pytest.approx(a["soc_final"], abs=1e-9)
    for name in ("battery_power", "loss_battery", "battery_chemical_energy"):
        np.testing.assert_allclose(sols[1].trajectory[name].values, sols[0].trajectory[name].values, rtol=1e-7,
                                   atol=1e-6)
    cycle = load_cycle("wltc3b")
    c0 = solve_cycle(cycle, const, "cvt", load_grid("coarse"), error_estimate=False)
    c1 = solve_cycle(cycle, _flat(const), "cvt", load_grid("coarse"), error_estimate=False)
    assert c1.summary["fuel_g"] == pytest.approx(c0.summary["fuel_g"], rel=1e-9)


@pytest.fixture(scope="module")
def table_solution():
    sc = load_scenario("straight-1km", transmission="ft", parameters=load_parameters("series-hev-battery-table"))
    return sc, solve(sc, load_grid("coarse"), SETTINGS)


def test_the_tables_optimum_resimulates_at_its_own_soc(table_solution):
    """The exact model re-simulates the optimum (speeds and currents) with the battery at each stage's SoC: the same
    fuel and final SoC, no violation; the battery's energies follow the table's voltage, not a constant."""
    sc, sol = table_solution
    t = sol.trajectory
    ev = evaluate(sc, t[["speed", "battery_current"]], "coarse")
    assert ev.summary["feasible"], ev.violations
    assert ev.summary["fuel_g"] == pytest.approx(sol.summary["fuel_g"], rel=1e-6)
    assert ev.summary["soc_final"] == pytest.approx(sol.summary["soc_final"], abs=1e-9)
    voc = (t.battery_chemical_energy / (t.battery_current * t.stage_time)).values
    on = np.abs(t.battery_current.values) > 1.0
    b = sc.parameters.battery
    np.testing.assert_allclose(voc[on], b.at(t.soc.values[:-1][on])[0], rtol=1e-9)
    # charge-sustaining at the target, and the SoC-corrected fuel uses the table's stored energy
    assert abs(sol.summary["soc_final"] - sol.summary["soc_initial"]) < 1e-3


def test_the_cli_records_and_draws_the_table(tmp_path):
    out = tmp_path / "b.zarr"
    proc = run_cli_in_process("solve", "straight-1km", "--parameters", "series-hev-battery-table", "--grid", "coarse",
                              "--transmission", "ft", "--out", str(out), "--json", "--quiet")
    assert proc.returncode == 0, proc.stderr
    from dp_hev import open_run
    rec = open_run(out).attrs["parameters"]["battery"]
    assert rec["model"] == "table" and len(rec["table"]["soc"]) == 11
    proc = run_cli_in_process("vehicle", "show", "series-hev-battery-table", "--png", str(tmp_path / "figs"),
                              "--run", str(out))
    assert proc.returncode == 0, proc.stderr
    assert "[battery.table]" in proc.stdout
    for name in ("battery.png", "battery-table.png"):
        assert (tmp_path / "figs" / name).stat().st_size > 10_000
