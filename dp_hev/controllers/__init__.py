"""Reference controllers — examples of "other solvers" to validate against the DP baseline.

Each works on a prescribed speed profile (the distance-domain stages of a scenario and grid) and
returns the per-stage battery current (and CVT ratio) that :func:`dp_hev.evaluate` re-simulates:

* :mod:`.ecms` — ECMS with a constant equivalence factor, tuned by bisection to be charge-sustaining;
* :mod:`.thermostat` — a rule-based SoC thermostat;
* :mod:`.cvt_rule` — a heuristic CVT ratio rule fitted to a DP optimum (motor speed-torque lines for
  motoring and generating, the paper's future-work idea).

and, as closed-loop controllers (:mod:`dp_hev.closed_loop` protocol, scored by ``dp-hev score``):
:class:`AdaptiveEcms` (SoC feedback on the equivalence factor), :class:`MistunedEcms` (a bad example),
:class:`SocThermostat`, :class:`CvtRuleEcms` (the fitted ratio rule + adaptive ECMS), :class:`DpMpc` (receding
horizon, DP over SoC on a finite preview) and :class:`Replay` (replays a recorded trajectory).

May use ``validate`` and every room below it.
"""

from .adaptive_ecms import AdaptiveEcms, MistunedEcms
from .cvt_rule import RURAL_FIT, CvtRatioRule, CvtRuleEcms, fit_cvt_rule
from .ecms import ecms, ecms_currents
from .mpc import DpMpc
from .replay import Replay
from ..simulate.stage_demand import StageDemand, stage_demand
from .thermostat import SocThermostat, thermostat

__all__ = ["StageDemand", "stage_demand", "ecms", "ecms_currents", "thermostat", "CvtRatioRule", "fit_cvt_rule",
           "AdaptiveEcms", "MistunedEcms", "SocThermostat", "CvtRuleEcms", "RURAL_FIT", "DpMpc", "Replay"]
