"""The batch executor says what it waits for: while runs execute on the workers, its progress lines (the heartbeat's
included) name how many run and for how long the longest has (issue #29, item 4)."""

import re
import time

import pytest

from dp_hev.base.progress import PROGRESS_LINE
from dp_hev.runs.batch import execute_tasks


@pytest.mark.slow
def test_progress_names_the_running_tasks_and_the_longest(monkeypatch, capsys):
    monkeypatch.setenv("DP_HEV_PROGRESS", "lines")
    monkeypatch.setenv("DP_HEV_PROGRESS_HEARTBEAT_S", "1")
    monkeypatch.setenv("DP_HEV_RUNNING_POLL_S", "0.3")
    # one worker, a 4 s task then a short one: for ~4 s nothing finishes and one task runs
    out = execute_tasks([(time.sleep, (4.0,), "dp_hev-long"), (time.sleep, (0.5,), "dp_hev-short")], workers=1,
                        desc="batch")
    assert out == [None, None]
    lines = [ln for ln in capsys.readouterr().err.splitlines() if PROGRESS_LINE.match(ln)]
    running = [int(m.group(1)) for ln in lines if (m := re.search(r"1 running, longest for (\d+) s", ln))]
    assert running and max(running) >= 2, lines          # the long task, seen running for seconds
    assert "done in" in lines[-1] and "running" not in lines[-1]


@pytest.mark.slow
def test_a_caller_with_its_own_bar_gets_the_running_text(monkeypatch):
    monkeypatch.setenv("DP_HEV_RUNNING_POLL_S", "1.5")
    seen = []
    execute_tasks([(time.sleep, (3.5,), "dp_hev-long")], workers=1, progress=False, on_running=seen.append)
    # the time is the worker's since the task started, not since a poll first saw it: already at the first poll
    assert re.fullmatch(r"1 running, longest for [1-3] s", next(t for t in seen if t)), seen
    assert seen[-1] == ""                                 # cleared at the end


def test_reproduce_shows_the_workers_state_after_the_batch_name(monkeypatch):
    from dp_hev.studies.reproduce import _Runner

    class Bar:
        n, total, postfixes = 0, 10, []

        def set_postfix_str(self, text):
            self.postfixes.append(text)

        def update(self, k, work=None, free_work=0.0, one_off_s=0.0):   # (the cost-weighted time left's arguments)
            self.n += k

    class Spec:
        label = "straight_ft_Nf3.00"

    class Lib:
        def results(self, specs, workers, scheduler, progress, on_running, on_done=None):
            on_running("2 running, longest for 95 s")
            on_running("")
            return []

    run = _Runner(Lib(), progress=False, total=2, workers=2)
    run.bar = Bar()
    run.many([Spec(), Spec()])
    assert run.bar.postfixes == ["straight_ft_Nf3.00 .. (2 runs)",
                                 "straight_ft_Nf3.00 .. (2 runs): 2 running, longest for 95 s",
                                 "straight_ft_Nf3.00 .. (2 runs)"]


@pytest.mark.slow
def test_costs_weigh_each_finished_task_in_the_time_left(monkeypatch):
    import dp_hev.runs.batch as batch
    seen = {}

    class Bar:
        def __init__(self, total, desc, unit, work_total=None):
            seen["work_total"], seen["updates"] = work_total, []

        def update(self, n=1, work=None, free_work=0.0, one_off_s=0.0):
            seen["updates"].append((n, work))
            seen.setdefault("one_off", []).append(one_off_s)

        def set_postfix_str(self, text):
            pass

        def close(self):
            pass

    monkeypatch.setattr(batch, "progress_bar", Bar)
    execute_tasks([(time.sleep, (0.1,), "dp_hev-cheap"), (time.sleep, (0.3,), "dp_hev-dear")], workers=1,
                  costs=[1.0, 9.0])
    assert seen["work_total"] == 10.0
    assert sorted(seen["updates"]) == [(1, 1.0), (1, 9.0)]      # each task's own cost, whatever the order
    assert all(0.0 <= t < 0.05 for t in seen["one_off"])         # time.sleep compiles nothing on the worker


def test_a_tasks_compile_time_is_measured_where_it_runs():
    import numba
    from dp_hev.runs.batch import _clocked

    def compiles(x):
        return numba.njit(lambda y: y + 1)(x)
    out, compile_s = _clocked("dp_hev-k", compiles, 1)
    assert out == 2 and compile_s > 0.0
    assert _clocked("dp_hev-k", time.sleep, 0.2)[1] < 0.05              # time that is not compilation is not counted


