"""The DP solver's entry point: :func:`solve` hands a plain grid to :mod:`.plain`, a banded one to :mod:`.refinement`.

One module per idea: the settings and result (:mod:`.settings`), one level's multiplier search (:mod:`.level`),
plain grids (:mod:`.plain`), banded refinement (:mod:`.refinement`), solve-to-tolerance (:mod:`.tolerance`),
the infeasibility diagnosis (:mod:`.diagnosis`), rollout paths (:mod:`.paths`). This module re-exports their
public names (the import paths of 0.2/0.3).

Constraint handling (docs/model.md §3):

* **Trip time** — the stage cost is ``fuel + mu * dt``; ``mu`` (kg/s) is searched (bracketing, then
  Illinois false position) until the rolled-out trip time is within ``time_tolerance`` (relative) of
  ``T = L / v_ave``. Each iterate is a full backward pass and rollout.
* **Final SoC** — terminal cost ``penalty * max(0, SoC(0) - SoC)``: piecewise linear with its kink on
  the SoC(0) node, so the linear interpolation of the value function represents it *exactly* (there
  is no infinite wall whose interpolation leaks into feasible states, the artefact DPM's boundary-line
  method exists to fix). The slope (default 5 kg per unit SoC) is ~10x the fuel value of charge, so
  the optimum ends at SoC(0); the rollout, with continuous SoC and a fine current grid, lands on it.
  ``|SoC(T) - SoC(0)| <= soc_tolerance`` is then checked, not assumed.
* **End speeds** — the rollout starts at ``v_min`` and the terminal value admits only ``v_min``.
"""

from __future__ import annotations

from .diagnosis import diagnose_infeasibility, grade_cause
from .grid import Grid
from .level import memory_estimate_bytes
from ..mission.scenario import Scenario
from .paths import rollout_path_arrays, trajectory_from_path
from .plain import solve_plain
from .refinement import solve_banded
from .settings import Solution, SolverSettings
from .tolerance import ToleranceNotReached, solve_to_tolerance

__all__ = ["SolverSettings", "Solution", "solve", "solve_to_tolerance", "ToleranceNotReached", "rollout_path_arrays",
           "trajectory_from_path", "diagnose_infeasibility", "grade_cause", "memory_estimate_bytes"]


def solve(scenario: Scenario, grid: Grid, settings: SolverSettings = SolverSettings(),
          progress: bool = False, checkpoint=None) -> Solution:
    """Solve the mission by DP: search ``mu`` until the trip time is met, return the optimal trajectory
    with its discretisation-error estimate.

    A banded grid (``grid.band_levels > 0``, the shipped default) is solved by multi-level refinement
    (:func:`dp_hev.dp.refinement.solve_banded`: a global pass on a coarse lattice, then finer passes inside
    bands around the optimum, widened where they bind); its last two levels give the error estimate, and
    ``checkpoint`` is not used. On a plain grid:

    With ``settings.error_estimate`` (the default) the mission is first solved on the grid with every step
    doubled (measured: 8-40 % of the fine solve's time, ``dp-hev bench``); its multiplier starts the fine
    search, and the two fuels give ``fuel_error_estimate_g`` (:mod:`dp_hev.dp.error_estimate`). When that coarse level
    cannot be solved (a grid too coarse for the mission) the fine solve goes on and the summary says why
    there is no estimate (``error_estimate_note``).

    The rolled-out trip time ``T(mu)`` is non-increasing. With the rollout's continuous speed it
    moves in small steps; where one step jumps across the tolerance band (a coarse grid, or engine start/stop
    switching between two engine patterns), the faster side is returned: it arrives early, so its fuel bounds the
    target's optimum from above, and ``summary["trip_time_jump_s"]`` names both neighbouring trip times.

    Parameters
    ----------
    scenario, grid, settings
    progress : bool
        Report progress (stages and multiplier iterations) on stderr: a bar on a terminal, plain
        timestamped lines otherwise (:func:`dp_hev.base.progress.progress_bar`).
    checkpoint : dp_hev.dp.checkpoint.Checkpoint, optional
        Record progress there after every stage; if it holds the progress of an interrupted solve of the
        same problem, replay and resume it (bit-identical to an uninterrupted solve).

    Raises
    ------
    InfeasibleMissionError
        With the first distance where no feasible transition remains and why, or the fastest feasible
        trip time when the average speed cannot be reached.
    """
    if grid.band_levels > 0:
        # multi-level refinement: its levels give the error estimate; a checkpoint covers plain-DP grids only
        return solve_banded(scenario, grid, settings, progress)
    return solve_plain(scenario, grid, settings, progress, checkpoint)
