"""Long commands are never silent: a bar on a terminal, timestamped plain lines when redirected."""

import io
import json
from pathlib import Path

import pytest

from dp_hev.base import progress as pg
from tests.helpers import run_cli_subprocess

SMALL = Path(__file__).resolve().parents[1] / "data" / "legacy-straight-300m.toml"


def test_lines_carry_time_count_share_and_estimate():
    out = io.StringIO()
    bar = pg.LineProgress(total=4, desc="reproduce", unit="run", interval_s=0.0, stream=out)
    bar.update(1)
    bar.set_postfix_str("straight-ft")
    bar.update(1)
    bar.update(2)          # the last step: no count line, close() says done
    bar.close()
    lines = out.getvalue().splitlines()
    assert len(lines) == 3
    assert all(pg.PROGRESS_LINE.match(line) for line in lines)
    assert "reproduce: 1/4 run (25 %)" in lines[0] and "left" in lines[0]
    assert lines[1].endswith(" - straight-ft") and "2/4 run (50 %)" in lines[1]
    assert "4/4 run (100 %), done in" in lines[2]


def test_quick_work_prints_nothing():
    out = io.StringIO()
    bar = pg.LineProgress(total=10, desc="backward", unit="stage", interval_s=60.0, stream=out)
    for _ in range(10):
        bar.update()
    bar.close()
    assert out.getvalue() == ""


def test_unknown_total_and_resumed_count():
    out = io.StringIO()
    bar = pg.LineProgress(total=None, desc="time multiplier", unit="pass", interval_s=0.0, stream=out)
    bar.update(1)
    assert "time multiplier: 1 pass, " in out.getvalue() and "%" not in out.getvalue()
    out = io.StringIO()
    bar = pg.LineProgress(total=10, desc="b", unit="stage", initial=6, interval_s=0.0, stream=out)
    bar.update(2)
    assert "8/10 stage (80 %)" in out.getvalue()


@pytest.mark.parametrize("mode, cls", [("lines", pg.LineProgress), ("off", pg._Silent)])
def test_mode_by_environment(monkeypatch, mode, cls):
    monkeypatch.setenv("DP_HEV_PROGRESS", mode)
    assert type(pg.progress_bar(total=3, desc="x")) is cls


def test_redirected_stderr_gets_lines(monkeypatch):
    monkeypatch.delenv("DP_HEV_PROGRESS", raising=False)
    monkeypatch.setattr(pg.sys, "stderr", io.StringIO())     # not a terminal
    assert type(pg.progress_bar(total=3, desc="x")) is pg.LineProgress


@pytest.mark.slow
def test_solve_redirected_prints_progress_lines_and_clean_json(monkeypatch, tmp_path):
    monkeypatch.setenv("DP_HEV_PROGRESS_INTERVAL_S", "0")
    # a small mission (the 300 m straight): the progress lines and the clean JSON are the point, not the solve
    proc = run_cli_subprocess("solve", str(SMALL), "--grid", "coarse", "--out", str(tmp_path / "s.zarr"), "--json")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["fuel_g"] > 0            # stdout stays pure JSON
    lines = proc.stderr.strip().splitlines()
    assert lines and all(pg.PROGRESS_LINE.match(line) for line in lines), proc.stderr
    assert any("backward pass" in line and "stage" in line for line in lines)
    assert any("time multiplier" in line for line in lines)
    quiet = run_cli_subprocess("solve", str(SMALL), "--grid", "coarse", "--out", str(tmp_path / "q.zarr"), "--quiet")
    assert quiet.returncode == 0 and quiet.stderr == "", quiet.stderr


