"""Pulse-and-glide phases of a trajectory: accelerate / cruise / coast / brake per stage.

The paper describes its FT optimum on the straight as "rapid acceleration, then coasting" (its Fig. 4);
this module makes that statement measurable on any trajectory Dataset (DP, continuous, a controller).
"""

from __future__ import annotations

import numpy as np
import xarray as xr

__all__ = ["PHASES", "classify_phases", "phase_shares"]

#: Phase names, in the order of their integer codes.
PHASES = ("accelerate", "cruise", "coast", "brake")

#: |acceleration| below this is cruising, m/s^2 (a 10 m stage at 15 m/s changes speed by < 0.04 m/s).
CRUISE_ACCEL_M_PER_S2 = 0.05
#: A decelerating stage brakes when the mechanical brake works or the motor regenerates more than this
#: q-axis current, A (below it the motor only cancels or adds to its own drag torque: coasting).
REGEN_CURRENT_A = 2.0


def classify_phases(traj: xr.Dataset) -> xr.DataArray:
    """Phase code of every stage (index into :data:`PHASES`).

    Parameters
    ----------
    traj : xarray.Dataset
        A trajectory with ``acceleration`` (m/s^2), ``brake_power`` (W) and ``motor_current`` (A) on
        dimension ``segment``.

    Returns
    -------
    xarray.DataArray, dims (segment,), int8
        0 accelerate (``a > 0.05 m/s^2``), 1 cruise (``|a| <= 0.05``), 2 coast (decelerating with no
        mechanical brake and at most 2 A of regenerating motor current, 2.4 N m with a motor map), 3 brake
        (otherwise).
    """
    a = traj.acceleration.values
    iq = traj.motor_current.values
    regen = iq < -REGEN_CURRENT_A
    if "motor_torque" in traj and np.isnan(iq).any():
        # a motor map has no current (NaN): its regenerating torque instead, beyond the same 2 A's worth of the
        # paper's motor (1.2 N m/A)
        regen = np.where(np.isnan(iq), traj.motor_torque.values < -1.2 * REGEN_CURRENT_A, regen)
    braking = (traj.brake_power.values < -1.0) | regen
    code = np.where(a > CRUISE_ACCEL_M_PER_S2, 0,
                    np.where(a >= -CRUISE_ACCEL_M_PER_S2, 1, np.where(braking, 3, 2))).astype(np.int8)
    return xr.DataArray(code, dims=("segment",), coords={"segment": traj.segment},
                        attrs={"long_name": "drive phase", "units": "1",
                               "flag_values": list(range(len(PHASES))), "flag_meanings": " ".join(PHASES)})


def phase_shares(traj: xr.Dataset) -> dict[str, dict[str, float]]:
    """Share of distance and of time spent in each phase.

    Returns
    -------
    dict
        ``{"distance": {phase: share}, "time": {phase: share}}``, shares in [0, 1] summing to 1.
    """
    code = classify_phases(traj).values
    ds = np.diff(traj.distance.values)
    dt = traj.stage_time.values
    out = {"distance": {}, "time": {}}
    for i, name in enumerate(PHASES):
        out["distance"][name] = float(ds[code == i].sum() / ds.sum())
        out["time"][name] = float(dt[code == i].sum() / dt.sum())
    return out
