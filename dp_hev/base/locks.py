"""One writer per store: an advisory lock beside it, naming its holder, released when the holder ends.

``with store_lock(path):`` takes an exclusive ``flock`` on ``.NAME.lock`` beside the store and writes the holder
(host, pid, start time, command) into it. The operating system drops the lock when the process ends, however it
ends (SIGKILL included), so a lock is never stale: a dead holder's file is simply taken over. A second writer
gets one line naming the holder (or, with ``wait_s``, waits for it). Readers never need the lock: stores are
written under a temporary name and renamed into place.

On network filesystems ``flock`` works where the server supports locks (NFS v4 and Lustre with ``flock``
mounted); where it does not, two writers on different hosts are not kept apart (docs/store.md says so).
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import socket
import sys
import time
from pathlib import Path

from ..errors import StoreError

__all__ = ["store_lock", "lock_path", "lock_holder"]


def lock_path(store: str | Path) -> Path:
    """The lock file of ``store``: ``.NAME.lock`` in the same directory."""
    store = Path(store)
    return store.with_name(f".{store.name}.lock")


def lock_holder(store: str | Path) -> dict | None:
    """What the lock file of ``store`` says about its holder (host, pid, since, command), or None."""
    try:
        return json.loads(lock_path(store).read_text() or "null")
    except (OSError, ValueError):
        return None


def _describe(holder: dict | None) -> str:
    if not holder:
        return "another process"
    since = time.strftime("%H:%M:%S", time.localtime(holder.get("since", 0)))
    return (f"{holder.get('command', 'dp-hev')} (pid {holder.get('pid')} on {holder.get('host')}, "
            f"since {since})")


@contextlib.contextmanager
def store_lock(store: str | Path, wait_s: float = 0.0, poll_s: float = 0.2, on_wait=None):
    """Hold the write lock of ``store`` for the ``with`` block.

    Parameters
    ----------
    store : path of the store (it need not exist yet)
    wait_s : float
        How long to wait for another holder to finish; 0: fail at once.
    on_wait : callable, optional
        Called once with a sentence naming the holder when the wait begins (a long command says why it pauses).

    Raises
    ------
    StoreError
        One line naming the holder, when it still holds the lock after ``wait_s``.
    """
    path = lock_path(store)
    deadline = time.monotonic() + wait_s
    told = False
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as err:
            os.close(fd)
            if err.errno not in (errno.EAGAIN, errno.EACCES):
                raise
            if time.monotonic() >= deadline:
                raise StoreError(f"{store}: {_describe(lock_holder(store))} is writing this store; wait for it to "
                                 f"finish or write elsewhere (--out)") from None
            if on_wait is not None and not told:
                on_wait(f"{store}: waiting for {_describe(lock_holder(store))}, which is writing it")
                told = True
            time.sleep(poll_s)
            continue
        # the holder before us may have removed the file after we opened it: lock the file that is there now
        try:
            same = os.fstat(fd).st_ino == os.stat(path).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    try:
        prog = os.path.basename(sys.argv[0]) if sys.argv else ""
        command = f"dp-hev {' '.join(sys.argv[1:3])}" if prog in ("dp-hev", "__main__.py") else "a dp_hev process"
        info = {"host": socket.gethostname(), "pid": os.getpid(), "since": time.time(), "command": command}
        os.ftruncate(fd, 0)
        os.write(fd, json.dumps(info).encode())
        yield path
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(path)           # under the lock: a waiter that opened the old file re-checks the inode
        os.close(fd)