def test_a_count_that_stands_still_still_reports_and_stops_when_closed(monkeypatch):
    """A long run inside a batch moves no count for minutes: the open reporter repeats its state every heartbeat
    (DP_HEV_PROGRESS_HEARTBEAT_S), and says nothing more once closed."""
    import io
    import time as _time
    from dp_hev.base.progress import LineProgress
    monkeypatch.setenv("DP_HEV_PROGRESS_HEARTBEAT_S", "0.15")
    out = io.StringIO()
    outer = LineProgress(total=4, desc="batch", unit="run", interval_s=100.0, stream=out)
    inner = LineProgress(total=10, desc="one run", unit="stage", interval_s=100.0, stream=out)
    _time.sleep(1.2)
    beats = [line for line in out.getvalue().splitlines() if "still working" in line]
    assert len(beats) >= 2 and all(pg.PROGRESS_LINE.match(b) for b in beats)
    assert all("one run" in b for b in beats)            # the innermost open reporter speaks
    inner.close()
    outer.close()
    n = len(out.getvalue().splitlines())
    _time.sleep(0.5)
    assert len(out.getvalue().splitlines()) == n         # closed: silent
    # a reporter dropped without close() (an aborted command) falls out: it does not talk for ever
    LineProgress(total=3, desc="dropped", unit="run", interval_s=100.0, stream=out)
    _time.sleep(0.8)
    assert "dropped" not in out.getvalue()


def test_the_time_left_weighs_steps_by_their_cost(monkeypatch):
    # three cheap runs done in 3 s, one costing 30 times each of them left: counting runs would say 1 s left,
    # the cost says 90 s; a reused run (free_work) leaves the total without adding time
    clock = [100.0]
    monkeypatch.setattr(pg.time, "monotonic", lambda: clock[0])
    out = io.StringIO()
    bar = pg.LineProgress(total=5, desc="reproduce", unit="run", interval_s=0.0, stream=out, work_total=63.0)
    clock[0] += 3.0
    bar.update(3, work=3.0)
    bar.update(1, work=0.0, free_work=30.0)      # a run reused from its store: 30 of the total cost no time
    clock[0] += 20.0
    bar._emit(still=True)                         # a heartbeat 20 s on: counts down to the projected end
    clock[0] += 20.0
    bar._emit(still=True)                         # past it: no estimate rather than a wrong one
    bar.close()
    lines = out.getvalue().splitlines()
    assert "3/5 run (60 %), 3 s elapsed, about 60 s left" in lines[0]
    assert "4/5 run (80 %), 3 s elapsed, about 30 s left" in lines[1]
    assert "23 s elapsed, about 10 s left, still working" in lines[2]
    assert "43 s elapsed, still working" in lines[3] and "left" not in lines[3]
    est = pg.WorkEstimate(10.0)
    assert est.left_s(5.0) is None                       # nothing done yet: no estimate
    est.add(10.0)
    assert est.left_s(5.0) is None                       # the estimate's total reached: none either


def test_a_terminal_bar_shows_the_cost_weighted_time_left(monkeypatch):
    buf = io.StringIO()
    monkeypatch.setenv("DP_HEV_PROGRESS", "bar")
    monkeypatch.setattr(pg.sys, "stderr", buf)
    bar = pg.progress_bar(total=4, desc="reproduce", unit="run", work_total=40.0)
    bar.set_postfix_str("rural_ft")
    bar.update(1, work=10.0)
    assert bar.postfix.startswith("about ") and bar.postfix.endswith("left - rural_ft")
    bar.close()


def test_the_run_cost_orders_the_reproductions_runs():
    from dp_hev.runs.cost import run_cost
    straight_ft, rural_ft = run_cost(1000.0, "fixed"), run_cost(6800.0, "fixed")
    rural_free, rural_state = run_cost(6800.0, "free"), run_cost(6800.0, "state")
    assert straight_ft < rural_ft < rural_free < rural_state
    assert run_cost(2000.0, "free") < run_cost(4000.0, "free")


