"""One writer per store, with real processes: a second writer is told who holds the store, a killed holder's lock
is taken over at once, a waiting writer says why it waits."""

import multiprocessing as mp
import os
import signal

import pytest

from dp_hev.base.locks import lock_holder, lock_path, store_lock
from dp_hev.errors import StoreError


def _hold(store, ready, release):
    with store_lock(store):
        ready.set()
        release.wait(30)


@pytest.fixture
def holder(tmp_path):
    ctx = mp.get_context("spawn")
    ready, release = ctx.Event(), ctx.Event()
    p = ctx.Process(target=_hold, args=(str(tmp_path / "run.zarr"), ready, release))
    p.start()
    assert ready.wait(60)
    yield p, release
    if p.is_alive():       # (a killed holder may have died inside the event's lock: do not touch it then)
        release.set()
        p.join(30)


def test_a_second_writer_gets_one_line_naming_the_holder(tmp_path, holder):
    p, _ = holder
    store = tmp_path / "run.zarr"
    assert lock_holder(store)["pid"] == p.pid
    with pytest.raises(StoreError, match=rf"run.zarr: .*pid {p.pid} on .* is writing this store") as err:
        with store_lock(store):
            pass
    assert "\n" not in str(err.value)


def test_a_killed_holders_lock_is_taken_over(tmp_path, holder):
    p, _ = holder
    os.kill(p.pid, signal.SIGKILL)
    p.join(30)
    assert lock_path(tmp_path / "run.zarr").exists()          # the file stays behind; its lock died with p
    with store_lock(tmp_path / "run.zarr"):
        assert lock_holder(tmp_path / "run.zarr")["pid"] == os.getpid()
    assert not lock_path(tmp_path / "run.zarr").exists()


def test_a_waiting_writer_says_why_and_goes_on_when_the_holder_ends(tmp_path, holder):
    p, release = holder
    said = []

    def on_wait(text):
        said.append(text)
        release.set()                  # the holder finishes while we wait
    with store_lock(tmp_path / "run.zarr", wait_s=30, on_wait=on_wait):
        pass
    assert len(said) == 1 and f"pid {p.pid}" in said[0] and "waiting for" in said[0]
