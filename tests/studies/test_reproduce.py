"""`dp-hev reproduce` end to end on the coarse grid: outputs, table structure, physical plausibility
(not exact values), reuse of stored runs; and the helpers it is built from."""
import json
import os
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from dp_hev import load_parameters
from dp_hev import open_run
from dp_hev.analysis.drive_phases import PHASES, classify_phases, phase_shares
from dp_hev.studies.reproduce import CALIBRATION, PAPER, _break_even, _fit_optimum, time_to_speed

from tests.helpers import run_cli

FIGURES = {"fig3_ft_ratio_sweep.png", "fig4_straight_speed_phases.png", "fig5_route_curvature.png",
           "fig6_ft_vs_cvt_speed_ratio.png", "fig7_motor_operating_points.png", "fig8_energy_losses.png",
           "fig9_cvt_efficiency_sensitivity.png"}


HEARTBEAT_S = 5.0


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    out = tmp_path_factory.mktemp("rep") / "out"
    # a short heartbeat (default 30 s): test_progress_never_pauses_longer_than_the_heartbeat reads the lines
    before = os.environ.get("DP_HEV_PROGRESS_HEARTBEAT_S")
    os.environ["DP_HEV_PROGRESS_HEARTBEAT_S"] = str(HEARTBEAT_S)
    try:
        proc = run_cli("reproduce", "--grid", "coarse", "--out", str(out))
    finally:
        if before is None:
            del os.environ["DP_HEV_PROGRESS_HEARTBEAT_S"]
        else:
            os.environ["DP_HEV_PROGRESS_HEARTBEAT_S"] = before
    assert proc.returncode == 0, proc.stderr
    if os.environ.get("DP_HEV_NOTEBOOK_GRID", "coarse") == "coarse":
        # notebook 01 runs later in the same session (the notebooks tier comes after tests/) and reads this coarse
        # reproduction instead of running it a second time (~1 min); run alone (-m notebook) it reproduces itself
        os.environ.setdefault("DP_HEV_REPRODUCE_DIR", str(out))
    return out, proc


@pytest.mark.slow
def test_outputs_written(reproduced):
    out, proc = reproduced
    assert {p.name for p in (out / "figures").iterdir()} == FIGURES
    for p in (out / "figures").iterdir():
        assert p.stat().st_size > 10_000
    res = json.loads((out / "results.json").read_text())
    stores = sorted((out / "runs").glob("*.zarr"))
    assert len(stores) == len(res["runs"]) >= 20
    for s in stores:
        open_run(s)                                   # complete, right format
    assert not list(out.rglob(".*partial*"))         # nothing half-written left behind
    md = (out / "results.md").read_text()
    assert "| experiment | quantity | paper | dp_hev | difference |" in md
    assert "Calibration" in md
    # the command prints the table at the end
    assert "paper" in proc.stdout and "CVT gain over FT" in proc.stdout


@pytest.mark.slow
def test_progress_never_pauses_longer_than_the_heartbeat(reproduced):
    """Redirected, the reproduction's progress lines come at least every heartbeat (here 5 s; 30 s by default),
    through batches whose counts stand still and the long CVT solve (timestamps have a 1 s resolution)."""
    import datetime
    import re
    stamps = [datetime.datetime.strptime(m.group(1), "%H:%M:%S")
              for m in (re.match(r"\[dp-hev (\d\d:\d\d:\d\d)\]", line) for line in reproduced[1].stderr.splitlines()) if m]
    assert len(stamps) >= 5
    gaps = [(b - a).total_seconds() % 86400 for a, b in zip(stamps, stamps[1:])]
    assert max(gaps) <= HEARTBEAT_S + 2, gaps


@pytest.mark.slow
def test_table_structure_covers_the_papers_numbers(reproduced):
    res = json.loads((reproduced[0] / "results.json").read_text())
    rows = res["table"]
    for r in rows:
        assert set(r) >= {"experiment", "quantity", "paper", "dp_hev", "difference", "note"}
    papers = [r["paper"] for r in rows]
    for key in ("ft_ratio_opt", "ft_economy_km_per_L", "cvt_economy_km_per_L", "cvt_gain_pct",
                "cvt_motor_efficiency", "break_even_cvt_efficiency"):
        assert PAPER[key] in papers, key
    # every departure that is not "agrees" carries an explanation
    for r in rows:
        if r["difference"] not in ("agrees", "n/a") and r["quantity"] in ("CVT gain over FT", "FT economy"):
            assert len(r["note"]) > 40