#: dp-hev reproduce in one process, warm cache, 2-core dev VM (2026-12-24): each run's time in the order run, seconds
#: (19 straight FT, the rural FT, six CVT-efficiency runs, the rate-limited CVT, the seventh); the estimate's
#: calibration data (dp_hev.runs.cost)
REPRODUCE_RUNS_S = {
    "default": [2.0, 1.3, 1.0, 1.0, 1.1, 1.0, 1.3, 1.0, 1.7, 1.6, 1.0, 1.3, 1.2, 1.0, 1.7, 1.3, 1.3, 1.6, 1.4,
                4.2, 15.0, 14.7, 14.3, 11.2, 16.2, 12.5, 18.9, 15.3],
    "coarse": [2.9, 1.0, 1.2, 1.2, 1.4, 1.3, 1.4, 1.1, 1.0, 1.3, 1.1, 1.3, 1.6, 1.3, 1.3, 1.3, 1.0, 1.6, 1.0,
               2.5, 4.6, 3.6, 3.7, 4.2, 3.5, 3.9, 18.4, 4.2],
}


@pytest.mark.parametrize("grid, method", [("default", "repair"), ("coarse", "lattice")])
def test_the_cost_weighted_estimate_replays_a_measured_reproduction_within_2x(grid, method):
    # the bar counts each run as it finishes: replayed at every finished run once a quarter of them are done (the
    # last excepted: nothing is left), the time left is within 2x of the time the rest took
    from dp_hev.runs.cost import run_cost
    runs_s = REPRODUCE_RUNS_S[grid]
    costs = ([run_cost(1000.0, "fixed")] * 19 + [run_cost(6800.0, "fixed")] + [run_cost(6800.0, "free")] * 6
             + [run_cost(6800.0, "state", method), run_cost(6800.0, "free")])
    est = pg.WorkEstimate(sum(costs))
    elapsed, end_s = 0.0, sum(runs_s)
    for i, (t, c) in enumerate(zip(runs_s, costs), start=1):
        elapsed += t
        est.add(c, elapsed)
        if len(runs_s) / 4 <= i < len(runs_s):
            assert 0.5 <= est.left_s(elapsed) / (end_s - elapsed) <= 2.0, (i, est.left_s(elapsed), end_s - elapsed)


def test_one_off_work_is_left_out_of_the_rate():
    # a cold first run: 60 s of its 62 s compile the kernels; nine more runs of the same cost are left. Extrapolating
    # the elapsed time would say 9 x 62 s; the compilation left out, 9 x 2 s
    compiled = [0.0]
    est = pg.WorkEstimate(10.0, one_off_s=lambda: compiled[0])
    compiled[0] = 60.0
    est.add(1.0, 62.0)
    assert est.left_s(62.0) == pytest.approx(18.0)
    assert pg.WorkEstimate(10.0).left_s(1.0) is None
    # the same run on a worker: its compilation measured there and passed with the work it came with
    est = pg.WorkEstimate(10.0)
    est.add(1.0, 62.0, one_off_s=60.0)
    assert est.left_s(62.0) == pytest.approx(18.0)
    est.expect_one_off(9.0)                       # a later ratio mode's kernels still to compile
    assert est.left_s(62.0) == pytest.approx(27.0) and est.left_s(70.0) == pytest.approx(19.0)


def test_the_jit_compile_clock_counts_a_compilation():
    import numba
    from dp_hev.base.numba_config import jit_compile_seconds
    before = jit_compile_seconds()

    @numba.njit
    def f(x):
        return x + 1
    f(1)
    assert jit_compile_seconds() > before


def test_a_counted_bar_leaves_this_process_compilation_out(monkeypatch):
    # a solve's first stage of 364 compiles the kernels on a cold cache (50 of its 51 s): the count-based time left
    # extrapolates the 1 s of work, not the 51 s
    import numba  # noqa: F401  (a reporter counts compilation only where Numba is loaded)
    import dp_hev.base.numba_config as nc
    clock, compiled = [100.0], [7.0]
    monkeypatch.setattr(pg.time, "monotonic", lambda: clock[0])
    monkeypatch.setattr(nc, "jit_compile_seconds", lambda: compiled[0])
    out = io.StringIO()
    bar = pg.LineProgress(total=364, desc="backward pass", unit="stage", interval_s=0.0, stream=out)
    clock[0] += 51.0
    compiled[0] += 50.0
    bar.update(1)
    bar.close()
    assert "1/364 stage (0 %), 51 s elapsed, about 6.0 min left" in out.getvalue().splitlines()[0]
