"""Progress of long commands: a bar on a terminal, timestamped plain lines when the output is redirected.

A solve, a reproduction or a sweep runs for minutes; a CI log or a batch job's output file must show that
it is alive and how far it got, where a terminal bar would either disappear (``tqdm(disable=None)``) or
fill the file with carriage returns. :func:`progress_bar` returns a ``tqdm`` bar when stderr is a
terminal and otherwise a :class:`LineProgress`, which speaks tqdm's small interface (``update``,
``set_postfix``, ``set_postfix_str``, ``close``, ``n``, ``total``) and writes one line at most every
``DP_HEV_PROGRESS_INTERVAL_S`` seconds (default 10), plus a closing line for anything that ran longer::

    [dp-hev 14:03:07] backward mu=1.234e-03: 120/340 stage (35 %), 12 s elapsed, about 22 s left

``DP_HEV_PROGRESS`` = ``bar`` | ``lines`` | ``off`` forces a mode (default: ``bar`` on a terminal, else
``lines``). Everything goes to stderr, so ``--json`` output on stdout stays clean.

A count can stand still for minutes (one long run of a batch, a worker's solve): while any line reporter is open
and no progress line at all has been written for ``DP_HEV_PROGRESS_HEARTBEAT_S`` seconds (default 30), the
innermost open one writes its state again with ``still working``, so a redirected log never goes silent longer.

Inside :func:`forwarded_to` (a Dask worker's task, :mod:`dp_hev.runs.batch`) the reporters opened in that thread
send their lines to a callable instead (the client shows the latest line of the longest-running task), whatever
stderr is.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import sys
import threading
import time
import weakref

__all__ = ["progress_bar", "LineProgress", "WorkEstimate", "PROGRESS_LINE", "forwarded_to", "forwarding"]

#: What a plain progress line looks like (tests tell them apart from an error line by this).
PROGRESS_LINE = re.compile(r"^\[dp-hev \d\d:\d\d:\d\d\] ")

_MODES = ("bar", "lines", "off")


def _interval_s() -> float:
    try:
        return max(0.0, float(os.environ.get("DP_HEV_PROGRESS_INTERVAL_S", "10")))
    except ValueError:
        return 10.0


def _heartbeat_s() -> float:
    try:
        return max(0.05, float(os.environ.get("DP_HEV_PROGRESS_HEARTBEAT_S", "30")))
    except ValueError:
        return 30.0


# the open line reporters (weak references: one dropped without close() falls out), innermost last, and when any
# of them last wrote a line (what the heartbeat watches)
_OPEN: list = []
_LAST_LINE = [time.monotonic()]
_LOCK = threading.Lock()
_WATCHER: list = []          # the stop event of the running heartbeat thread, if one runs


def _prune(leaving=None) -> None:
    """Drop closed, collected and ``leaving`` reporters; stop the watcher with the last one (hold ``_LOCK``)."""
    _OPEN[:] = [ref for ref in _OPEN if ref() is not None and ref() is not leaving and not ref()._closed]
    if not _OPEN and _WATCHER:
        _WATCHER.pop().set()


def _heartbeat(stop: threading.Event) -> None:
    while not stop.wait(min(_heartbeat_s() / 4, 1.0)):
        every_s = _heartbeat_s()
        with _LOCK:
            _prune()
            quiet = time.monotonic() - _LAST_LINE[0] >= every_s
            current = _OPEN[-1]() if _OPEN else None
        if quiet and current is not None:
            current._emit(still=True)


_FORWARD = threading.local()      # .send: where this thread's reporters send their lines (forwarded_to)


@contextlib.contextmanager
def forwarded_to(send):
    """Within this block, reporters that :func:`progress_bar` opens in this thread write their lines (with the
    heartbeat's) to ``send(line)`` instead of stderr, whatever stderr is (``DP_HEV_PROGRESS=off`` still silences
    them). Why: a Dask worker's stderr is not the user's; :mod:`dp_hev.runs.batch` sends the lines to the client."""
    prev = getattr(_FORWARD, "send", None)
    _FORWARD.send = send
    try:
        yield
    finally:
        _FORWARD.send = prev


def forwarding() -> bool:
    """Whether this thread's progress lines go to a :func:`forwarded_to` receiver (a worker's solve then shows its
    progress, which it would otherwise keep quiet)."""
    return getattr(_FORWARD, "send", None) is not None


class _SendStream:
    """A stream whose every line goes to ``send``."""

    def __init__(self, send):
        self._send = send

    def write(self, text: str) -> None:
        for line in text.splitlines():
            if line:
                self._send(line)

    def flush(self) -> None:
        pass


def _mode(stream) -> str:
    mode = os.environ.get("DP_HEV_PROGRESS", "").strip().lower()
    if mode in _MODES:
        return mode
    isatty = getattr(stream, "isatty", None)
    return "bar" if isatty is not None and isatty() else "lines"


def _duration(seconds: float) -> str:
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


class LineProgress:
    """tqdm's interface as plain, timestamped lines on ``stream`` (see the module docstring).

    Parameters
    ----------
    total : int or None
        Expected count (``None``: unknown, no percentage or estimate).
    desc : str
        What is counted, e.g. ``"reproduce"``.
    unit : str
        Unit of the count, e.g. ``"run"``.
    initial : int
        Count already done (a resumed pass).
    interval_s : float, optional
        Least time between two lines; default ``DP_HEV_PROGRESS_INTERVAL_S`` or 10 s.
    """

    _speaks = True       # takes part in the heartbeat

    def __init__(self, total=None, desc: str = "", unit: str = "it", initial: int = 0, interval_s: float | None = None,
                 stream=None, work_total: float | None = None):
        self.total, self.desc, self.unit, self.n = total, desc, unit, int(initial)
        self._work = _work_estimate(work_total) if work_total else None
        # a count-based estimate leaves this process's kernel compilation out too (a solve's first stage compiles
        # them on a cold cache: measured, "1/364 stage, about 59.4 min left" for a pass of 10 s); only where Numba is
        # loaded already (no reporter imports it)
        self._jit = None
        if self._work is None and "numba" in sys.modules:
            from .numba_config import jit_compile_seconds
            self._jit, self._jit0 = jit_compile_seconds, jit_compile_seconds()
        self._initial = int(initial)
        self._stream = stream if stream is not None else sys.stderr
        self._interval = _interval_s() if interval_s is None else interval_s
        self._t0 = self._last = time.monotonic()
        self._postfix = ""
        self._printed = False
        self._closed = False
        if not self._speaks:
            return
        with _LOCK:
            # (opening is no news: short-lived inner reporters that print nothing must not hold the heartbeat off)
            _OPEN.append(weakref.ref(self))
            if not _WATCHER:
                # one watcher for all open reporters; it ends with the last one
                stop = threading.Event()
                _WATCHER.append(stop)
                threading.Thread(target=_heartbeat, args=(stop,), daemon=True,
                                 name="dp-hev-progress").start()

    def _line(self, final: bool = False, still: bool = False) -> str:
        now = time.monotonic()
        elapsed = now - self._t0
        count = f"{self.n}/{self.total} {self.unit}" if self.total else f"{self.n} {self.unit}"
        parts = [count]
        if self.total:
            parts[0] += f" ({100 * self.n / self.total:.0f} %)"
        if final:
            parts.append(f"done in {_duration(elapsed)}")
        else:
            parts.append(f"{_duration(elapsed)} elapsed")
            done = self.n - self._initial
            if self._work is not None:
                left = self._work.left_s(elapsed) if self.n < (self.total or math.inf) else None
                if left is not None:
                    parts.append(f"about {_duration(left)} left")
            elif self.total and 0 < done and self.n < self.total:
                busy = elapsed - (self._jit() - self._jit0 if self._jit is not None else 0.0)
                parts.append(f"about {_duration(max(busy, 0.0) / done * (self.total - self.n))} left")
        if still:
            parts.append("still working")
        text = f"[dp-hev {time.strftime('%H:%M:%S')}] {self.desc}: " + ", ".join(parts)
        return text + (f" - {self._postfix}" if self._postfix else "")

    def _emit(self, final: bool = False, still: bool = False) -> None:
        try:
            self._stream.write(self._line(final, still) + "\n")     # one write: a heartbeat never splits a line
            self._stream.flush()
        except ValueError:          # the stream was closed under a reporter left open (an aborted command)
            return
        with _LOCK:
            self._last = _LAST_LINE[0] = time.monotonic()
        self._printed = True

    def update(self, n: int = 1, work: float | None = None, free_work: float = 0.0, one_off_s: float = 0.0) -> None:
        """Count ``n`` steps of cost ``work`` (default ``n``) done, and ``free_work`` of the estimate that cost no
        time (taken out of the total); ``one_off_s``: seconds of the elapsed time that were one-off work elsewhere
        (:meth:`WorkEstimate.add`)."""
        self.n += n
        if self._work is not None:
            self._work.drop(free_work)
            self._work.add(n if work is None else work, time.monotonic() - self._t0, one_off_s)
        finished = self.total is not None and self.n >= self.total   # close() says "done" for it
        if not finished and time.monotonic() - self._last >= self._interval:
            self._emit()

    def expect_one_off(self, seconds: float) -> None:
        """One-off work still to come, seconds (:meth:`WorkEstimate.expect_one_off`; cost-weighted reporters only)."""
        if self._work is not None:
            self._work.expect_one_off(seconds)

    def set_postfix(self, ordered_dict=None, refresh: bool = True, **kwargs) -> None:
        items = dict(ordered_dict or {}, **kwargs)
        self._postfix = ", ".join(f"{k}={v}" for k, v in items.items())

    def set_postfix_str(self, s: str = "", refresh: bool = True) -> None:
        self._postfix = str(s)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        with _LOCK:
            _prune(leaving=self)
        if self._printed or time.monotonic() - self._t0 >= self._interval:
            self._emit(final=True)


class WorkEstimate:
    """The time left from the work done rather than the count: ``elapsed / done * (total - done)`` in units of
    estimated cost (e.g. :func:`dp_hev.runs.cost.run_cost`), so a batch whose cheap runs come first does not promise
    seconds for what takes minutes.

    ``one_off_s`` (a callable: seconds so far): time spent on one-off work that the runs still to come will not repeat,
    left out of the rate (the Numba kernels' compilation on a cold cache, :func:`dp_hev.base.numba_config.
    jit_compile_seconds`: measured, a cold ``dp-hev reproduce`` said 4.6 min left at 80 s when 2.1 min were).
    One-off work done elsewhere (a worker process's compilation, which this process's clock does not see) is added
    with the work it came with (:meth:`add`'s ``one_off_s``).
    """

    def __init__(self, total: float, one_off_s=None):
        self.total, self.done = float(total), 0.0
        self._end = None           # (elapsed at the last work added, the projected end then)
        self._one_off = one_off_s
        self._one_off_start = one_off_s() if one_off_s is not None else 0.0
        self._one_off_elsewhere = 0.0
        self.expected_one_off_s = 0.0      # one-off work still to come, seconds (expect_one_off)

    def _rate(self, elapsed_s: float) -> float:
        """Seconds per unit of work done, the one-off work left out."""
        one_off = self._one_off() - self._one_off_start if self._one_off is not None else 0.0
        return max(elapsed_s - one_off - self._one_off_elsewhere, 0.0) / self.done

    def add(self, work: float, elapsed_s: float | None = None, one_off_s: float = 0.0) -> None:
        """Count ``work`` done at ``elapsed_s`` (the estimate is projected from then on, see :meth:`left_s`), of which
        ``one_off_s`` seconds of this process's elapsed time were one-off work done elsewhere (e.g. a worker's share of
        the kernels' compilation: its compile seconds over the number of workers running beside it)."""
        self.done += float(work)
        self._one_off_elsewhere += max(float(one_off_s), 0.0)
        if elapsed_s is not None and 0.0 < self.done < self.total:
            self._end = elapsed_s + self._rate(elapsed_s) * (self.total - self.done)

    def expect_one_off(self, seconds: float) -> None:
        """One-off work still to come, in seconds, added to the time left (replaces what was expected before): e.g.
        the kernels a later ratio mode compiles on a cold cache, which the rate so far cannot foresee."""
        self.expected_one_off_s = max(float(seconds), 0.0)

    def drop(self, work: float) -> None:
        """Take ``work`` out of the total: steps that turned out to cost no time (a run reused from its store)."""
        self.total -= float(work)

    def left_s(self, elapsed_s: float) -> float | None:
        """Seconds left, or None before any work is done, once the estimated total is reached, or once the end
        projected at the last work added has passed.

        Between two additions the projected end stands and the time left counts down to it (re-dividing the elapsed
        time by work that has not grown would make the estimate grow while a long run works).
        """
        if not 0.0 < self.done < self.total:
            return None
        if self._end is None:
            return self._rate(elapsed_s) * (self.total - self.done) + self.expected_one_off_s
        left = self._end - elapsed_s + self.expected_one_off_s
        return left if left > 0.0 else None


def _work_estimate(total: float) -> WorkEstimate:
    """A batch's estimate: the kernels' compilation in this process is one-off work (cost-weighted bars only: they
    are a batch's, whose runs load Numba anyway)."""
    from .numba_config import jit_compile_seconds
    return WorkEstimate(total, one_off_s=jit_compile_seconds)


def _tqdm_by_work(tqdm_cls):
    """A tqdm bar whose time left comes from a :class:`WorkEstimate` (shown before the postfix) instead of tqdm's
    count-based one."""

    class WorkBar(tqdm_cls):
        def __init__(self, *args, work_total: float, **kwargs):
            self._work, self._user_postfix, self._eta = _work_estimate(work_total), "", ""
            kwargs["bar_format"] = "{l_bar}{bar}| {n_fmt}/{total_fmt} [{elapsed}{postfix}]"
            super().__init__(*args, **kwargs)

        def update(self, n=1, work=None, free_work=0.0, one_off_s=0.0):
            self._work.drop(free_work)
            elapsed = self.format_dict["elapsed"]
            self._work.add(n if work is None else work, elapsed, one_off_s)
            left = self._work.left_s(elapsed)
            self._eta = f"about {_duration(left)} left" if left is not None else ""
            self.set_postfix_str(self._user_postfix, refresh=False)
            return super().update(n)

        def expect_one_off(self, seconds):
            self._work.expect_one_off(seconds)

        def set_postfix_str(self, s="", refresh=True):
            self._user_postfix = str(s)
            super().set_postfix_str(" - ".join(p for p in (self._eta, self._user_postfix) if p), refresh=refresh)

    return WorkBar


class _Silent(LineProgress):
    """Counts, prints nothing (``DP_HEV_PROGRESS=off``)."""

    _speaks = False

    def _emit(self, final: bool = False, still: bool = False) -> None:
        self._last = time.monotonic()


def progress_bar(total=None, desc: str = "", unit: str = "it", initial: int = 0, leave: bool = True,
                 work_total: float | None = None):
    """A progress reporter for ``total`` steps of ``unit``: tqdm on a terminal, :class:`LineProgress` otherwise.

    Parameters
    ----------
    total : int or None
        Expected number of steps.
    desc, unit : str
        Label and unit shown with the count.
    initial : int
        Steps already done.
    leave : bool
        On a terminal, keep the finished bar on screen.
    work_total : float, optional
        The steps' estimated cost in all (any unit): ``update(n, work=w)`` then adds each step's cost, and the time
        left is estimated from the cost done (:class:`WorkEstimate`) instead of the count.
    """
    mode = _mode(sys.stderr)
    send = getattr(_FORWARD, "send", None)
    if send is not None and mode != "off":
        return LineProgress(total=total, desc=desc, unit=unit, initial=initial, work_total=work_total,
                            stream=_SendStream(send))
    if mode == "bar":
        from tqdm.auto import tqdm
        if work_total:
            return _tqdm_by_work(tqdm)(total=total, desc=desc, unit=unit, initial=initial, leave=leave,
                                       file=sys.stderr, work_total=work_total)
        return tqdm(total=total, desc=desc, unit=unit, initial=initial, leave=leave, file=sys.stderr)
    cls = LineProgress if mode == "lines" else _Silent
    return cls(total=total, desc=desc, unit=unit, initial=initial, work_total=work_total)
