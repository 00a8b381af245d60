"""The shipped baselines of record: they match the code, a coarse re-solve agrees within the estimates, a stale one
is solved again (never silently used), regeneration writes a readable store atomically, the cache is never the
working directory."""

import json

import numpy as np
import pytest

from dp_hev.closed_loop import baselines as bl
from dp_hev.errors import InputError
from dp_hev.closed_loop.suite import SUITES, Case
from dp_hev.dp.grid import load_grid

from tests.helpers import assert_one_line_error, run_cli_in_process

STANDARD = SUITES["standard"]
COARSE = load_grid("coarse")


def test_every_shipped_baseline_matches_the_code():
    """The record's run identity is the code's: a change of the solver's version, a parameter, a grid or a case
    makes this fail until ``dp-hev suite regenerate`` renews the store (a stale record is never used)."""
    rec = bl.read_record("standard")
    assert [c.name for c in STANDARD] == list(rec), "one shipped baseline per case of the standard suite"
    stale = [c.name for c in STANDARD if rec[c.name].key != bl.case_key(c, rec[c.name].grid)]
    assert not stale, f"stale baselines of record {stale}: run `dp-hev suite regenerate`"
    for c in STANDARD:
        s = rec[c.name].summary
        assert s["fuel_error_estimate_g"] is not None and s["fuel_error_estimate_g"] >= 0.0, c.name
        # refined towards the record's rtol unless the rate-limit repair cost alone exceeds it (see the note)
        if c.transmission == "ft" or c.kind == "cycle":
            assert s["fuel_error_estimate_g"] <= bl.RECORD_RTOL * s["fuel_g"] + 1e-12, (c.name, s.get("refinement_levels"))


def test_the_record_is_small_and_holds_no_value_functions():
    path = bl.record_path("standard")
    assert path.stat().st_size < 2_000_000, path.stat().st_size
    import zipfile
    names = zipfile.ZipFile(path).namelist()
    assert not [n for n in names if "value" in n.lower()], [n for n in names if "value" in n.lower()][:5]


@pytest.mark.slow
@pytest.mark.parametrize("case", STANDARD, ids=lambda c: c.name)
def test_a_coarse_resolve_agrees_with_the_record_within_the_estimates(case, tmp_path):
    """The record against the code's coarse solve, each with its estimate: |F_coarse - F_record| <= E_coarse +
    E_record. For the rate-limited CVT the coarse check solves the free-ratio relaxation (a lower bound of the
    rate-limited problem: the coarse lattice with the ratio as a state takes 40-55 s a case here and its estimate is
    +-34-42 %, which would check nothing), and asks F_free_coarse - E_free_coarse <= F_record."""
    e = bl.read_record("standard")[case.name]
    rec_f, rec_e = e.summary["fuel_g"], e.summary["fuel_error_estimate_g"]
    if case.kind == "route" and case.transmission == "cvt":
        from dp_hev.dp.solver import SolverSettings, solve
        sc, _ = bl.case_problem(case)
        s = solve(sc, COARSE, SolverSettings(ratio_mode="free")).summary
        assert s["fuel_g"] - s["fuel_error_estimate_g"] <= rec_f, (s["fuel_g"], s["fuel_error_estimate_g"], rec_f)
        return
    b = bl.baseline_of_record(case, COARSE, tmp_path)
    f, est = b.summary["fuel_g"], b.summary["fuel_error_estimate_g"]
    assert abs(f - rec_f) <= est + rec_e, (case.name, f, est, rec_f, rec_e)


def test_score_and_the_environment_use_the_record_without_solving(tmp_path):
    case = next(c for c in STANDARD if c.name == "straight-ft")
    b = bl.baseline_of_record(case, "record", root=tmp_path)
    assert b.source == "record" and b.grid.name == bl.read_record("standard")["straight-ft"].grid.name
    assert b.summary["fuel_g"] == bl.read_record("standard")["straight-ft"].summary["fuel_g"]
    assert b.trajectory.sizes["distance"] > 10 and "speed" in b.trajectory
    assert not list(tmp_path.iterdir()), "nothing solved into the cache"