@pytest.mark.slow
def test_numbers_are_physically_plausible(reproduced):
    res = json.loads((reproduced[0] / "results.json").read_text())
    sw, ru, se = res["ft_ratio_sweep"], res["rural"], res["cvt_efficiency_sensitivity"]
    fuel = np.array(sw["fuel_g"], dtype=float)
    assert np.isfinite(fuel).sum() >= 15
    # the sweep shows a minimum inside its range: fuel rises on both sides
    i = int(np.nanargmin(fuel))
    assert 0 < i < len(fuel) - 1 and fuel[0] > fuel[i] * 1.005 and fuel[-1] > fuel[i] * 1.005
    assert sw["ratios"][0] < sw["optimum_fitted"] < sw["ratios"][-1]
    assert 3.5 < sw["optimum_fitted"] < 7.5
    # Nf* carries an interval from every run's error estimate and the curve's depth, and the figure its band
    lo, hi = sw["optimum_interval"]
    assert sw["ratios"][0] <= lo <= sw["best_sampled"] <= hi <= sw["ratios"][-1]
    err = np.array(sw["fuel_error_estimate_g"], dtype=float)
    has = np.isfinite(err)
    assert has.mean() >= 2 / 3 and (err[has] > 0).all()      # on the coarse grid a few coarse levels fail
    assert sorted(sw["ratios_without_estimate"]) == sorted(np.asarray(sw["ratios"])[~has].tolist())
    best = np.nanmin(fuel[has])
    for n, f, e in zip(np.asarray(sw["ratios"])[has], fuel[has], err[has]):   # exactly the ratios not excluded
        assert (lo <= n <= hi) or (f - e > best)
    assert sw["optimum_two_grid_estimate"] is not None and sw["optimum_two_grid_estimate"] >= 0
    assert res["straight_phases"]["pulse_and_glide"]
    e_ft, e_cvt = ru["ft"]["fuel_economy_km_per_L"], ru["cvt"]["fuel_economy_km_per_L"]
    assert 10 < e_ft < 30 and 10 < e_cvt < 30
    assert 0 < ru["gain_pct"] < 15
    assert ru["motor_efficiency"]["cvt"]["median"] > ru["motor_efficiency"]["ft"]["median"]
    lft, lcvt = ru["losses_J"]["ft"], ru["losses_J"]["cvt"]
    assert lcvt["motor"] < lft["motor"] and lcvt["transmission"] > lft["transmission"]
    # CVT economy increases with its efficiency; the break-even lies below the nominal 0.93
    econ = np.array(se["economy_free_km_per_L"])
    assert np.all(np.diff(econ) > 0)
    assert se["break_even_free"] is not None and 0.75 < se["break_even_free"] < 0.93
    # the free-ratio CVT is a relaxation of the rate-limited one
    assert se["free_vs_state_at_nominal_pct"] > -0.5
    for r in (ru["ft"], ru["cvt"]):
        assert abs(r["trip_time_s"] / r["target_trip_time_s"] - 1) <= 0.002
        assert abs(r["soc_final"] - r["soc_initial"]) <= 1e-3


@pytest.mark.slow
def test_rerun_reuses_every_stored_run(reproduced):
    out, _ = reproduced
    before = json.loads((out / "results.json").read_text())
    proc = run_cli("reproduce", "--grid", "coarse", "--out", str(out), "--json")
    assert proc.returncode == 0, proc.stderr
    after = json.loads(proc.stdout)
    assert all(r["reused"] for r in after["runs"])
    assert after["table"] == before["table"]


def test_calibration_record_matches_the_shipped_parameters():
    p = load_parameters().to_dict()
    for key, assumed, shipped, why in CALIBRATION:
        sec, k = key.split(".")
        assert p[sec][k] == shipped, key
        assert assumed != shipped and why


def _traj(a, brake, iq, ds=10.0):
    n = len(a)
    return xr.Dataset({"acceleration": ("segment", np.array(a, float)), "brake_power": ("segment", np.array(brake, float)),
                       "motor_current": ("segment", np.array(iq, float)), "stage_time": ("segment", np.ones(n)),
                       "speed": ("distance", np.ones(n + 1))},
                      coords={"segment": np.arange(n) * ds + ds / 2, "distance": np.arange(n + 1) * ds})


