"""Table and map engine-generators through the whole chain (docs/model.md §7): DP backward pass, rollout, stored
details, the continuous reference and `dp-hev vehicle show` — on the 300 m straight (small and quick)."""
import json
import re
from pathlib import Path

import numpy as np
import pytest

from dp_hev import load_parameters, open_run
from dp_hev.runs.store import open_trajectory

from tests.helpers import run_cli

DATA = Path(__file__).resolve().parents[1] / "data"
DOCS = Path(__file__).resolve().parents[2] / "docs"


def _scenario(tmp_path, parameters: str) -> Path:
    text = (DATA / "legacy-straight-300m.toml").read_text()
    p = tmp_path / "s300.toml"
    p.write_text(text.replace('parameters = "series-hev"', f'parameters = "{parameters}"'))
    return p


def _solve(tmp_path, scenario, name, *extra):
    out = tmp_path / f"{name}.zarr"
    proc = run_cli("solve", str(scenario), "--grid", "coarse", "--out", str(out), "--json", "--quiet", *extra)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout), out


@pytest.mark.slow
def test_a_table_on_the_linear_line_solves_as_the_linear_model(tmp_path):
    """The table path (backward pass, rollout, details) is the linear model's wherever the table is that line:
    the paper's line written as a 9-point table gives the same optimum to rounding."""
    lin = load_parameters("series-hev").primary_source
    p = np.linspace(0.0, lin.generator_power_max_W, 9)
    q = lin.idle_fuel_rate_kg_per_s + p / (lin.fuel_heating_value_J_per_kg * lin.conversion_coefficient)
    (tmp_path / "line.toml").write_text(
        'extends = "series-hev"\n[primary_source]\nmodel = "table"\n[primary_source.fuel_table]\n'
        f"electrical_power_W = {p.tolist()}\nfuel_rate_kg_per_s = {[float(x) for x in q]}\n")
    scenario = _scenario(tmp_path, "series-hev")
    a, _ = _solve(tmp_path, scenario, "linear")
    b, store = _solve(tmp_path, scenario, "table", "--parameters", str(tmp_path / "line.toml"))
    assert b["fuel_g"] == pytest.approx(a["fuel_g"], rel=1e-9)
    assert b["fuel_error_estimate_g"] == pytest.approx(a["fuel_error_estimate_g"], rel=1e-6)
    recorded = open_run(store).attrs["parameters"]["primary_source"]
    assert recorded["model"] == "table" and recorded["fuel_table"]["electrical_power_W"] == p.tolist()


@pytest.mark.slow
def test_map_model_solves_on_its_line_and_the_bracket_holds_the_continuous_reference(tmp_path):
    """An engine-map set: every rolled-out stage's fuel rate is the derived line's at its generator power, the
    store records the map, and the continuous reference (its own converged mesh, a smooth spline of the same
    line) lies inside the DP's bracket [F - E, F]."""
    scenario = _scenario(tmp_path, "series-hev-engine-map")
    proc = run_cli("compare", str(scenario), "--grid", "coarse", "--out", str(tmp_path / "m.zarr"), "--json", "--quiet")
    assert proc.returncode == 0, proc.stderr
    res = json.loads(proc.stdout)
    assert res["reference"]["converged"] and res["reference"]["all_constraints_ok"]
    assert res["gap"]["lower_estimate_below_reference"]
    fuel = res["dp"]["summary"]["fuel_g"]
    assert res["reference"]["fuel_g"] <= fuel * (1 + 1e-6)
    recorded = open_run(tmp_path / "m.zarr").attrs["parameters"]["primary_source"]
    assert recorded["model"] == "map" and len(recorded["engine_map"]["fuel_rate_kg_per_s"]) == 11   # the map itself
    t = open_trajectory(tmp_path / "m.zarr")
    pw, q = load_parameters("series-hev-engine-map").primary_source.operating_line()
    pg = t.generator_power.values
    np.testing.assert_allclose(t.fuel_mass_rate.values, np.interp(pg, pw, q), rtol=1e-12)
    assert np.nanmax(pg) > 0
    # `vehicle show --run` draws the run's generator powers on the engine map, where the line runs them
    proc = run_cli("vehicle", "show", "series-hev-engine-map", "--png", str(tmp_path / "figs"), "--run",
                   str(tmp_path / "m.zarr"))
    assert proc.returncode == 0 and (tmp_path / "figs" / "engine-map.png").stat().st_size > 10_000
    from dp_hev.analysis.plotting import plot_engine_map
    params = load_parameters("series-hev-engine-map")
    ax = plot_engine_map(params, power_points=pg)
    (drawn,) = [ln for ln in ax.get_lines() if ln.get_label() == "run's operating points"]
    line = params.primary_source.derived_line()
    on = pg[pg > 0]
    np.testing.assert_allclose(drawn.get_ydata(), np.interp(on, line.electrical_power_W, line.torque_N_m))
    import matplotlib.pyplot as plt
    plt.close(ax.figure)
    # the linear set on the same mission costs a different fuel: the map is used, not the line
    lin, _ = _solve(tmp_path, _scenario(tmp_path, "series-hev"), "lin")
    assert abs(lin["fuel_g"] - fuel) > 0.05 * fuel


def test_vehicle_show_draws_the_engine_map(tmp_path):
    proc = run_cli("vehicle", "show", "series-hev-engine-map", "--png", str(tmp_path / "figs"))
    assert proc.returncode == 0, proc.stderr
    assert 'model = "map"' in proc.stdout and "engine_map" in proc.stdout
    for name in ("engine-map.png", "fuel-line.png", "motor-map.png", "battery.png"):
        assert (tmp_path / "figs" / name).stat().st_size > 10_000
    proc = run_cli("vehicle", "show", "series-hev", "--png", str(tmp_path / "lin"))
    assert not (tmp_path / "lin" / "engine-map.png").exists()


def test_the_how_to_pages_table_example_loads(tmp_path):
    """The parameter snippet of docs/vehicle.md's table section is a valid set (the docs do not drift)."""
    text = (DOCS / "vehicle.md").read_text()
    section = text.split("### An operating line (a table)")[1].split("### An engine map")[0]
    toml = re.search(r"```toml\n(.*?)```", section, re.S).group(1)
    (tmp_path / "car.toml").write_text('extends = "series-hev"\n' + toml)
    params = load_parameters(tmp_path / "car.toml")
    p, q = params.primary_source.operating_line()
    assert p[-1] == params.primary_source.generator_power_max_W == 60e3 and q[0] == pytest.approx(0.20e-3)
