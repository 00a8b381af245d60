"""The traction motor as a map (docs/model.md §8): electrical loss or efficiency over speed x torque, with the
torque envelopes for motoring and generating.

The paper's motor is the d-q PMS model (``[motor] model = "dq"``, the default). With ``model = "map"`` the
motor is what motor suppliers and the QSS/ADVISOR tools give instead: a :class:`TractionMap` in
``[motor.map]``. The kernels use its **loss** ``L(w, T) >= 0`` (W): the motor's electrical power is
``Pe = w T + L(w, T)`` both motoring (``T > 0``) and generating (``T < 0``), with ``L`` bilinear between the
map's nodes. An efficiency map is turned into the loss at its own nodes (``L = |w T| (1/eta - 1)`` motoring,
``|w T| (1 - eta)`` generating, 0 at zero torque), so both forms are interpolated the same way. The envelope
``torque_min_N_m(w) <= T <= torque_max_N_m(w)`` is linear between the map's speeds; an operating point beyond
the envelope or outside the map's speeds is infeasible, never extrapolated.

The inverter stays its own block (``[inverter] efficiency``): give the motor's map and the inverter's
efficiency, or a map of motor and inverter together and ``efficiency = 1``.

:func:`traction_map_from_dq` samples a d-q parameter set into a map: how the map path is checked against the
physics it replaces (tests/model/test_traction_maps.py), and a starting point for a user's own map.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import FieldError
from ..base.records import check_range
from .map_tables import checked_vector, short_value, speed_torque_map

__all__ = ["TractionMap", "MOTOR_MODELS", "MOTOR_MAP_TABLES", "traction_map_from_dq"]

#: the traction-motor models a parameter set may choose (``motor.model``)
MOTOR_MODELS = ("dq", "map")


@dataclass(frozen=True)
class TractionMap:
    """Traction motor map over shaft speed (rad/s) x shaft torque (N m), motoring > 0, generating < 0.

    Give ``loss_W`` (electrical power minus mechanical power, >= 0) or ``efficiency`` (in (0, 1]); both are
    rows per speed. ``torque_max_N_m`` (>= 0) and ``torque_min_N_m`` (<= 0; default ``-torque_max_N_m``) are
    the envelope at each map speed, inside the map's torques.
    """
    speed_rad_per_s: tuple[float, ...] = field(metadata={
        "doc": "motor speeds of the map, strictly increasing from >= 0 (in a file also speed_rpm); a speed "
               "beyond the last is infeasible"})
    torque_N_m: tuple[float, ...] = field(metadata={
        "doc": "shaft torques of the map, strictly increasing, from the generating envelope's lowest to the "
               "motoring envelope's highest (or beyond)"})
    torque_max_N_m: tuple[float, ...] = field(metadata={
        "doc": "motoring envelope: the largest torque at each map speed, >= 0 (linear between speeds)"})
    loss_W: tuple[tuple[float, ...], ...] | None = field(default=None, metadata={
        "doc": "electrical loss Pe - w T at each (speed, torque), W, >= 0 (in a file also loss_kW); or efficiency"})
    efficiency: tuple[tuple[float, ...], ...] | None = field(default=None, metadata={
        "doc": "efficiency at each (speed, torque), in (0, 1]: w T / Pe motoring, Pe / (w T) generating; or loss_W"})
    torque_min_N_m: tuple[float, ...] | None = field(default=None, metadata={
        "doc": "generating envelope: the most negative torque at each map speed, <= 0 (default -torque_max_N_m)"})
    torque_scale: float = field(default=1.0, metadata={
        "doc": "the machine scaled in torque: the map's torques, envelope and loss times this factor, in (0, 10] "
               "(a motor that much larger at the same speeds and efficiencies; sweepable as motor.map.torque_scale)"})
    loss_scale: float = field(default=1.0, metadata={
        "doc": "the loss times this factor, in (0, 10] (the efficiency's sensitivity; sweepable as "
               "motor.map.loss_scale)"})

    def __post_init__(self):
        check_range("torque_scale", self.torque_scale, 0, 10, lo_open=True)
        check_range("loss_scale", self.loss_scale, 0, 10, lo_open=True)
        if (self.loss_W is None) == (self.efficiency is None):
            raise FieldError("loss_W", "both" if self.loss_W is not None else "neither",
                             "one of loss_W (W) and efficiency (a map gives its loss or its efficiency)")
        key = "loss_W" if self.loss_W is not None else "efficiency"
        w, t, g = speed_torque_map(self.speed_rad_per_s, self.torque_N_m, key, getattr(self, key))
        bad = ~np.isfinite(g) | ((g < 0) if key == "loss_W" else ((g <= 0) | (g > 1)))
        if bad.any():
            i, j = (int(x) for x in np.argwhere(bad)[0])
            allowed = "finite values >= 0" if key == "loss_W" else "values in (0, 1]"
            raise FieldError(key, f"{g[i, j]:g} at index [{i}, {j}] ({w[i]:g} rad/s, {t[j]:g} N m)",
                             f"{allowed} at every node (the nodes beyond the envelope are interpolated near it)")
        tmax = checked_vector("torque_max_N_m", self.torque_max_N_m, lo=0.0)
        tmin = (-tmax if self.torque_min_N_m is None
                else -checked_vector("torque_min_N_m", [-x for x in self.torque_min_N_m], lo=0.0))
        for name, env in (("torque_max_N_m", tmax), ("torque_min_N_m", tmin)):
            if env.size != w.size:
                raise FieldError(name, short_value(env.tolist()), f"one value per map speed ({w.size})")
        if tmax.max() > t[-1] or tmin.min() < t[0]:
            name, k = (("torque_max_N_m", int(np.argmax(tmax))) if tmax.max() > t[-1]
                       else ("torque_min_N_m", int(np.argmin(tmin))))
            env = tmax if name == "torque_max_N_m" else tmin
            raise FieldError(name, f"{env[k]:g} N m at index {k} ({w[k]:g} rad/s)",
                             f"within the map's torques [{t[0]:g}, {t[-1]:g}] N m (the map must cover its own "
                             f"envelope; never extrapolated)")

    def torques(self) -> np.ndarray:
        """The map's torques as the kernels use them, N m (``torque_N_m`` times ``torque_scale``)."""
        return np.asarray(self.torque_N_m, float) * self.torque_scale

    def loss_grid(self) -> np.ndarray:
        """The loss the kernels interpolate, W, (speeds, torques): ``loss_W``, or the efficiency's loss at its nodes,
        times ``torque_scale * loss_scale``."""
        scale = self.torque_scale * self.loss_scale
        if self.loss_W is not None:
            return np.asarray(self.loss_W, float) * scale
        w = np.asarray(self.speed_rad_per_s)[:, None]
        t = np.asarray(self.torque_N_m)[None, :]
        eta = np.asarray(self.efficiency, float)
        pm = np.abs(w * t)
        return np.where(t > 0, pm * (1.0 / eta - 1.0), pm * (1.0 - eta)) * scale

    def braking_loss_convex(self) -> bool:
        """Whether every speed's loss is convex in the torque over the torques up to the first node >= 0 (the
        braking side): then the kernels find the most regeneration by bisection instead of visiting every node."""
        t = self.torques()
        top = int(np.searchsorted(t, 0.0, side="left")) + 1       # the nodes up to the first one >= 0
        t, loss = t[:top + 1], self.loss_grid()[:, :top + 1]
        if t.size < 3:
            return True
        slope = np.diff(loss, axis=1) / np.diff(t)
        return bool(np.all(np.diff(slope, axis=1) >= -1e-12 * (1.0 + np.abs(slope[:, 1:]))))

    def envelope(self) -> tuple[np.ndarray, np.ndarray]:
        """(torque_min, torque_max) at the map's speeds as the kernels use them, N m, each (speeds,)."""
        tmax = np.asarray(self.torque_max_N_m, float)
        tmin = -tmax if self.torque_min_N_m is None else np.asarray(self.torque_min_N_m, float)
        return tmin * self.torque_scale, tmax * self.torque_scale


