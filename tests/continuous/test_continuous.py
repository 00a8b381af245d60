"""The continuous optimum (CasADi + IPOPT): smoothing, agreement with the DP, an analytic power-split
optimum, re-simulated constraint satisfaction, and the `dp-hev compare` command."""
import json
from pathlib import Path

import numpy as np
import pytest

import casadi as ca

from dp_hev import load_grid
from dp_hev import load_scenario
from dp_hev import open_run, open_trajectory
from dp_hev import solve
from dp_hev.continuous.nlp import _smooth_eff, solve_continuous
from dp_hev.model.powertrain import (battery_current, battery_low_side_power, dc_power_interval, dcdc_link_power,
                               dcdc_low_side_power, stage_wheel_demand)
from dp_hev.dp.solver import SolverSettings

from tests.helpers import run_cli


def test_smooth_efficiency_error_is_bounded():
    eta, eps = 0.93, 100.0
    x = np.linspace(-5e4, 5e4, 20001)
    xs = ca.SX.sym("x")
    f = ca.Function("f", [xs], [_smooth_eff(xs, eta, eps)])
    smooth = np.array(f(x)).ravel()
    exact = np.where(x > 0, eta * x, x / eta)
    assert np.max(np.abs(smooth - exact)) <= eps * (1 / eta - eta) / 2 * (1 + 1e-9)
    # away from zero the error decays like eps^2 / (2 |x|)
    far = np.abs(x) > 10 * eps
    bound = (1 / eta - eta) / 2 * eps ** 2 / (2 * np.abs(x[far]))
    assert np.all(np.abs(smooth - exact)[far] <= bound * 1.01)


@pytest.fixture(scope="module", params=[("ft", "fixed"), ("cvt", "state")])
def dp_and_continuous(request):
    tr, mode = request.param
    sc = load_scenario("straight-1km", transmission=tr)
    sol = solve(sc, load_grid("coarse"), SolverSettings(ratio_mode=mode))
    cs = solve_continuous(sc, sol.disc, sol.trajectory, trip_time_s=sol.summary["trip_time_s"],
                          soc_final=sol.summary["soc_final"])
    return sol, cs


@pytest.mark.slow
def test_continuous_converges_and_bounds_the_dp(dp_and_continuous):
    sol, cs = dp_and_continuous
    s = cs.summary
    assert s["ipopt_status"] == "Solve_Succeeded"
    # the continuous optimum of the same transcription is no worse than the DP (up to the smoothing)
    # and not implausibly better (the DP's quantisation error on the coarse grid is a few percent)
    assert s["fuel_g"] <= sol.summary["fuel_g"] * (1 + 5e-4)
    assert s["fuel_g"] >= sol.summary["fuel_g"] * 0.95
    # smoothing error, measured by the exact re-simulation, is small
    assert abs(s["nlp_fuel_g"] / s["fuel_g"] - 1) < 5e-4
    assert s["trip_time_s"] == pytest.approx(sol.summary["trip_time_s"], rel=1e-6)
    assert s["soc_final"] == pytest.approx(sol.summary["soc_final"], abs=1e-6)


@pytest.mark.slow      # a coarse DP solve and an IPOPT solve each (the fixture, ~6 s for the CVT)
def test_continuous_solution_satisfies_every_constraint_when_resimulated(dp_and_continuous):
    _, cs = dp_and_continuous
    bad = {k: v for k, v in cs.violations.items() if not v["ok"]}
    assert not bad
    assert cs.summary["all_constraints_ok"]


@pytest.mark.slow      # a coarse DP solve and an IPOPT solve each (the fixture, ~6 s for the CVT)
def test_continuous_trajectory_has_the_dp_variables(dp_and_continuous):
    sol, cs = dp_and_continuous
    missing = set(sol.trajectory.data_vars) - set(cs.trajectory.data_vars) - {"ratio_node"}
    assert not missing
    for name, var in cs.trajectory.data_vars.items():
        assert "units" in var.attrs and "long_name" in var.attrs, name


