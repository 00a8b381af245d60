"""The fuel-time front (``dp-hev front``): points in order of trip time, each with its bracket; warm starts from the
neighbouring multiplier; the store reused; the figure; bad arguments."""
import json

import numpy as np
import pytest

import dp_hev
from dp_hev.dp.grid import load_grid
from dp_hev.dp.solver import SolverSettings, solve
from dp_hev.errors import InputError
from dp_hev.mission.scenario import load_scenario
from dp_hev.studies.front import front_axis, front_order_violations

from tests.helpers import assert_one_line_error, run_cli


def test_front_axis():
    assert front_axis(speeds="50:75:5").values == (50.0, 55.0, 60.0, 65.0, 70.0, 75.0)
    a = front_axis(trip_times="300,400")
    assert a.key == "trip_time_s" and a.values == (300.0, 400.0)
    for kwargs, frag in [({}, "exactly one of --speeds"), ({"speeds": "50:60:5", "trip_times": "300,400"}, "exactly one"),
                         ({"speeds": "50"}, "at least 2 points"), ({"speeds": "60:50:5"}, "--speeds '60:50:5'"),
                         ({"trip_times": "a,b"}, "must be numbers"), ({"speeds": "-5,5"}, "> 0"),
                         ({"speeds": "50,50"}, "repeated")]:
        with pytest.raises(InputError, match=frag):
            front_axis(**kwargs)


def test_bad_front_arguments(tmp_path):
    assert_one_line_error(run_cli("front", "straight-1km", "--grid", "coarse", cwd=tmp_path), "exactly one of --speeds")
    assert_one_line_error(run_cli("front", "straight-1km", "--speeds", "40,50", "--png", "f.gif", "--grid", "coarse",
                                  cwd=tmp_path), "--png f.gif", ".png, .pdf or .svg")
    assert not list(tmp_path.iterdir())          # nothing written


def test_initial_multiplier_starts_the_search_there():
    """A search started at the multiplier of the same mission's solve needs fewer passes and finds the same optimum
    (within the trip-time tolerance's worth of fuel)."""
    sc = load_scenario("straight-1km", transmission="ft")
    grid = load_grid("coarse")
    cold = solve(sc, grid, SolverSettings(error_estimate=False))
    warm = solve(sc, grid, SolverSettings(error_estimate=False, initial_multiplier_kg_per_s=cold.mu))
    assert len(warm.iterations) < len(cold.iterations)
    assert warm.summary["fuel_g"] == pytest.approx(cold.summary["fuel_g"], rel=2e-3)
    with pytest.raises(InputError, match="initial_multiplier_kg_per_s"):
        SolverSettings(initial_multiplier_kg_per_s=5.0)


@pytest.fixture(scope="module")
def rural_front(tmp_path_factory):
    out = tmp_path_factory.mktemp("front") / "f.zarr"
    proc = run_cli("front", "rural-6.8km", "--transmission", "ft", "--speeds", "50:75:5", "--grid", "coarse",
                   "--out", str(out), "--json")
    assert proc.returncode == 0, proc.stderr
    return out, json.loads(proc.stdout)


@pytest.mark.slow
def test_rural_front_falls_as_the_trip_time_grows(rural_front):
    """The issue's acceptance on the coarse grid: wherever two points' brackets separate, the longer trip costs less;
    and they do separate (the test would pass vacuously if every bracket overlapped every other)."""
    out, res = rural_front
    pts = res["points"]
    t = [p["target_trip_time_s"] for p in pts]
    assert len(pts) == 6 and t == sorted(t) and t[0] == pytest.approx(6800 / (75 / 3.6), rel=0.01)
    # 75 km/h is beyond this road on the coarse grid (its fastest profile averages ~73 km/h): that point is recorded
    # as failed, with the reason, and the front goes on
    assert pts[0]["status"] == 1 and all(p["status"] == 0 for p in pts[1:])
    assert "mission infeasible" in next(iter(res["errors"].values()))
    pts = pts[1:]
    assert res["order_violations"] == []
    separated = [(i, j) for i in range(5) for j in range(i + 1, 5)
                 if pts[i]["fuel_lower_estimate_g"] is not None and pts[i]["fuel_lower_estimate_g"] > pts[j]["fuel_g"]]
    assert len(separated) >= 3          # (the coarse grid's brackets are wide: 10-20 g)
    # each point meets its own trip time, and the multiplier is the front's slope (-dF/dT) in size
    for p in pts:
        assert p["trip_time_s"] == pytest.approx(p["target_trip_time_s"], rel=0.01)
    mu = np.array([p["mu_kg_per_s"] for p in pts])
    slope = np.array([p["slope_mu_kg_per_s"] for p in pts])
    assert (mu > 0).all() and (slope > 0).all() and (np.diff(mu) < 0).all()   # convex: flatter as T grows
    np.testing.assert_allclose(slope[1:-1], mu[1:-1], rtol=0.5)
    assert (out.with_suffix(".png")).stat().st_size > 10_000


@pytest.mark.slow
def test_front_store_is_reused_and_opens(rural_front, tmp_path):
    out, res = rural_front
    fr = dp_hev.open_front(out)
    assert fr.sizes["point"] == 6 and fr.fuel_g.attrs["units"] == "g" and fr.attrs["transmission"] == "ft"
    assert fr.target_trip_time_s.attrs["units"] == "s"
    np.testing.assert_allclose(fr.fuel_g.values, [np.nan if p["fuel_g"] is None else p["fuel_g"] for p in res["points"]])
    assert front_order_violations(fr) == []
    png = tmp_path / "again.svg"
    proc = run_cli("front", "rural-6.8km", "--transmission", "ft", "--speeds", "50:75:5", "--grid", "coarse",
                   "--out", str(out), "--png", str(png))
    assert proc.returncode == 0, proc.stderr
    assert "6 points (0 solved now)" in proc.stdout and png.exists()
    # a sweep store that is not a front says so
    with pytest.raises(dp_hev.StoreError, match="not a front"):
        dp_hev.open_front(_plain_sweep(tmp_path))


def _plain_sweep(tmp_path):
    out = tmp_path / "s.zarr"
    proc = run_cli("sweep", "straight-1km", "--set", "transmission.ft_ratio=5.0,5.5", "--grid", "coarse",
                   "--workers", "1", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    return out
