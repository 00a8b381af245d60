"""The traction motor's efficiency map (the paper's Fig. 2) as an xarray Dataset and a Zarr store.

Efficiency is ``wm*Tm/Pe`` motoring and ``Pe/(wm*Tm)`` generating (docs/model.md §1), NaN outside the
current and voltage limits (a motor map: its envelope and speeds, docs/model.md §8) or where the machine does
not convert (e.g. generating torque smaller than its own losses). Computed by the Numba kernels of
:mod:`dp_hev.model.powertrain`, so it is the motor the DP sees.
"""

from __future__ import annotations

import numpy as np
import xarray as xr
from numba import njit

from .._version import __version__
from ..base.numba_config import JIT
from .parameters import ParameterSet
from .powertrain import motor_current_window, motor_electric_power, motor_map_electric_power, motor_map_envelope

__all__ = ["motor_efficiency_map", "torque_limits", "write_motor_map"]


@njit(**JIT)
def _efficiency_grid(speeds, torques, c, out):
    """Efficiency at every (speed, torque) through the kernels: the d-q model inside its current window, or the
    motor map (``c.motor_model``) inside its envelope; NaN elsewhere and where the machine does not convert."""
    for i in range(speeds.shape[0]):
        wm = speeds[i]
        lo, hi, code = motor_current_window(wm, c)
        for j in range(torques.shape[0]):
            tm = torques[j]
            if c.motor_model != 0.0:
                pe = motor_map_electric_power(wm, tm, c)
                ok = pe == pe
            else:
                pe, iq = motor_electric_power(wm, tm, c)
                ok = code == 0 and lo <= iq <= hi
            eta = np.nan
            if ok and wm > 0.0 and tm != 0.0:
                pm = wm * tm
                if tm > 0.0 and pe > 0.0:
                    eta = pm / pe
                elif tm < 0.0 and pe < 0.0:
                    eta = pe / pm
            out[i, j] = eta


def torque_limits(params: ParameterSet, speeds_rad_per_s: np.ndarray):
    """Shaft-torque limits (N m), arrays of shape (n,): (motoring max, generating min), NaN where none."""
    c = params.kernel_constants("ft")
    if params.motor.model == "map":
        w = np.asarray(speeds_rad_per_s, float)
        env = np.array([motor_map_envelope(float(x), c)[:2] for x in w]).reshape(-1, 2)
        return env[:, 1], env[:, 0]
    k = params.motor.torque_constant_N_m_per_A
    w = np.asarray(speeds_rad_per_s, float)
    tdm = c.tdm_c2 * w ** 2 + c.tdm_c1 * w + c.tdm_c0
    hi = np.full(w.shape, np.nan)
    lo = np.full(w.shape, np.nan)
    for n, wm in enumerate(w):
        a, b, code = motor_current_window(float(wm), c)
        if code == 0:
            hi[n] = k * b + tdm[n] if b > 0 else np.nan
            lo[n] = k * a + tdm[n] if a < 0 else np.nan
    return hi, lo


def motor_efficiency_map(params: ParameterSet, n_speed: int = 261, n_torque: int = 241,
                         speed_max_rad_per_s: float | None = None) -> xr.Dataset:
    """Efficiency over a speed x torque grid.

    Returns
    -------
    xarray.Dataset
        ``efficiency`` (speed, torque), dimensionless, NaN where infeasible; ``torque_max`` and
        ``torque_min`` (speed), N m; motor parameters in ``attrs``.
    """
    mo = params.motor
    if mo.model == "map":
        # the map's own efficiency: its speeds, and torques just beyond its envelope
        tmin, tmax = mo.map.envelope()
        wmax = speed_max_rad_per_s or float(mo.map.speed_rad_per_s[-1])
        tpk = 1.05 * max(float(tmax.max()), float(-tmin.min()))
        title = "traction motor efficiency map ([motor.map], docs/model.md §8; loss bilinear between its nodes)"
        attrs = {}
    else:
        top = mo.speed_max_rad_per_s           # with field weakening beyond the no-load speed
        if top == float("inf"):
            top = 3 * mo.speed_no_load_max_rad_per_s
        wmax = speed_max_rad_per_s or 1.2 * top
        tpk = 1.05 * mo.torque_constant_N_m_per_A * mo.current_max_A
        title = "PMS motor efficiency map (docs/model.md §1" + (", field weakening §6)" if mo.field_weakening else ")")
        attrs = {f"motor.{k}": (list(v) if isinstance(v, tuple) else v) for k, v in params.to_dict()["motor"].items()}
    speeds = np.linspace(wmax / (n_speed - 1), wmax, n_speed)
    torques = np.linspace(-tpk, tpk, n_torque)
    eff = np.empty((n_speed, n_torque))
    _efficiency_grid(speeds, torques, params.kernel_constants("ft"), eff)
    tmax, tmin = torque_limits(params, speeds)
    attrs.update(title=title, parameters=params.name, dp_hev_version=__version__,
                 sign_convention="torque > 0 motoring, < 0 generating")
    return xr.Dataset(
        {"efficiency": (("speed", "torque"), eff, {"units": "1", "long_name": "motor efficiency"}),
         "torque_max": ("speed", tmax, {"units": "N m", "long_name": "motoring torque limit"}),
         "torque_min": ("speed", tmin, {"units": "N m", "long_name": "generating torque limit"})},
        coords={"speed": ("speed", speeds, {"units": "rad/s", "long_name": "motor speed"}),
                "torque": ("torque", torques, {"units": "N m", "long_name": "motor shaft torque"})},
        attrs=attrs)


def write_motor_map(ds: xr.Dataset, path) -> None:
    """Write the map as a Zarr v3 store (replacing an existing one atomically)."""
    from ..base.zarr_io import atomic_zarr_write
    atomic_zarr_write(ds, path)
