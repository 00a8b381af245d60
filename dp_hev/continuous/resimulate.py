"""The re-simulation's 0.3 import path: it lives in :mod:`dp_hev.simulate.resimulate` (no CasADi in it); this
module keeps ``from dp_hev.continuous.resimulate import ...`` working."""

from ..simulate.resimulate import TOLERANCES, largest_violation, resimulate

__all__ = ["resimulate", "largest_violation", "TOLERANCES"]