def test_a_stale_record_is_solved_again_with_a_line_saying_why(tmp_path, monkeypatch, capsys):
    case = next(c for c in STANDARD if c.name == "wltc3b-lowhigh-ft")
    monkeypatch.setattr("dp_hev.base.identity._version", lambda: "0.0.0-not-this-code")
    b = bl.baseline_of_record(case, "record", root=tmp_path)
    assert b.source == "cache" and b.store.parent == tmp_path
    assert b.grid.name == bl.read_record("standard")[case.name].grid.name     # solved on the grid the record names
    err = capsys.readouterr().err
    assert "wltc3b-lowhigh-ft has a shipped baseline of record" in err and "does not match" in err


@pytest.mark.slow
def test_regenerate_writes_a_store_that_reads_back_and_replaces_atomically(tmp_path, monkeypatch):
    tiny = Case(name="tiny-cycle", kind="cycle", source="wltc3b", transmission="ft", until_s=120.0, origin="tiny")
    phase = Case(name="tiny-phase", kind="cycle", source="nedc", transmission="ft", from_s=195.0, until_s=390.0,
                 origin="tiny")
    monkeypatch.setitem(SUITES, "tiny", (tiny, phase))
    out = tmp_path / "tiny.zarr.zip"
    lines = []
    path = bl.regenerate_record("tiny", COARSE, rtol=0.5, out=out, say=lines.append)
    assert path == out and out.exists() and lines and "tiny-cycle on grid coarse" in lines[0]
    entries = bl._read(str(out), out.stat().st_mtime_ns)
    assert entries["tiny-cycle"].key == bl.case_key(tiny, COARSE)
    assert entries["tiny-phase"].key == bl.case_key(phase, COARSE)
    monkeypatch.setattr(bl, "record_path", lambda origin: out)
    b = bl.baseline_of_record(tiny, "record", root=tmp_path / "cache")
    assert b.source == "record" and np.isfinite(b.trajectory.battery_current.values).all()
    p = bl.baseline_of_record(phase, "record", root=tmp_path / "cache")
    assert p.source == "record" and p.trajectory.time.values[0] == 0.0 and p.trajectory.time.values[-1] == 195.0
    before = out.read_bytes()

    # a case that still matches the code is kept, not solved again; --force solves it
    solved = []
    real = bl._solve_to_record
    monkeypatch.setattr(bl, "_solve_to_record", lambda case, *a: solved.append(case.name) or real(case, *a))
    lines.clear()
    bl.regenerate_record("tiny", COARSE, rtol=0.5, out=out, say=lines.append)
    assert solved == [] and all("kept (its stored baseline matches this code)" in ln for ln in lines), lines
    bl.regenerate_record("tiny", COARSE, rtol=0.4, out=out, say=lines.append)
    assert solved == ["tiny-cycle", "tiny-phase"], "another tolerance is another record"
    bl.regenerate_record("tiny", COARSE, rtol=0.5, out=out, say=lines.append, force=True)
    assert solved[2:] == ["tiny-cycle", "tiny-phase"]
    # --cases: those solved again; the others kept where they match the code, also short of the tolerance
    bl.regenerate_record("tiny", COARSE, rtol=1e-5, out=out, say=lines.append)
    assert solved[4:] == ["tiny-cycle", "tiny-phase"]                  # neither meets 1e-5
    bl.regenerate_record("tiny", COARSE, rtol=1e-5, out=out, say=lines.append, only=["tiny-phase"])
    assert solved[6:] == ["tiny-phase"]
    with pytest.raises(InputError, match="--cases nope: not a case of suite 'tiny'; its cases: tiny-cycle, tiny-phase"):
        bl.regenerate_record("tiny", COARSE, rtol=0.5, out=out, only=["nope"])
    bl.regenerate_record("tiny", COARSE, rtol=0.5, out=out, say=lines.append, force=True)
    before = out.read_bytes()

    # interrupted on its second case: the old store stays as it was; the next run keeps the first case's solve
    def fail_second(case, *a):
        if case.name == "tiny-phase":
            raise RuntimeError("interrupted")
        return real(case, *a)
    monkeypatch.setattr(bl, "_solve_to_record", fail_second)
    with pytest.raises(RuntimeError):
        bl.regenerate_record("tiny", COARSE, rtol=0.3, out=out)
    assert out.read_bytes() == before, "an interrupted regeneration leaves the old store as it was"
    assert sorted(p.name for p in tmp_path.iterdir()) == [".tiny.zarr.zip.work", "tiny.zarr.zip"]
    solved.clear()
    monkeypatch.setattr(bl, "_solve_to_record", lambda case, *a: solved.append(case.name) or real(case, *a))
    lines.clear()
    bl.regenerate_record("tiny", COARSE, rtol=0.3, out=out, say=lines.append)
    assert solved == ["tiny-phase"] and "tiny-cycle (1/2): kept (solved by the interrupted run before)" in lines
    assert bl._read(str(out), out.stat().st_mtime_ns)["tiny-cycle"].summary["record_rtol"] == 0.3
    # no work folder, lock or partial files left; the record's baselines solved nothing into the cache
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tiny.zarr.zip"]
    # one writer at a time
    from dp_hev.base.locks import store_lock
    from dp_hev.errors import StoreError
    with store_lock(out):
        with pytest.raises(StoreError, match="is writing this store"):
            bl.regenerate_record("tiny", COARSE, rtol=0.3, out=out)


