"""Batches of independent solves on ``dask.distributed``: the one executor of ``dp-hev sweep``, of
``dp-hev reproduce``'s batches and of the run library.

A task is ``(function, args, key)``; the function runs on a worker and must be importable there
(dp_hev installed at the same version), its arguments plain data.
"""

from __future__ import annotations

import contextlib
import os
import threading
import time

from ..base.progress import PROGRESS_LINE, progress_bar
from ..errors import InputError

__all__ = ["PROGRESS_TOPIC", "batch_cluster", "execute_tasks"]


def execute_tasks(tasks, workers: int = 2, scheduler: str | None = None, progress: bool = True,
                  desc: str = "runs", on_running=None, costs=None, on_done=None) -> list:
    """Run ``(function, args, key)`` tasks on ``dask.distributed``; results in completion order.

    A ``LocalCluster`` of ``workers`` processes (one thread each, Numba threads split between them) is
    started when no ``scheduler`` address is given, and closed afterwards; a progress bar counts tasks.
    This is the machinery of ``dp-hev sweep`` and of ``dp-hev reproduce``'s sweeps.

    While tasks run, the bar's postfix says how many are executing on the workers and for how long the longest has
    (``2 running, longest for 95 s``), polled every ``DP_HEV_RUNNING_POLL_S`` seconds (default 5); the progress
    heartbeat repeats it when no run finishes for a while (:mod:`dp_hev.base.progress`), so a long batch is never
    silent and says what it waits for. ``on_running(text)``, when given, receives the same text instead (``""`` when
    none runs, and at the end): a caller with a bar of its own (``dp-hev reproduce``) shows it there. The text
    ends with the last progress line the longest-running task's solve sent from its worker (its passes and stages,
    :func:`dp_hev.base.progress.forwarded_to`; a solve shorter than the progress interval sends none).

    ``costs`` (one per task, e.g. :func:`dp_hev.runs.cost.run_cost`): the bar's time left weighs each finished task by
    its cost instead of counting tasks (a batch of routes of different lengths and ratio modes; counted, the time left
    of a sweep whose short runs finish first is too low by the ratio of the run costs). Each task's compilation of
    Numba kernels on its worker (a cold cache: the first tasks of each ratio mode) is one-off work the tasks still to
    come will not repeat: as each task finishes, the workers are asked how long they have compiled
    (:func:`dp_hev.base.numba_config.jit_compile_seconds`) and the bar leaves the share of the wall time it cost (the
    seconds over the number of workers) out of the rate, as it does for compilation in this process (measured: a
    cold coarse ``dp-hev reproduce --workers 2`` said 1.6 min left for 42 s when the workers' compilation counted as
    run time).

    ``on_done(result, one_off_s)``, when given, is called as each task finishes (in completion order) with its result
    and that share of its worker's compile time in seconds of wall time: a caller with a bar of its own counts it there.
    """
    from distributed import Client, as_completed
    if not tasks:
        return []
    cluster = None
    if scheduler:
        # how long to wait for a scheduler to answer: DP_HEV_SCHEDULER_TIMEOUT_S (default 20 s, a busy cluster's
        # scheduler may be slow to accept a new client)
        timeout_s = float(os.environ.get("DP_HEV_SCHEDULER_TIMEOUT_S", "20"))
        try:
            client = Client(scheduler, timeout=timeout_s)
        except (OSError, TimeoutError) as err:
            raise InputError(f"--scheduler {scheduler}: cannot connect within {timeout_s:g} s ({type(err).__name__}); "
                             f"is a dask scheduler running there?") from None
    else:
        cluster = _local_cluster(workers)
        client = Client(cluster)
    bar = None
    stop, watcher = threading.Event(), None
    try:
        if progress:
            bar = progress_bar(total=len(tasks), desc=desc, unit="run",
                               work_total=float(sum(costs)) if costs is not None else None)
        show = on_running if on_running is not None else (bar.set_postfix_str if bar is not None else None)
        n_workers = workers if cluster is not None else max(len(client.scheduler_info().get("workers", {})), 1)
        compiled = _workers_compile_s(client)       # (also starts each worker's compile clock before its tasks)
        latest = {}            # task key -> the last progress line its worker sent (_clocked)
        if show is not None:
            client.subscribe_topic(PROGRESS_TOPIC, lambda event: latest.__setitem__(event[1]["key"], event[1]["line"]))
        futures = [client.submit(_clocked, key, fn, *args, key=key, pure=False) for fn, args, key in tasks]
        cost_of = {str(f.key): float(w) for f, w in zip(futures, costs)} if costs is not None else {}
        if show is not None:
            watcher = threading.Thread(target=_watch_running, daemon=True, name="dp-hev-running",
                                       args=(client, {str(f.key) for f in futures}, show, stop,
                                             float(os.environ.get("DP_HEV_RUNNING_POLL_S", "5")), latest))
            watcher.start()
        out = []
        for fut in as_completed(futures):
            result, compile_s = fut.result()
            out.append(result)
            # the wall time the workers' compilation cost since the last task finished: every worker's compile
            # seconds so far (asked now, so a worker that compiles the same kernels in a task still running counts
            # at once), over the number of workers, as the others go on meanwhile; the task's own seconds when the
            # workers cannot be asked
            now = _workers_compile_s(client)
            if now is not None and compiled is not None:
                one_off, compiled = max(now - compiled, 0.0) / n_workers, now
            else:
                one_off = compile_s / n_workers
            if bar is not None:
                bar.update(1, work=cost_of.get(str(fut.key)), one_off_s=one_off)
            if on_done is not None:
                on_done(result, one_off)
        return out
    finally:
        stop.set()
        if watcher is not None:
            watcher.join(timeout=5.0)         # (a poll in flight ends first: the closing line has no stale count)
            with contextlib.suppress(Exception):
                client.unsubscribe_topic(PROGRESS_TOPIC)
        if on_running is not None:
            on_running("")
        if bar is not None:
            bar.set_postfix_str("")
            bar.close()
        client.close()
        if cluster is not None:
            cluster.close()


