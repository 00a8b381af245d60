"""Evaluate any controller's trajectory against the exact model: ``dp_hev.evaluate``.

A controller (ECMS, MPC, rules, another optimiser) gives a speed profile and its power split; dp_hev
re-simulates it through the same exact model the DP uses (:mod:`dp_hev.simulate.resimulate`), on the DP's
distance stages, and returns a trajectory Dataset like the DP's, a summary, and every constraint
violation with where and by how much.

Accepted input (an ``xarray.Dataset`` or a mapping of arrays):

* the speed profile: ``speed`` (m/s) on ``distance`` (m), or on ``time`` (s) — then the distance is
  its integral;
* the split, one of: ``battery_current`` (A, discharge > 0), ``battery_power`` (W, at the DC link),
  ``generator_power`` (W), or ``soc``;
  per stage (length K, on the stages of ``grid``) or as samples on the same axis as ``speed``;
* for a CVT, ``ratio`` (per stage or sampled); an FT uses the parameter file's ratio.

Fuel corrected for the final SoC deviation: the battery's chemical energy ``dE = Voc Qmax (SoC(T) -
SoC(0))`` is valued at the generator path it displaces or needs — a surplus is credited
``dE eta_dc / (eta_r QHV alpha_f)`` (it would later reach the DC link through the DC/DC instead of the
rectifier), a deficit costs ``|dE| / (eta_dc eta_r QHV alpha_f)`` (the generator must recharge it through
the DC/DC). Battery resistance losses of that future use are neglected.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import xarray as xr

from ..dp.discretisation import discretise
from ..errors import InputError
from ..dp.grid import Grid, load_grid
from ..model.powertrain import battery_current, dcdc_low_side_power
from ..simulate.resimulate import largest_violation, resimulate
from ..mission.scenario import Scenario
from ..simulate.stage_demand import stage_demand

__all__ = ["Evaluation", "evaluate", "soc_corrected_fuel_g", "soc_corrected_fuel_with"]


@dataclass
class Evaluation:
    """Result of :func:`evaluate`: ``trajectory`` (Dataset), ``summary`` (dict), ``violations`` (dict)."""
    trajectory: xr.Dataset
    summary: dict
    violations: dict

    @property
    def feasible(self) -> bool:
        return all(v["ok"] for v in self.violations.values())


def _currents_of_link_powers(pb: np.ndarray, dt: np.ndarray, soc0: float, c) -> np.ndarray:
    """The battery current of each stage that delivers DC-link power ``pb`` (K,), stage after stage from SoC ``soc0``
    (the battery at each stage's start SoC; NaN beyond what it can deliver, and from there on)."""
    ib = np.full(pb.size, np.nan)
    soc = soc0
    for k, x in enumerate(pb):
        ib[k] = battery_current(dcdc_low_side_power(float(x), c), soc, c)
        if not np.isfinite(ib[k]):
            break
        soc -= ib[k] * dt[k] / c.capacity_C
    return ib


def soc_corrected_fuel_g(scenario: Scenario, fuel_g: float, soc_initial: float, soc_final: float) -> float:
    """Fuel corrected for the final SoC deviation (the equivalence of the module docstring), g."""
    return soc_corrected_fuel_with(scenario.parameters, fuel_g, soc_initial, soc_final)


def soc_corrected_fuel_with(p, fuel_g: float, soc_initial: float, soc_final: float) -> float:
    """:func:`soc_corrected_fuel_g` with a parameter set instead of a scenario (drive cycles), g."""
    de = p.battery.stored_energy_J(soc_initial, soc_final)      # Voc Qmax dSoC; with a table its integral
    k = p.primary_source.rectifier_efficiency * p.primary_source.fuel_heating_value_J_per_kg * \
        p.primary_source.conversion_coefficient
    eta_dc = p.dcdc.efficiency
    return fuel_g - (de * eta_dc / k if de > 0 else de / (eta_dc * k)) * 1e3


def _axis(traj) -> tuple[str, np.ndarray]:
    for name in ("distance", "time"):
        if name in traj:
            return name, np.asarray(traj[name], float)
    raise InputError("trajectory: needs 'speed' on a 'distance' (m) or 'time' (s) axis")


def _per_stage(traj, name, axis_m, K, mid_m):
    """A stage quantity: given per stage (length K) as is, else interpolated at the stage midpoints."""
    x = np.asarray(traj[name], float).reshape(-1)
    if x.size == K:
        return x
    if x.size == axis_m.size:
        return np.interp(mid_m, axis_m, x)
    raise InputError(f"trajectory: {name!r} has {x.size} values; expected {K} (one per stage) or one per sample "
                     f"({axis_m.size})")


def evaluate(scenario: Scenario, trajectory, grid: Grid | str = "default") -> Evaluation:
    """Re-simulate a controller's trajectory through the exact model on ``grid``'s stages.

    Parameters
    ----------
    scenario : Scenario
    trajectory : xarray.Dataset or mapping
        See the module docstring for the accepted variables.
    grid : Grid or grid name
        Only its stage layout is used (the stages the trajectory is evaluated on: graded on the shipped grids).

    Returns
    -------
    Evaluation
        ``summary`` has the DP's keys plus ``fuel_soc_corrected_g``, ``feasible`` and ``max_violation``.

    Raises
    ------
    InputError
        Missing or inconsistent variables, or a speed profile that does not cover the route.
    """
    grid = load_grid(grid) if isinstance(grid, str) else grid
    if "speed" not in trajectory:
        raise InputError("trajectory: needs a 'speed' variable (m/s)")
    axis, x = _axis(trajectory)
    v_samples = np.asarray(trajectory["speed"], float).reshape(-1)
    if v_samples.size != x.size or x.size < 2 or np.any(np.diff(x) <= 0):
        raise InputError(f"trajectory: 'speed' ({v_samples.size} values) must be sampled on a strictly increasing "
                         f"'{axis}' axis of the same length ({x.size})")
    if axis == "time":
        s = np.concatenate([[0.0], np.cumsum(0.5 * (v_samples[1:] + v_samples[:-1]) * np.diff(x))])
    else:
        s = x
    mode = "fixed" if scenario.transmission == "ft" else "free"
    disc = discretise(scenario, grid, mode)
    L = scenario.length_m
    slack = max(0.01 * L, float(disc.stage_length_m.max()))
    if abs(s[-1] - s[0] - L) > slack:
        raise InputError(f"trajectory: covers {s[-1] - s[0]:.1f} m of the {L:.1f} m route; allowed within "
                         f"{slack:.1f} m")
    s = (s - s[0]) * (L / (s[-1] - s[0]))
    edges, K = disc.edges_m, disc.n_stages
    mid = 0.5 * (edges[:-1] + edges[1:])
    v = np.interp(edges, s, v_samples)
    c = disc.constants
    if scenario.transmission == "ft":
        ratio = np.full(K, scenario.parameters.transmission.ft_ratio)
    elif "ratio" in trajectory:
        ratio = _per_stage(trajectory, "ratio", s, K, mid)
    else:
        raise InputError("trajectory: a CVT trajectory needs a 'ratio' variable")
    dt = 2 * disc.stage_length_m / (v[:-1] + v[1:])
    if "battery_current" in trajectory:
        ib = _per_stage(trajectory, "battery_current", s, K, mid)
    elif "battery_power" in trajectory:
        pb = _per_stage(trajectory, "battery_power", s, K, mid)
        ib = _currents_of_link_powers(pb, dt, scenario.parameters.mission.soc_initial, c)
        if not np.all(np.isfinite(ib)):
            bad = float(mid[np.flatnonzero(~np.isfinite(ib))[0]])
            raise InputError(f"trajectory: battery_power at {bad:.0f} m exceeds what the battery can deliver "
                             f"(Voc^2 / 4 Rb through the DC/DC)")
    elif "soc" in trajectory:
        soc = np.asarray(trajectory["soc"], float).reshape(-1)
        soc_e = soc if soc.size == K + 1 else np.interp(edges, s, soc)
        ib = -np.diff(soc_e) * c.capacity_C / dt
    elif "generator_power" in trajectory:
        pg = _per_stage(trajectory, "generator_power", s, K, mid)
        p_lo = stage_demand(disc, v, ratio).p_lo
        ib = _currents_of_link_powers(p_lo - c.eta_r * pg, dt, scenario.parameters.mission.soc_initial, c)
        if not np.all(np.isfinite(ib)):
            bad = float(mid[np.flatnonzero(~np.isfinite(ib))[0]])
            raise InputError(f"trajectory: at {bad:.0f} m the generator power leaves a battery power the battery "
                             f"cannot deliver (or the motor cannot meet the demand); give battery_current instead")
    else:
        raise InputError("trajectory: needs the split as 'battery_current', 'battery_power', 'generator_power' or 'soc'")
    engine_on = None
    if "engine_on" in trajectory:       # start/stop: 1 where the engine runs (default: it always runs)
        engine_on = (_per_stage(trajectory, "engine_on", s, K, mid) >= 0.5).astype(float)
    traj, summary, viol = resimulate(scenario, disc, v, ratio, ib, attrs={"title": "evaluated trajectory"},
                                     engine_on=engine_on)
    summary = dict(summary)
    summary["fuel_soc_corrected_g"] = soc_corrected_fuel_g(scenario, summary["fuel_g"], summary["soc_initial"],
                                                           summary["soc_final"])
    summary["feasible"] = all(x["ok"] for x in viol.values())
    summary["max_violation"] = largest_violation(viol)
    return Evaluation(traj, summary, viol)
