"""The route distribution (the ``city`` suites): drawn reproducibly from the OpenStreetMap extract, split into train
and test with a published seed, every case with a shipped baseline of record; cycle phases as windows; a suite's
cases exported as plain files."""

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

from dp_hev.closed_loop import baselines as bl
from dp_hev.closed_loop.draw import DrawSettings, draw_routes, write_route_suite
from dp_hev.closed_loop.suite import SUITES
from dp_hev.dp.grid import load_grid
from dp_hev.errors import InputError
from dp_hev.mission.drive_cycle import load_cycle
from dp_hev.mission.osm import read_road_graph
from dp_hev.mission.scenario import load_scenario

from tests.helpers import assert_one_line_error, run_cli_in_process

REPO = Path(__file__).resolve().parents[2]
OSM = REPO / "tests" / "data" / "osm" / "monaco-2020.osm.pbf"
CITY = SUITES["city"]


@pytest.fixture(scope="module")
def road():
    return read_road_graph(OSM)


def test_the_city_suites_split_every_case_once_with_enough_routes():
    names = [c.name for c in CITY]
    train = [c.name for c in SUITES["city-train"]]
    test = [c.name for c in SUITES["city-test"]]
    assert len({c.name for c in CITY if c.kind == "route"}) >= 40
    assert sorted(train + test) == sorted(names) and not set(train) & set(test)
    assert {c.origin for c in SUITES["city-test"]} == {"city"}, "the splits' baselines are the city suite's"
    assert round(0.25 * len(names)) == len(test)
    for part in (SUITES["city-train"], SUITES["city-test"]):
        assert {"route", "cycle"} <= {c.kind for c in part}, "routes and cycle phases on both sides of the split"
    lengths = [load_scenario(bl.case_scenario_path(c)).route.length_m for c in CITY if c.kind == "route"]
    assert 1000 <= min(lengths) and max(lengths) <= 6000