def test_the_cache_is_the_platform_cache_never_the_working_directory(monkeypatch, tmp_path):
    from dp_hev.runs.library import baseline_cache_root
    monkeypatch.setenv("DP_HEV_BASELINE_CACHE", str(tmp_path / "mine"))
    assert baseline_cache_root() == tmp_path / "mine"
    monkeypatch.delenv("DP_HEV_BASELINE_CACHE")
    monkeypatch.chdir(tmp_path)
    root = baseline_cache_root()
    assert root.is_absolute() and tmp_path not in root.parents and root.name == "baselines"


def test_suite_baselines_cli_lists_the_record():
    proc = run_cli_in_process("suite", "baselines", "--json")
    assert proc.returncode == 0, proc.stderr
    rows = json.loads(proc.stdout)["baselines"]
    assert [r["case"] for r in rows] == [c.name for c in STANDARD]
    assert all(r["shipped"] and r["matches_code"] for r in rows)
    quick = json.loads(run_cli_in_process("suite", "baselines", "--suite", "quick", "--json").stdout)["baselines"]
    assert [r["case"] for r in quick] == [c.name for c in SUITES["quick"]]


@pytest.mark.parametrize("args,fragment", [
    (["suite", "regenerate", "--rtol", "2"], "--rtol"),
    (["suite", "baselines", "--suite", "huge"], "--suite 'huge': allowed"),
    (["suite", "regenerate", "--suite", "quick"], "defines no cases of its own"),
    (["suite", "regenerate", "--out", "/nonexistent-dir/s.zarr.zip"], "directory /nonexistent-dir does not exist"),
    (["suite", "regenerate", "--cases", "rural-cvt,nope", "--out", "/tmp/never-written.zarr.zip"],
     "--cases nope: not a case of suite 'standard'; its cases: straight-ft"),
])
def test_bad_suite_arguments(args, fragment):
    assert_one_line_error(run_cli_in_process(*args), fragment)


def test_cases_know_the_suite_that_defines_them():
    assert {c.origin for c in SUITES["standard"]} == {"standard"}
    assert {c.origin for c in SUITES["quick"]} == {"standard"}
