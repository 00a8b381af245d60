"""ECMS with a constant equivalence factor, tuned by bisection to be charge-sustaining.

At every stage the battery current minimises the equivalent fuel ``m_f(ib) + s Voc ib dt / QHV``
(fuel plus the battery's chemical energy valued at ``s`` times the fuel's heating value) over a fine
current grid, among the currents the stage allows (C-rates, no surplus into a stage that cannot use it,
``Pg <= Pg_max``, the SoC window). ``s`` is bisected until the final SoC meets the initial one.
"""

from __future__ import annotations

import numpy as np

from ..dp.discretisation import Discretisation
from ..errors import InputError
from ..simulate.stage_demand import StageDemand
from ..model.powertrain import battery_voc_rb, split_fuel_currents

__all__ = ["ecms_currents", "ecms"]


def ecms_currents(disc: Discretisation, demand: StageDemand, s: float, soc0: float, n_currents: int = 601):
    """Battery currents (K,) and the SoC trace (K+1,) of ECMS with equivalence factor ``s``.

    The equivalent cost of a stage is ``m_f(ib) + s Voc ib dt / (QHV alpha_f)``: fuel plus the battery's
    chemical energy priced like fuel burnt at the engine's conversion efficiency times ``s``.
    """
    c = disc.constants
    b_lo, b_hi = float(disc.socs[0]), float(disc.socs[-1])
    grid = np.linspace(c.ib_min_A, c.ib_max_A, n_currents)
    K = disc.n_stages
    ib = np.zeros(K)
    soc = np.empty(K + 1)
    soc[0] = soc0
    for k in range(K):
        if not np.isfinite(demand.p_lo[k]):
            raise InputError(f"ECMS: the motor cannot meet the demand of the stage at {disc.edges_m[k]:.0f} m")
        dt = demand.dt[k]
        # the kernel's split_fuel over the whole current grid at once: the same exact model as the DP
        fuel, _, ok = split_fuel_currents(grid, soc[k], demand.p_lo[k], demand.p_hi[k], dt, c)
        s1 = soc[k] - grid * dt / c.capacity_C
        ok &= (s1 >= b_lo) & (s1 <= b_hi)
        if not ok.any():
            raise InputError(f"ECMS: no feasible battery current at {disc.edges_m[k]:.0f} m")
        voc = battery_voc_rb(1.0, soc[k], c)[0]
        j = np.where(ok, fuel + s * voc * grid * dt / c.fuel_J_per_kg_eff, np.inf)
        ib[k] = grid[int(np.argmin(j))]
        soc[k + 1] = soc[k] - ib[k] * dt / c.capacity_C
    return ib, soc


def ecms(disc: Discretisation, demand: StageDemand, soc0: float, s_bounds=(0.2, 5.0), tol_soc: float = 1e-4,
         max_iter: int = 60) -> tuple[np.ndarray, float]:
    """Charge-sustaining ECMS: ``(battery_currents, s)`` with ``|SoC(T) - SoC(0)| <= tol_soc``.

    Raises
    ------
    InputError
        If no ``s`` in ``s_bounds`` brackets charge sustaining.
    """
    lo, hi = s_bounds
    _, soc_lo = ecms_currents(disc, demand, lo, soc0)
    _, soc_hi = ecms_currents(disc, demand, hi, soc0)
    if not (soc_lo[-1] <= soc0 <= soc_hi[-1]):
        raise InputError(f"ECMS: equivalence factors {lo}-{hi} give final SoC {soc_lo[-1]:.4f}-{soc_hi[-1]:.4f}, "
                         f"not bracketing SoC(0) = {soc0}")
    for _ in range(max_iter):
        mid = 0.5 * (lo + hi)
        ib, soc = ecms_currents(disc, demand, mid, soc0)
        if abs(soc[-1] - soc0) <= tol_soc:
            return ib, mid
        if soc[-1] < soc0:
            lo = mid
        else:
            hi = mid
    return ib, mid