def _local_cluster(workers: int):
    """``workers`` local worker processes of one thread each, the machine's Numba threads split between them."""
    from distributed import LocalCluster
    threads = max(1, (os.cpu_count() or 1) // workers)
    return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                        env={"NUMBA_NUM_THREADS": str(threads)})


@contextlib.contextmanager
def batch_cluster(workers: int, scheduler: str | None = None):
    """The scheduler address for several :func:`execute_tasks` calls in a row: ``scheduler`` when given, else a
    ``LocalCluster`` of ``workers`` processes started once and closed at the end (None when ``workers <= 1``: the
    caller runs in its own process).

    Why: a cluster per batch starts its worker processes again, and each loads the kernels again (from the cache
    the first batch wrote), on every batch of ``dp-hev reproduce``; one cluster pays that once.
    """
    if scheduler or workers <= 1:
        yield scheduler
        return
    cluster = _local_cluster(workers)
    try:
        yield cluster.scheduler_address
    finally:
        cluster.close()


def _compile_s() -> float:
    """On a worker (``Client.run``): the seconds its process has spent compiling Numba kernels (the clock starts at
    the first call)."""
    from ..base.numba_config import jit_compile_seconds
    return jit_compile_seconds()


def _workers_compile_s(client) -> float | None:
    """The compile seconds of every worker of ``client`` summed, or None when they cannot be asked."""
    try:
        return float(sum(client.run(_compile_s).values()))
    except Exception:        # a worker lost, the client closing: the tasks' own figures stand in
        return None


#: The topic under which a worker's task sends its progress lines to the client (``Worker.log_event``).
PROGRESS_TOPIC = "dp-hev-progress"


def _clocked(key: str, fn, *args):
    """On a worker: ``(fn(*args), seconds this call spent compiling Numba kernels)``, the progress lines of the
    reporters ``fn`` opens sent to the client under :data:`PROGRESS_TOPIC` (``{"key", "line"}``)."""
    from ..base.numba_config import jit_compile_seconds
    from ..base.progress import forwarded_to
    before = jit_compile_seconds()
    try:
        from distributed import get_worker
        worker = get_worker()
    except (ImportError, ValueError):      # not on a worker (called in a process of its own): lines stay there
        return fn(*args), jit_compile_seconds() - before

    def send(line: str) -> None:
        with contextlib.suppress(Exception):   # a progress line is never worth failing the task
            worker.log_event(PROGRESS_TOPIC, {"key": key, "line": line})
    with forwarded_to(send):
        out = fn(*args)
    return out, jit_compile_seconds() - before


def _watch_running(client, keys: set, show, stop: threading.Event, every_s: float, latest=None) -> None:
    """Until ``stop``: every ``every_s`` s, ``show`` (a bar's ``set_postfix_str``) how many of ``keys`` execute on the
    workers now and how long the longest of them has (each worker's own clock since the task started executing,
    :func:`_executing_for_s`; a task merely assigned to a worker does not count), and the last progress line that
    task's worker sent (``latest``: key -> line, :func:`_clocked`), e.g. ``2 running, longest for 95 s
    (dp_hev-rural_cvt: backward pass 2 mu=1.9e-03: 120/364 stage (33 %), 30 s elapsed, about 61 s left)``."""
    while not stop.wait(every_s):
        try:
            per_worker = client.run(_executing_for_s)
        except Exception:          # a worker lost, the client closing: the next poll tries again
            continue
        running = {k: t for ages in per_worker.values() for k, t in ages.items() if k in keys}
        if stop.is_set():
            return
        if not running:
            show("")
            continue
        key = max(running, key=running.get)
        line = (latest or {}).get(key)
        inner = f" ({key}: {PROGRESS_LINE.sub('', line)})" if line else ""
        show(f"{len(running)} running, longest for {running[key]:.0f} s{inner}")


def _executing_for_s(dask_worker) -> dict:
    """On a worker (``Client.run``): ``{key: seconds since it started executing}`` of the tasks it executes now, from
    the start time the worker records for each (what its heartbeat reports to the scheduler)."""
    now, tasks = time.time(), dask_worker.state.tasks
    return {str(k): now - tasks[k].start_time for k in dask_worker.active_keys
            if k in tasks and tasks[k].start_time is not None}