#: the sub-table of ``[motor]`` that holds a map, and its record
MOTOR_MAP_TABLES = {"map": TractionMap}


def traction_map_from_dq(params, speed_step_rad_per_s: float = 5.0,
                         torque_step_N_m: float = 4.0) -> TractionMap:
    """The d-q motor of ``params`` (a :class:`~dp_hev.model.parameters.ParameterSet`) sampled as a loss map
    (docs/model.md §8).

    Speeds evenly spaced from 0 to just below the highest speed at which the motor has any current, at most
    ``speed_step_rad_per_s`` apart; torques every ``torque_step_N_m`` over the peak torque either way. The loss at a
    node is the model's ``Pe - w T`` with the current that gives ``T`` (with field weakening its loss-minimal
    ``id`` where the node is feasible, ``id = 0`` beyond the limits, where only interpolation near the envelope
    reads it). The envelope is the model's current and voltage window as torques, clamped to ``T >= 0`` motoring
    and ``T <= 0`` generating (a map's envelope contains zero torque).

    The map differs from the d-q model in one rule: braking, the model's motor may hold any current from the
    most regeneration up to zero current (its drag torque), a map's motor any torque up to zero; the most
    regeneration, which fuel follows, is the same.
    """
    from .powertrain import motor_current_window, motor_d_current

    mo = params.motor
    c = params.kernel_constants("ft")
    k = mo.torque_constant_N_m_per_A
    top = mo.speed_max_rad_per_s
    if not np.isfinite(top):
        top = 3.0 * mo.speed_no_load_max_rad_per_s
    n_w = int(np.ceil(top * (1 - 1e-6) / speed_step_rad_per_s))
    w = np.linspace(0.0, top * (1 - 1e-6), n_w + 1)      # evenly spaced (at most the step) up to the top speed
    tdm = (c.tdm_c2 * w + c.tdm_c1) * w + c.tdm_c0
    t_peak = k * mo.current_max_A + float(np.max(np.abs(tdm)))
    n_t = int(np.ceil(t_peak / torque_step_N_m))
    t = np.arange(-n_t, n_t + 1) * torque_step_N_m
    iq = (t[None, :] - tdm[:, None]) / k
    i_d = np.zeros_like(iq)
    tmax = np.zeros(w.size)
    tmin = np.zeros(w.size)
    for a in range(w.size):
        lo, hi, code = motor_current_window(float(w[a]), c)
        if code == 0:
            tmax[a] = max(k * hi + tdm[a], 0.0)
            tmin[a] = min(k * lo + tdm[a], 0.0)
        if mo.field_weakening:
            for b in range(t.size):
                d, ok = motor_d_current(float(w[a]), float(iq[a, b]), c)
                i_d[a, b] = d if ok else 0.0
    loss = 1.5 * mo.resistance_ohm * (iq ** 2 + i_d ** 2) - (w * tdm)[:, None]
    return TractionMap(speed_rad_per_s=tuple(w.tolist()), torque_N_m=tuple(t.tolist()),
                       torque_max_N_m=tuple(tmax.tolist()), torque_min_N_m=tuple(tmin.tolist()),
                       loss_W=tuple(tuple(row) for row in np.maximum(loss, 0.0).tolist()))
