"""Batches of independent solves on ``dask.distributed``: the one executor of ``dp-hev sweep``, of
``dp-hev reproduce``'s batches and of the run library.

A task is ``(function, args, key)``; the function runs on a worker and must be importable there
(dp_hev installed at the same version), its arguments plain data.
"""

from __future__ import annotations

import os

from ..base.progress import progress_bar
from ..errors import InputError

__all__ = ["execute_tasks"]


def execute_tasks(tasks, workers: int = 2, scheduler: str | None = None, progress: bool = True,
                  desc: str = "runs") -> list:
    """Run ``(function, args, key)`` tasks on ``dask.distributed``; results in completion order.

    A ``LocalCluster`` of ``workers`` processes (one thread each, Numba threads split between them) is
    started when no ``scheduler`` address is given, and closed afterwards; a progress bar counts tasks.
    This is the machinery of ``dp-hev sweep`` and of ``dp-hev reproduce``'s sweeps.
    """
    from distributed import Client, LocalCluster, as_completed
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
        threads = max(1, (os.cpu_count() or 1) // workers)
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                               env={"NUMBA_NUM_THREADS": str(threads)})
        client = Client(cluster)
    bar = None
    try:
        if progress:
            bar = progress_bar(total=len(tasks), desc=desc, unit="run")
        futures = [client.submit(fn, *args, key=key, pure=False) for fn, args, key in tasks]
        out = []
        for fut in as_completed(futures):
            out.append(fut.result())
            if bar is not None:
                bar.update(1)
        return out
    finally:
        if bar is not None:
            bar.close()
        client.close()
        if cluster is not None:
            cluster.close()