def test_phase_classification():
    t = _traj([1.0, 0.0, -0.3, -0.3, -0.3, -2.0], [0, 0, 0, 0, -10.0, 0], [100, 5, 1.0, -1.0, 0, -50])
    assert [PHASES[c] for c in classify_phases(t).values] == ["accelerate", "cruise", "coast", "coast", "brake", "brake"]
    sh = phase_shares(t)
    assert sh["distance"] == pytest.approx({"accelerate": 1 / 6, "cruise": 1 / 6, "coast": 2 / 6, "brake": 2 / 6})
    assert sum(sh["time"].values()) == pytest.approx(1.0)


def test_fit_optimum_and_break_even():
    r = np.arange(4.8, 5.85, 0.1)
    assert _fit_optimum(r, 3.0 * (r - 5.31) ** 2 + 40.0, best=5.3) == pytest.approx(5.31, abs=1e-9)
    assert _fit_optimum(r, r, best=4.8) == 4.8                   # monotone: the sampled best
    assert _break_even([0.85, 0.89, 0.93], [16.0, 17.0, 18.0], 16.5) == pytest.approx(0.87)
    assert _break_even([0.85, 0.89], [17.0, 18.0], 16.5) is None  # not bracketed


def test_time_to_speed():
    t = xr.Dataset({"speed": ("distance", [1.0, 5.0, 9.0, 12.0]), "time": ("distance", [0.0, 2.0, 3.0, 4.0])})
    assert time_to_speed(t, 7.0) == pytest.approx(2.5)
    assert np.isnan(time_to_speed(t, 20.0))


@pytest.mark.slow
def test_run_library_batches_on_dask_workers(tmp_path):
    """The reproduce batches' path through dask.distributed (the sweep machinery), here with 2 workers."""
    from dp_hev import load_grid
    from dp_hev.runs.library import RunLibrary, RunSpec
    lib = RunLibrary(tmp_path, load_grid("coarse"))
    specs = [RunSpec(f"s{n}", "straight-1km", "ft", "fixed", (("transmission.ft_ratio", n),)) for n in (5.0, 6.0)]
    res = lib.results(specs, workers=2)
    assert [r.spec.label for r in res] == ["s5.0", "s6.0"] and all(r.summary and not r.reused for r in res)
    again = lib.results(specs, workers=2)                    # all stored: no cluster, all reused
    assert all(r.reused for r in again)
    assert again[0].summary["fuel_g"] == res[0].summary["fuel_g"]


#: Written by `dp-hev reproduce --grid coarse` with graded stages (issue #24: the coarse grid's stages graded at
#: standstill and in curves, the diamond checked inside stages, the multiplier search aiming at a quarter of its
#: tolerance); before, at commit 2a4b77c, on equal 20 m stages: Nf* 5.43, FT 18.73 km/L, CVT 20.05 km/L, gain
#: 7.04 %, break-even 0.849; now 5.18 (interval 3.0-7.0), 18.71, 20.06, 7.24 %, 0.849. The paper's parameter set must
#: give exactly these numbers: the docs/model.md §6 extensions are off in it.
GOLDEN = Path(__file__).parent.parent / "data" / "reproduce-coarse-golden.json"
_VOLATILE = {"wall_time_s", "figures", "runs", "dp_hev_version", "parameters"}


def _compare_tree(new, old, where=""):
    if isinstance(old, dict):
        assert set(new) >= set(old), f"{where}: keys missing: {set(old) - set(new)}"
        for k, v in old.items():
            if k not in _VOLATILE and not k.endswith("wall_time_s"):
                _compare_tree(new[k], v, f"{where}.{k}")
    elif isinstance(old, list):
        assert len(new) == len(old), where
        for i, (a, b) in enumerate(zip(new, old)):
            _compare_tree(a, b, f"{where}[{i}]")
    elif isinstance(old, float):
        assert new == pytest.approx(old, rel=1e-12, abs=1e-15, nan_ok=True), where
    else:
        assert new == old, where


@pytest.mark.slow
def test_paper_parameter_set_reproduces_the_golden_numbers(reproduced):
    """Regression (issue #15): the extensions are off in `series-hev`, so every reported number of the
    coarse reproduction is what it was before they existed (the table's strings included)."""
    out, _ = reproduced
    new = json.loads((out / "results.json").read_text())
    old = json.loads(GOLDEN.read_text())
    _compare_tree(new, old)
    # the golden run used the shipped paper set, whose new switches default to off
    assert old["parameters"] == "series-hev"
    shipped = load_parameters("series-hev").to_dict()
    assert shipped["motor"]["field_weakening"] is False and shipped["primary_source"]["start_stop"] is False
