"""Numba compilation settings shared by every kernel.

``fastmath`` is given as an explicit flag set without ``nnan``/``ninf``: the DP encodes infeasible
states and controls as ``inf``, and flags that assume finite values would silently break that logic.
"""

from __future__ import annotations

__all__ = ["FASTMATH", "JIT", "POWER_TOL_W"]

#: Reassociation and FMA contraction only; no assumptions about NaN or infinity.
FASTMATH = {"nsz", "arcp", "contract", "reassoc"}

#: Options for scalar building blocks: exact IEEE semantics, cached on disk.
JIT = dict(cache=True, nogil=True)

#: Tolerance (W) when comparing a battery power with the DC-link power it must not exceed: the
#: pure-electric current is computed from that power, and rounding must not make it infeasible.
POWER_TOL_W = 1e-6