def _water_filling_optimum(sc, disc, v):
    """Optimal split for a prescribed speed profile, computed independently of the NLP.

    With fuel linear in Pg and the battery's DC-link power pb(ib) concave, charge-sustaining: absorb the
    most regeneration the motor allows whenever braking, and spend the charge at one equal current over
    the motoring stages (Jensen), capped where the stage's demand is smaller than that battery power.
    """
    c = disc.constants
    K = disc.n_stages
    p_lo, dt = np.empty(K), np.empty(K)
    for k in range(K):
        pw, dt[k], _ = stage_wheel_demand(v[k], v[k + 1], disc.stage_length_m[k], 0.0, c)
        wm = disc.ratios[0] * 0.5 * (v[k] + v[k + 1]) / c.wheel_radius_m
        p_lo[k] = dc_power_interval(wm, pw, c)[0]
    regen = p_lo < 0
    ib = np.zeros(K)
    ib[regen] = [max(c.ib_min_A, battery_current(dcdc_low_side_power(p, c), 0.65, c)) for p in p_lo[regen]]
    charge = -np.sum(ib[regen] * dt[regen])

    def spend(i_star):
        pb_star = dcdc_link_power(battery_low_side_power(i_star, 0.65, c), c)
        out = np.array([i_star if p >= pb_star else battery_current(dcdc_low_side_power(p, c), 0.65, c) for p in p_lo[~regen]])
        return out

    lo, hi = 0.0, c.ib_max_A
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if np.sum(spend(mid) * dt[~regen]) < charge:
            lo = mid
        else:
            hi = mid
    ib[~regen] = spend(0.5 * (lo + hi))
    pb = np.array([dcdc_link_power(battery_low_side_power(i, 0.65, c), c) for i in ib])
    pg = np.maximum(p_lo - pb, 0.0) / c.eta_r
    return float(np.sum(dt * (c.idle_fuel_kg_per_s + pg / c.fuel_J_per_kg_eff)) * 1e3), 0.5 * (lo + hi)


def test_prescribed_speed_split_matches_the_analytic_optimum():
    sc = load_scenario("straight-1km")
    sol = solve(sc, load_grid("coarse"))
    v = sol.trajectory.speed.values
    f_star, i_star = _water_filling_optimum(sc, sol.disc, v)
    cs = solve_continuous(sc, sol.disc, sol.trajectory, fix_speed=True)
    assert cs.summary["ipopt_status"] == "Solve_Succeeded"
    assert cs.summary["fuel_g"] == pytest.approx(f_star, rel=2e-4)
    # the DP's own split on that profile cannot beat the optimum split
    assert sol.summary["fuel_g"] >= f_star * (1 - 1e-9)
    # and the NLP found the structure: one equal discharge current where the generator runs
    ib, pg = cs.trajectory.battery_current.values, cs.trajectory.generator_power.values
    on = pg > 100.0
    assert on.sum() >= 10 and np.allclose(ib[on], i_star, atol=0.05)


@pytest.mark.slow
def test_compare_cli_writes_table_figure_and_groups(tmp_path):
    # the 300 m straight (notebook 02 runs this compare on straight-1km through the Python API)
    small = str(Path(__file__).resolve().parents[1] / "data" / "legacy-straight-300m.toml")
    proc = run_cli("compare", small, "--grid", "coarse", "--formulation", "paper", "--json", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    res = json.loads(proc.stdout)
    store = tmp_path / "legacy-straight-300m_ft_fixed_coarse.zarr"
    open_run(store)                               # the DP store's tree still aligns (the reference is beside it)
    same = open_trajectory(store, "continuous_dp_stages")
    assert same.sizes["segment"] == open_trajectory(store).sizes["segment"]
    ref_store = tmp_path / "legacy-straight-300m_ft_fixed_coarse_reference.zarr"
    assert (tmp_path / res["reference_store"]).resolve() == ref_store.resolve()
    rel, pap = open_trajectory(ref_store, "relaxed"), open_trajectory(ref_store, "paper")
    assert json.loads(rel.attrs["summary"])["ipopt_status"] == "Solve_Succeeded"
    # the reference: its own meshes (finer than the DP's stages), at the target trip time, converged
    ref = res["reference"]
    assert rel.sizes["segment"] == ref["meshes"][-1]["stages"] > same.sizes["segment"]
    assert ref["converged"] and float(rel.time[-1]) == pytest.approx(30.0, rel=1e-6)
    assert res["gap"]["lower_estimate_below_reference"] is True
    fr = res["continuous"]["relaxed"]["summary"]["fuel_g"]
    fp = res["continuous"]["paper"]["summary"]["fuel_g"]
    assert fr == pytest.approx(ref["fuel_g"])
    assert fp >= fr * (1 - 5e-4)                   # smoothness costs fuel (or nothing)
    assert float(pap.fuel_mass[-1]) * 1e3 == pytest.approx(fp)
    for suffix in ("_compare.png", "_compare.json", "_compare.md"):
        assert (tmp_path / f"legacy-straight-300m_ft_fixed_coarse{suffix}").exists()
    assert [r[0] for r in res["table"]][:3] == ["quantity", "fuel [g]", "fuel at the target trip time 30.00 s [g]"]
    assert "reference meshes (stages: fuel g)" in [r[0] for r in res["table"]]
    # a second compare reads the DP run from its store
    proc = run_cli("compare", small, "--grid", "coarse", "--json", cwd=tmp_path)
    assert json.loads(proc.stdout)["dp"]["read_from_store"] is True
