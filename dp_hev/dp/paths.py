"""From value functions to a trajectory: the raw forward rollout of a solve and its Dataset."""

from __future__ import annotations

import numpy as np
import xarray as xr

from .discretisation import Discretisation
from ..mission.scenario import Scenario
from ..model.powertrain import split_fuel
from .rollout_kernels import rollout_path
from .trajectory import build_trajectory

__all__ = ["rollout_path_arrays", "trajectory_from_path", "path_fuel_kg"]


def _empty_path(K):
    return {"v": np.zeros(K + 1), "ir": np.zeros(K + 1, np.int64), "soc": np.zeros(K + 1), "e": np.zeros(K + 1, np.int64),
            **{n: np.full(K, np.nan) for n in ("ib", "ratio_op", "p_lo", "p_hi", "dt", "pw")}}


def rollout_path_arrays(disc: Discretisation, values: np.ndarray, stage_mu: np.ndarray, k_start: int = 0,
                        prefix: dict | None = None) -> tuple[dict, int]:
    """Raw rollout: node indices, SoC and controls. Returns ``(path, stages_done)``.

    With ``prefix`` (a path) and ``k_start > 0`` the stages before ``k_start`` are copied from
    ``prefix`` and the rollout continues from its state at ``k_start``.
    """
    K = disc.n_stages
    path = _empty_path(K)
    if prefix is not None and k_start > 0:
        for name, arr in path.items():
            n = k_start + 1 if arr.size == K + 1 else k_start
            arr[:n] = prefix[name][:n]
    else:
        k_start = 0
        path["soc"][0] = disc.socs[disc.soc_index0]
        path["v"][0] = disc.speeds_m_per_s[0]
    done = rollout_path(values, np.asarray(stage_mu, float), k_start, disc.mode_code, disc.speeds_m_per_s,
                        disc.rollout_speed_sub, disc.ratios,
                        disc.search_ratios, disc.stage_length_m, disc.curvature_points_per_m, disc.speed_limit_m_per_s, disc.sin_grade,
                        disc.ib_fine_A, disc.pb_fine_W, disc.ib_grid_A, disc.pb_grid_W, float(disc.socs[0]),
                        disc.soc_step, disc.constants,
                        path["v"], path["ir"], path["soc"], path["ib"], path["ratio_op"], path["p_lo"], path["p_hi"],
                        path["dt"], path["pw"], path["e"],
                        disc.constants.idle_fuel_kg_per_s * disc.dwell_at_edge_s,
                        disc.speed_offsets(), disc.ratio_offsets())
    return path, done


def trajectory_from_path(disc: Discretisation, path: dict, scenario: Scenario) -> xr.Dataset:
    """The trajectory Dataset of a raw rollout path."""
    return build_trajectory(disc, path, scenario.route.s_m, scenario.route.curvature_per_m,
                            scenario.parameters.primary_source.fuel_heating_value_J_per_kg)


def path_fuel_kg(disc, path):
    """Fuel of a raw rollout path (the same stage fuel the kernels use)."""
    return float(sum(split_fuel(ib, s, lo, hi, d, disc.constants)[0]
                     for ib, s, lo, hi, d in zip(path["ib"], path["soc"], path["p_lo"], path["p_hi"], path["dt"])))