def test_reproduce_counts_each_run_of_a_batch_as_it_finishes():
    # a batch of 3 runs on workers: the bar moves run by run with each run's cost and its worker's compile share, and
    # the batch's end counts only the run that was reused (no run twice)
    from dp_hev.runs.cost import run_cost
    from dp_hev.studies.reproduce import COLD_COMPILE_SHARE, _Runner
    updates, expected = [], []

    class Bar:
        n, total = 0, 10

        def set_postfix_str(self, text):
            pass

        def update(self, k, work=None, free_work=0.0, one_off_s=0.0):
            self.n += k
            updates.append((k, work, free_work, one_off_s))

        def expect_one_off(self, seconds):
            expected.append(seconds)

    class Spec:
        scenario, ratio_mode = "straight-1km", "fixed"

        def __init__(self, label):
            self.label = label

    class Result:
        def __init__(self, spec, reused):
            self.spec, self.reused, self.wall_time_s, self.error, self.summary, self.store = spec, reused, 1.0, None, {}, ""

    specs = [Spec("a"), Spec("b"), Spec("c")]

    class Lib:
        def results(self, specs, workers, scheduler, progress, on_running, on_done=None):
            on_done(specs[2], 12.5)            # finished first, its worker compiled for 25 s beside another
            on_done(specs[0], 0.0)
            return [Result(specs[0], False), Result(specs[1], True), Result(specs[2], False)]

    run = _Runner(Lib(), progress=False, total=3, workers=2, lengths_m={"straight-1km": 1000.0}, modes_here=("state",))
    run.bar = Bar()
    run.many(specs)
    cost = run_cost(1000.0, "fixed")
    assert updates == [(1, cost, 0.0, 12.5), (1, cost, 0.0, 0.0), (1, 0, cost, 0.0)]
    assert run.bar.n == 3 and [e["label"] for e in run.log] == ["a", "b", "c"]
    # 12.5 s of compilation in the first run: a cold cache; this process, which has run nothing yet, will load and
    # compile what its rate-limited CVT run needs
    assert expected == pytest.approx([COLD_COMPILE_SHARE["first_here"] * 12.5] * 2, abs=0.5)


@pytest.mark.slow
def test_batches_in_one_batch_cluster_share_its_worker_processes(monkeypatch):
    # dp-hev reproduce's batches: one set of worker processes (started once, its kernels loaded once), closed after
    import os

    from dp_hev.runs.batch import _workers_compile_s, batch_cluster
    with batch_cluster(1, None) as none:
        assert none is None                                    # one worker: the caller runs in its own process
    done = []
    with batch_cluster(2) as address:
        first = execute_tasks([(os.getpid, (), f"dp_hev-a{i}") for i in range(4)], scheduler=address, progress=False,
                              on_done=lambda res, one_off: done.append(one_off))
        second = execute_tasks([(os.getpid, (), f"dp_hev-b{i}") for i in range(4)], scheduler=address, progress=False)
        from distributed import Client
        with Client(address) as client:
            assert _workers_compile_s(client) >= 0.0          # the workers' compile clocks answer
    assert set(second) <= set(first) and os.getpid() not in first and len(set(first) | set(second)) <= 2
    assert len(done) == 4 and all(0.0 <= t < 0.05 for t in done)    # os.getpid compiles nothing
    from dp_hev.errors import InputError
    monkeypatch.setenv("DP_HEV_SCHEDULER_TIMEOUT_S", "1")
    with pytest.raises(InputError, match="cannot connect"):    # closed at the end
        execute_tasks([(os.getpid, (), "dp_hev-c")], scheduler=address, progress=False)


@pytest.mark.slow
def test_a_workers_solve_sends_its_progress_lines_to_the_client(monkeypatch, tmp_path):
    # a sweep's run on a worker: its passes' lines (every stage here, interval 0) reach the client, which names the
    # longest-running task's last line after the count; nothing of it is printed by the worker itself
    from dp_hev.dp.grid import load_grid
    from dp_hev.studies.sweep import solve_run
    monkeypatch.setenv("DP_HEV_PROGRESS_INTERVAL_S", "0")
    monkeypatch.setenv("DP_HEV_RUNNING_POLL_S", "0.2")
    seen = []
    grid = load_grid("coarse").to_dict()
    (tmp_path / "runs").mkdir()
    out = execute_tasks([(solve_run, ("rural-6.8km", grid, {"transmission": "cvt"}, str(tmp_path), "r0"), "dp_hev-r0")],
                        workers=1, progress=False, on_running=seen.append)
    assert out[0]["status"] == "ok"
    inner = [t for t in seen if "(dp_hev-r0: " in t]
    assert any(re.search(r"1 running, longest for \d+ s \(dp_hev-r0: backward .*\d+/\d+ stage", t) for t in inner)
    assert not any(PROGRESS_LINE.match(t.split("(dp_hev-r0: ")[-1]) for t in inner)   # the worker's stamp dropped


def test_progress_lines_go_to_a_forwarding_receiver():
    from dp_hev.base.progress import LineProgress, forwarded_to, forwarding, progress_bar
    got = []
    assert not forwarding()
    with forwarded_to(got.append):
        assert forwarding()
        bar = progress_bar(total=2, desc="pass", unit="stage")
        assert isinstance(bar, LineProgress)
        bar._interval = 0.0
        bar.update(1)
        bar.close()
    assert not forwarding()
    assert len(got) == 2 and all(PROGRESS_LINE.match(g) for g in got) and "1/2 stage" in got[0]
