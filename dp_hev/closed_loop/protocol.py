"""The controller protocol's 0.3 import path: it lives in :mod:`dp_hev.simulate.protocol` (the step interface
the stepper drives); this module keeps ``from dp_hev.closed_loop.protocol import ...`` working."""

from ..simulate.protocol import (Action, Controller, ControllerBase, Mission, Observation, Preview, Projections,
                                 as_action)

__all__ = ["Action", "Observation", "Preview", "Mission", "Controller", "ControllerBase", "Projections",
           "as_action"]