def test_every_drawn_route_loads_without_a_warning():
    """Each route was written with the least smoothing that keeps its curvature within the model's limit (OSM turns at
    its nodes), so scoring or solving the suite prints nothing about its roads."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for c in CITY:
            if c.kind == "route":
                sc = load_scenario(bl.case_scenario_path(c), transmission=c.transmission)
                assert sc.source["attribution"].startswith("Map data (c) OpenStreetMap contributors"), c.name


def test_a_draw_is_reproducible_and_keeps_only_routes_of_the_wanted_length(road):
    s = DrawSettings(n_routes=4, seed=7, min_length_m=1500.0, max_length_m=3000.0)
    first, again = draw_routes(road, s), draw_routes(road, s)
    assert [r.node_ids.tolist() for r in first] == [r.node_ids.tolist() for r in again]
    assert all(1500 <= r.length_m <= 3000 for r in first)
    assert len({r.waypoints for r in first}) == 4
    other = draw_routes(road, DrawSettings(n_routes=4, seed=8, min_length_m=1500.0, max_length_m=3000.0))
    assert [r.node_ids.tolist() for r in other] != [r.node_ids.tolist() for r in first], "the seed matters"
    refused = []
    kept = draw_routes(road, s, keep=lambda r: refused.append(r) or len(refused) > 2)
    assert [r.node_ids.tolist() for r in kept[:1]] == [refused[2].node_ids.tolist()], "a refused draw is skipped"


def test_a_length_range_the_extract_cannot_give_is_one_clear_error(road):
    with pytest.raises(InputError, match="0 of 1 routes of 40000-60000 m"):
        draw_routes(road, DrawSettings(n_routes=1, min_length_m=40000.0, max_length_m=60000.0))


@pytest.mark.slow
def test_the_shipped_city_suite_is_what_its_script_writes(tmp_path):
    """scenarios/make_city_suite.py's draw, run again: the same scenario and route files, byte for byte, and the same
    suites (the split included): anyone can regenerate the distribution from the extract and its seed."""
    import importlib.util
    spec = importlib.util.spec_from_file_location("make_city_suite", REPO / "scenarios" / "make_city_suite.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    (tmp_path / "suites").mkdir()
    write_route_suite(OSM, tmp_path, tmp_path / "suites", "city", DrawSettings(), script.cycle_segments(),
                      say=lambda text: None)
    shipped = REPO / "scenarios" / "city"
    written = sorted(p.name for p in (tmp_path / "city").iterdir())
    assert written == sorted(p.name for p in shipped.iterdir())
    for name in written:
        assert (tmp_path / "city" / name).read_bytes() == (shipped / name).read_bytes(), name
    for name in ("city", "city-train", "city-test"):
        assert ((tmp_path / "suites" / f"{name}.toml").read_text() ==
                (REPO / "scenarios" / "suites" / f"{name}.toml").read_text()), name


def test_every_city_case_has_a_shipped_baseline_within_the_record_tolerance():
    rec = bl.read_record("city")
    assert list(rec) == [c.name for c in CITY]
    stale = [c.name for c in CITY if rec[c.name].key != bl.case_key(c, rec[c.name].grid)]
    assert not stale, f"stale baselines of record {stale}: run `dp-hev suite regenerate --suite city`"
    for c in CITY:
        s = rec[c.name].summary
        assert s["fuel_error_estimate_g"] is not None, c.name
        assert 0.0 <= s["fuel_error_estimate_g"] <= bl.RECORD_RTOL * s["fuel_g"] + 1e-12, (c.name, s["fuel_g"],
                                                                                          s["fuel_error_estimate_g"])
    assert bl.record_path("city").stat().st_size < 8_000_000


#: three city cases re-solved on the coarse grid: two routes and a cycle phase (a seeded pick, the same every run)
_SAMPLE = [CITY[i] for i in sorted(np.random.default_rng(3).choice(
    [i for i, c in enumerate(CITY) if c.kind == "route"], 2, replace=False))] + [
    next(c for c in CITY if c.kind == "cycle" and c.transmission == "ft")]


@pytest.mark.slow
@pytest.mark.parametrize("case", _SAMPLE, ids=lambda c: c.name)
def test_a_coarse_resolve_of_a_city_case_agrees_with_its_record(case, tmp_path):
    e = bl.read_record("city")[case.name]
    b = bl.baseline_of_record(case, load_grid("coarse"), tmp_path)
    f, est = b.summary["fuel_g"], b.summary["fuel_error_estimate_g"]
    assert abs(f - e.summary["fuel_g"]) <= est + e.summary["fuel_error_estimate_g"], (f, est, e.summary["fuel_g"])


def test_a_cycle_window_counts_time_from_its_start():
    c = load_cycle("nedc")
    w = c.window(780.0, 1179.0)
    assert w.time_s[0] == 0.0 and w.time_s[-1] == 399.0 and w.name == "nedc[780-1179s]"
    np.testing.assert_array_equal(w.speed_m_per_s, c.speed_m_per_s[780:])
    assert c.window(0.0, 195.0).name == c.until(195.0).name
    for a, b in ((900.0, 800.0), (-1.0, 100.0), (100.0, 5000.0)):
        with pytest.raises(InputError, match="window"):
            c.window(a, b)


def test_export_writes_each_case_as_a_file_that_loads_to_the_same_problem(tmp_path):
    out = tmp_path / "city-test"
    proc = run_cli_in_process("suite", "export", "city-test", out)
    assert proc.returncode == 0, proc.stderr
    facts = json.loads((out / "cases.json").read_text())
    assert [r["case"] for r in facts["cases"]] == [c.name for c in SUITES["city-test"]]
    assert facts["attribution"].startswith("Map data (c) OpenStreetMap contributors")
    for case, row in zip(SUITES["city-test"], facts["cases"]):
        assert row["baseline_of_record"]["matches_code"], case.name
        problem, _ = bl.case_problem(case)
        if case.kind == "route":
            mine = load_scenario(out / row["files"][0])
            assert mine.summary() == problem.summary(), case.name
            np.testing.assert_array_equal(mine.route.curvature_per_m, problem.route.curvature_per_m)
            assert mine.stops == problem.stops
        else:
            mine = load_cycle(out / row["files"][0])
            np.testing.assert_allclose(mine.speed_m_per_s, problem.speed_m_per_s, atol=1e-6)
            np.testing.assert_array_equal(mine.time_s, problem.time_s)
    rural = tmp_path / "standard"
    assert run_cli_in_process("suite", "export", "standard", rural).returncode == 0
    assert load_scenario(rural / "rural-cvt.toml").transmission == "cvt"
    assert load_scenario(rural / "rural-ft.toml").transmission == "ft"


@pytest.mark.parametrize("args,fragment", [
    (["suite", "export", "city-test", "{tmp}"], "exists; pass --overwrite"),
    (["suite", "export", "city-test"], "expected NAME DIR"),
    (["suite", "export", "city-test", "{tmp}/no/such"], "does not exist"),
    (["suite", "baselines", "city-test", "{tmp}"], "a folder is for export"),
    (["suite", "list", "nowhere"], "--suite 'nowhere': allowed"),
    (["suite", "draw", "mine", "{tmp}"], "expected NAME DIR --osm FILE"),
    (["suite", "draw", "a.b", "{tmp}", "--osm", "{osm}"], "allowed letters, digits"),
    (["suite", "draw", "mine", "{tmp}/no", "--osm", "{osm}"], "not a directory"),
    (["suite", "draw", "mine", "{tmp}", "--osm", "{tmp}/no.pbf"], "file not found"),
    (["suite", "draw", "mine", "{tmp}", "--osm", "{osm}", "--length-km", "6:1"], "allowed 0.1 <= MIN < MAX"),
    (["suite", "draw", "mine", "{tmp}", "--osm", "{osm}", "--routes", "0"], "--routes"),
    (["suite", "draw", "mine", "{tmp}", "--osm", "{osm}", "--length-km", "40:60", "--routes", "1"],
     "0 of 1 routes of 40000-60000 m"),
], ids=["exists", "no-dir", "no-parent", "dir-not-export", "unknown", "draw-no-osm", "draw-bad-name",
        "draw-no-dir", "draw-no-extract", "draw-bad-lengths", "draw-no-routes", "draw-impossible-lengths"])
def test_bad_export_arguments(args, fragment, tmp_path):
    args = [a.replace("{tmp}", str(tmp_path)).replace("{osm}", str(OSM)) for a in args]
    assert_one_line_error(run_cli_in_process(*args), fragment)


@pytest.mark.slow
def test_a_suite_drawn_from_your_own_extract_regenerates_scores_and_exports(tmp_path):
    """The whole flow for a user's map: draw a suite into a folder of one's own, solve its baselines of record beside
    it (``--suite PATH``), score a controller against them (nothing solved again) and export its test split."""
    (tmp_path / "suites").mkdir()
    proc = run_cli_in_process("suite", "draw", "mine", tmp_path / "suites", "--osm", OSM, "--routes", "3", "--seed",
                              "11", "--length-km", "1:1.6", "--test-share", "0.34", "--json", "--quiet")
    assert proc.returncode == 0, proc.stderr
    facts = json.loads(proc.stdout)
    assert len(facts["routes"]) == 3 and len(facts["test"]) == 1
    suite = tmp_path / "suites" / "mine.toml"
    proc = run_cli_in_process("suite", "regenerate", "--suite", suite, "--grid", "coarse", "--rtol", "0.5", "--quiet",
                              "--json")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["written"] == str(tmp_path / "suites" / "mine.zarr.zip"), "beside the suite file"
    rows = json.loads(run_cli_in_process("suite", "baselines", "--suite", suite, "--json").stdout)["baselines"]
    assert [r["case"] for r in rows] == [r["name"] for r in facts["routes"]] and all(r["matches_code"] for r in rows)
    test = tmp_path / "suites" / "mine-test.toml"
    proc = run_cli_in_process("score", "dp_hev.controllers:AdaptiveEcms", "--suite", test, "--out", tmp_path / "sc",
                              "--json")
    assert proc.returncode == 0, proc.stderr
    assert "solving it" not in proc.stderr, "scored against the suite's own record"
    res = json.loads((tmp_path / "sc" / "results.json").read_text())
    assert [r["case"] for r in res["rows"]] == facts["test"] and res["rows"][0]["baseline_source"] == "record"
    assert run_cli_in_process("suite", "export", test, tmp_path / "out").returncode == 0
    assert (tmp_path / "out" / f"{facts['test'][0]}.toml").exists()
    # drawn again with fewer routes: the folder holds this draw's files only
    write_route_suite(OSM, tmp_path / "suites", tmp_path / "suites", "mine",
                      DrawSettings(n_routes=2, seed=11, min_length_m=1000.0, max_length_m=1600.0), say=lambda text: None)
    assert sorted(p.name for p in (tmp_path / "suites" / "mine").iterdir()) == [
        f"mine-r{i}.{x}" for i in (1, 2) for x in ("geojson", "toml")]
