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

        def update(self, k, work=None, free_work=0.0):      # (the cost-weighted time left's arguments)
            self.n += k

    class Spec:
        label = "straight_ft_Nf3.00"

    class Lib:
        def results(self, specs, workers, scheduler, progress, on_running):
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

        def update(self, n=1, work=None, free_work=0.0):
            seen["updates"].append((n, work))

        def set_postfix_str(self, text):
            pass

        def close(self):
            pass

    monkeypatch.setattr(batch, "progress_bar", Bar)
    execute_tasks([(time.sleep, (0.1,), "dp_hev-cheap"), (time.sleep, (0.3,), "dp_hev-dear")], workers=1,
                  costs=[1.0, 9.0])
    assert seen["work_total"] == 10.0
    assert sorted(seen["updates"]) == [(1, 1.0), (1, 9.0)]      # each task's own cost, whatever the order
