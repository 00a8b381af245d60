"""Numba compilation settings shared by every kernel.

``fastmath`` is given as an explicit flag set without ``nnan``/``ninf``: the DP encodes infeasible
states and controls as ``inf``, and flags that assume finite values would silently break that logic.
"""

from __future__ import annotations

__all__ = ["FASTMATH", "JIT", "POWER_TOL_W", "jit_compile_seconds"]

#: Reassociation and FMA contraction only; no assumptions about NaN or infinity.
FASTMATH = {"nsz", "arcp", "contract", "reassoc"}

#: Options for scalar building blocks: exact IEEE semantics, cached on disk. The ones called in the innermost loops
#: (the motor's d-q chain under :func:`dp_hev.model.powertrain.dc_power_interval`, the rollout's helpers) add
#: ``inline="always"``: as real calls, each passing the constants (which hold an array), they cost ~67 ns per ratio of
#: the free-ratio search; inlined, its stage table is 4.4x faster (measured, 2-core dev VM; the same values bit for
#: bit). Inlined code takes its caller's flags, so no ``fastmath`` kernel calls such a block directly (tests/dp/test_inlining.py).
JIT = dict(cache=True, nogil=True)

#: Tolerance (W) when comparing a battery power with the DC-link power it must not exceed: the
#: pure-electric current is computed from that power, and rounding must not make it infeasible.
POWER_TOL_W = 1e-6


_jit = {"seconds": 0.0, "depth": 0, "start": 0.0, "listening": False}


def jit_compile_seconds() -> float:
    """Seconds this process has spent compiling (or loading from the cache) Numba kernels since the first call.

    Why: a batch's first runs also compile the kernels (about a minute on a cold cache, 2-core dev VM), a one-off
    that an estimate of the time left must not extrapolate to the runs still to come (:class:`dp_hev.base.progress.
    WorkEstimate`). Counted by a listener on Numba's ``numba:compile`` events, outermost compilations only (a kernel's
    compilation compiles the functions it calls inside it).
    """
    if not _jit["listening"]:
        import time

        from numba.core import event

        class _Listener(event.Listener):
            def on_start(self, ev):
                if _jit["depth"] == 0:
                    _jit["start"] = time.perf_counter()
                _jit["depth"] += 1

            def on_end(self, ev):
                _jit["depth"] -= 1
                if _jit["depth"] == 0:
                    _jit["seconds"] += time.perf_counter() - _jit["start"]

        event.register("numba:compile", _Listener())
        _jit["listening"] = True
    return _jit["seconds"]
