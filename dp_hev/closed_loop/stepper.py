"""The stepper's 0.3 import path: it lives in :mod:`dp_hev.simulate.stepper`; this module keeps
``from dp_hev.closed_loop.stepper import ...`` working."""

from ..simulate.stepper import (SPEED_SEARCH_STEP_M_PER_S, CycleStepper, RouteStepper, StageDemandPoint,
                                StageModel)

__all__ = ["StageDemandPoint", "StageModel", "RouteStepper", "CycleStepper", "SPEED_SEARCH_STEP_M_PER_S"]
