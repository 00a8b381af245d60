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
