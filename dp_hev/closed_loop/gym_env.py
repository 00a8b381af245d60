"""A Gymnasium environment of a suite case: ``dp_hev/SeriesHEV-v0`` (registered by :mod:`dp_hev.gym`).

One episode is one mission, one step one stage (:mod:`dp_hev.simulate.stepper`, the exact model).

* **Action** (``Box(-1, 1)``, float32): ``[battery current]`` mapped linearly onto the C-rate range
  ``[-charge max, discharge max]``; with ``control_speed`` (routes) a second entry, the next speed mapped
  onto ``[v_min, the stage's limit]``; with ``control_ratio`` (CVT) a last entry, the ratio onto its range.
  What the agent does not control follows the reference (the DP baseline's speed) or the least-demand ratio.
  Infeasible actions are projected onto the feasible set and counted in ``info["projections"]``.
* **Observation** (``Box``, float32): stage fraction, speed / v_ref_max, SoC, time used / T, time left / T,
  ratio / ratio_max, then per preview stage (``preview_stages``, zero-padded near the end): speed limit /
  v_ref_max (capped at 2), curvature / 0.1, sin(grade), reference speed / v_ref_max, stop flag. The bounds come
  from the case's physics (:meth:`SeriesHevEnv.observation_bounds`): the speed up to the highest limit (a cycle:
  its top speed), the SoC window, the time up to driving the whole route at ``v_min`` plus its dwells, the ratio
  range, the route's largest curvature and its grades.
* **Reward**: ``-fuel`` in grams per stage; at the end additionally ``-soc_penalty_g`` per unit of SoC
  deviation from SoC(0) (default: the fuel-equivalent of the battery's energy at the DP's terminal slope,
  5 kg per unit SoC) and ``-time_penalty_g_per_s`` per second off the trip time (default 1 g/s; routes
  with speed control only). With ``soc_penalty_at="stages"`` the SoC term is paid stage by stage instead, as the
  change of the potential ``-soc_penalty_g |SoC - SoC(0)|`` over the stage: the same return for every episode
  (the sum telescopes), but each stage's reward says what its charge did (credit a learner can assign; reward
  shaping by a potential keeps the optimal policy, Ng, Harada & Russell 1999).
* ``terminated`` at the mission's end; never ``truncated``. The last step's ``info`` holds the case, the final SoC,
  the trip time and the baseline's fuel (``baseline_fuel_g``, g) to measure the episode against.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..simulate.protocol import Action
from .policy import N_PREVIEW, N_STATE, normalised_to_si, scaled_observation
from .baselines import RECORD_GRID
from ..errors import InputError
from .suite import SUITES, baseline_of_record, make_stepper, suite_cases

__all__ = ["SeriesHevEnv"]


class SeriesHevEnv(gym.Env):
    """The series-HEV energy-management environment (module docstring).

    Parameters
    ----------
    case : str or None
        A case of ``suite`` (``dp-hev suite list``), e.g. ``"rural-ft"``; None: every case of the suite, one drawn
        per episode (:meth:`reset`), the spaces covering them all (every case is built once, at construction).
    grid : str
        ``"record"`` (default): the case's shipped baseline of record gives the reference and its grid the stages
        (:mod:`dp_hev.closed_loop.baselines`); or a grid name or path, whose DP (solved once, cached) does.
    control_speed, control_ratio : bool
        Whether the agent also sets the next speed (routes) and the CVT ratio.
    preview_stages : int
    soc_penalty_g, time_penalty_g_per_s : float
    soc_penalty_at : {"end", "stages"}
        Where the SoC penalty is paid (module docstring): at the end, or spread over the stages (the same return).
    suite : str
        The suite the case is taken from (default ``"standard"``; ``"city-train"`` for the training split of the
        route distribution), or a path to a suite file.
    """

    metadata = {"render_modes": []}

    def __init__(self, case: str | None = "straight-ft", grid: str = RECORD_GRID, control_speed: bool = False,
                 control_ratio: bool = False, preview_stages: int = 10, soc_penalty_g: float = 5000.0,
                 time_penalty_g_per_s: float = 1.0, cache: str | None = None, suite: str = "standard",
                 soc_penalty_at: str = "end"):
        if soc_penalty_at not in ("end", "stages"):
            raise ValueError(f"soc_penalty_at {soc_penalty_at!r}: allowed 'end' or 'stages'")
        self.soc_penalty_at = soc_penalty_at
        try:
            cases = {c.name: c for c in suite_cases(suite)}
        except InputError:
            raise ValueError(f"suite {suite!r}: allowed {', '.join(SUITES)} or a path to a suite .toml") from None
        if case is not None and case not in cases:
            raise ValueError(f"case {case!r}: allowed the cases of suite {suite!r}: {', '.join(cases)}")
        chosen = list(cases.values()) if case is None else [cases[case]]
        cycles = [c.name for c in chosen if c.kind != "route"]
        if control_speed and cycles:
            raise ValueError(f"case {cycles[0]!r} is a drive cycle: the speed is prescribed (control_speed=False)")
        self.control_speed = control_speed
        # the ratio entry is there when a case has a CVT; an FT case ignores it
        self.control_ratio = control_ratio and any(c.transmission == "cvt" for c in chosen)
        self.H = preview_stages
        self.soc_penalty_g, self.time_penalty_g_per_s = soc_penalty_g, time_penalty_g_per_s
        # every case built once (its baseline, its stepper); the spaces cover them all
        self._worlds = []
        for c in chosen:
            base = baseline_of_record(c, grid, cache)
            st = make_stepper(c, base.grid, base, preview_stages)
            self._worlds.append((c, base, st, float(np.max(st.mission(c.name).reference_speed_m_per_s))))
        bounds = [self._use(w).observation_bounds() for w in range(len(self._worlds))]
        low, high = np.min([b[0] for b in bounds], axis=0), np.max([b[1] for b in bounds], axis=0)
        self._use(0)
        n_act = 1 + int(self.control_speed) + int(self.control_ratio)
        self.action_space = spaces.Box(-1.0, 1.0, (n_act,), np.float32)
        n_obs = N_STATE + N_PREVIEW * self.H
        self.observation_space = spaces.Box(low.astype(np.float32), high.astype(np.float32), (n_obs,), np.float32)

    @property
    def cases(self) -> list[str]:
        """The cases an episode is drawn from (one, unless the environment samples a suite's cases)."""
        return [w[0].name for w in self._worlds]

    def _use(self, i: int) -> "SeriesHevEnv":
        self.case, self.baseline, self.stepper, self.v_scale = self._worlds[i]
        return self

    def observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """``(low, high)`` of every observation entry (the module docstring's layout), from the current case's
        physics (the observation space is their union over the cases drawn from)."""
        st = self.stepper
        T = st.trip_time_s
        vref_max = float(np.max(st.mission(self.case.name).reference_speed_m_per_s)) / self.v_scale
        if self.case.kind == "route":
            d = st.disc
            v_top = float(np.max(d.speed_limit_m_per_s)) / self.v_scale
            curv = float(np.max(np.abs(d.curvature_per_m))) / 0.1
            g_lo, g_hi = float(np.min(d.sin_grade)), float(np.max(d.sin_grade))
            # the slowest an episode can be: every stage at v_min (the stepper's floor), every stop's dwell
            t_max = st.length_m / st.v_min + float(np.sum(st.dwell))
        else:
            v_top, curv, t_max = vref_max, 0.0, T          # a cycle's speed and time are prescribed
            g_lo, g_hi = float(np.min(st.d.sin_grade)), float(np.max(st.d.sin_grade))
        r_lo, r_hi = st.ratio_range
        head_lo = [0.0, 0.0, st.soc_min, 0.0, 1.0 - t_max / T, r_lo / max(r_hi, 1e-9)]
        head_hi = [1.0, v_top, st.soc_max, t_max / T, 1.0, 1.0]
        # per preview row; zero padding near the end, so each range holds 0
        prev_lo = [0.0, -curv, min(g_lo, 0.0), 0.0, 0.0]
        prev_hi = [2.0 if self.case.kind == "cycle" else min(v_top, 2.0), curv, max(g_hi, 0.0), vref_max, 1.0]
        low = np.concatenate([head_lo, np.repeat(prev_lo, self.H)])
        high = np.concatenate([head_hi, np.repeat(prev_hi, self.H)])
        # an entry constant in this case (the FT's ratio, a straight road's curvature and grade) still needs an
        # interval (Box warns on low == high): one unit above its value
        high[high <= low] = low[high <= low] + 1.0
        return low, high

    # the mapping between the agent's normalised numbers and SI actions: dp_hev.closed_loop.policy's, which the
    # scored controller of a trained policy uses too
    def action_to_si(self, a) -> Action:
        st = self.stepper
        limit = float(st.disc.speed_limit_m_per_s[st.k]) if self.control_speed else None
        return normalised_to_si(a, st.c, self.control_speed, self.control_ratio, self.case.transmission,
                                st.ratio_range, getattr(st, "v_min", None), limit)

    def si_to_action(self, act: Action) -> np.ndarray:
        """The normalised action that :meth:`action_to_si` maps to ``act`` (e.g. to replay the DP's actions)."""
        c = self.stepper.c
        out = [2 * (act.battery_current_A - c.ib_min_A) / (c.ib_max_A - c.ib_min_A) - 1]
        if self.control_speed:
            st = self.stepper
            vmax = float(st.disc.speed_limit_m_per_s[st.k])
            out.append(2 * (act.next_speed_m_per_s - st.v_min) / max(vmax - st.v_min, 1e-12) - 1)
        if self.control_ratio:
            lo, hi = self.stepper.ratio_range
            out.append(2 * (act.ratio - lo) / (hi - lo) - 1 if self.case.transmission == "cvt" else 0.0)
        return np.clip(np.array(out, np.float32), -1, 1)

    def _obs(self) -> np.ndarray:
        # within the bounds by construction; the clip only absorbs rounding at their edges
        return np.clip(self._raw_obs(), self.observation_space.low, self.observation_space.high).astype(np.float32)

    def _raw_obs(self) -> np.ndarray:
        st = self.stepper
        return scaled_observation(st.observation(), self.v_scale, st.ratio_range[1], st.trip_time_s, self.H)

    def reset(self, *, seed=None, options=None):
        """A new episode; with several cases (``case=None``), of a case drawn with the environment's generator
        (``seed`` makes the draw reproducible), or the one named by ``options={"case": NAME}``."""
        super().reset(seed=seed)
        if options and options.get("case") is not None:
            names = self.cases
            if options["case"] not in names:
                raise ValueError(f"options case {options['case']!r}: allowed {', '.join(names)}")
            self._use(names.index(options["case"]))
        elif len(self._worlds) > 1:
            self._use(int(self.np_random.integers(len(self._worlds))))
        self.stepper.reset()
        return self._obs(), {"stage": 0, "case": self.case.name}

    def step(self, action):
        st = self.stepper
        soc_before = st.soc_now
        fuel_kg = st.step(self.action_to_si(action))
        reward = -fuel_kg * 1e3
        terminated = st.done
        info = {"stage": st.k, "fuel_g": fuel_kg * 1e3, "projections": st.projections.total}
        soc0 = float(st.soc[0])
        if self.soc_penalty_at == "stages":
            reward -= self.soc_penalty_g * (abs(st.soc_now - soc0) - abs(soc_before - soc0))
        if terminated:
            soc_dev = float(st.soc[-1] - soc0)
            if self.soc_penalty_at == "end":
                reward -= self.soc_penalty_g * abs(soc_dev)
            if self.control_speed:
                reward -= self.time_penalty_g_per_s * abs(st.time - st.trip_time_s)
            info.update(soc_final=float(st.soc[-1]), trip_time_s=float(getattr(st, "time", st.trip_time_s)),
                        case=self.case.name, baseline_fuel_g=float(self.baseline.summary["fuel_g"]))
        # at the end too: the final state (stage fraction 1, the preview empty), inside the observation space
        obs = self._obs()
        return obs, float(reward), terminated, False, info
