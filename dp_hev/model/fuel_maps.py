"""Map-based engine-generator models (docs/model.md §7): a fuel-rate table over electrical output power, or an
engine fuel map plus a generator efficiency, from which the least-fuel operating line is derived.

The series hybrid decouples the engine's speed from the wheels, so for every electrical output power the
engine-generator can run at whichever speed burns least fuel: the *operating line* ``q(Pg)``. The paper gives
that line as a straight line (``qf0 + Pg / (QHV alpha_f)``, the ``linear`` model). This module holds the two
other ways to give it:

``table``
    ``q(Pg)`` as points (``electrical_power_W``, ``fuel_rate_kg_per_s``), linear between them.
``map``
    an engine map: fuel rate over engine speed x torque (bilinear between its nodes) with the full-load torque
    per map speed, and the generator on the engine's shaft with a constant efficiency or an efficiency map over
    the same speed x torque. :func:`least_fuel_line` derives ``q(Pg)`` by minimising over speed at each power.

A point outside a map is infeasible, never extrapolated: the derived line ends at the largest power the maps
reach, and a table's end is the most the engine-generator can give.

Maps are given inline in the parameter file or in a file beside it (:mod:`dp_hev.model.map_tables`, which
holds the checks, the interpolation and the file formats every map shares).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import FieldError, InputError
from .map_tables import bilinear, checked_vector, short_value, speed_torque_map

__all__ = ["FuelTable", "EngineMap", "GeneratorMap", "OperatingLine", "least_fuel_line", "bilinear",
           "MAP_TABLES", "FUEL_MODELS"]

#: the engine-generator models a parameter set may choose (``primary_source.model``)
FUEL_MODELS = ("linear", "table", "map")


@dataclass(frozen=True)
class FuelTable:
    """The engine-generator's operating line as points: fuel rate (kg/s) over electrical output power (W).

    Linear between the points; the first point is at 0 W (the engine idling), the last is the most the
    engine-generator gives. Fuel rates may not fall as the power grows.
    """
    electrical_power_W: tuple[float, ...] = field(metadata={
        "doc": "generator output powers, strictly increasing from 0 (in a file also electrical_power_kW)"})
    fuel_rate_kg_per_s: tuple[float, ...] = field(metadata={
        "doc": "fuel rate at each power, not falling as the power grows (in a file also fuel_rate_g_per_s)"})

    def __post_init__(self):
        p = checked_vector("electrical_power_W", self.electrical_power_W, increasing=True)
        q = checked_vector("fuel_rate_kg_per_s", self.fuel_rate_kg_per_s, lo=0.0)
        if p.size != q.size:
            raise FieldError("fuel_rate_kg_per_s", short_value(self.fuel_rate_kg_per_s),
                             f"as many values as electrical_power_W ({p.size})")
        if p[0] != 0.0:
            raise FieldError("electrical_power_W", short_value(self.electrical_power_W),
                             "a first point at 0 W (the idling engine's fuel rate)")
        if np.any(np.diff(q) < 0):
            k = int(np.argmax(np.diff(q) < 0))
            raise FieldError("fuel_rate_kg_per_s", short_value(self.fuel_rate_kg_per_s),
                             f"values that do not fall as the power grows (entry {k + 1} = {q[k + 1]:g} after {q[k]:g})")


@dataclass(frozen=True)
class EngineMap:
    """Engine fuel map: fuel rate (kg/s) or brake-specific fuel consumption (g/kWh) over engine speed (rad/s) x
    torque (N m), with the full-load torque at each map speed; the generator on the engine's shaft.

    Give ``fuel_rate_kg_per_s`` (torques from <= 0, so that the map includes idling), or ``bsfc_g_per_kWh`` at
    torques > 0 (a BSFC is undefined at zero torque) with ``fuel_rate_zero_torque_kg_per_s``, the fuel rate at
    zero torque per speed: the map is then the fuel rate ``bsfc w T / 3.6e9`` at its nodes plus that zero-torque
    column (:meth:`fuel_grid`), bilinear between the nodes either way.

    ``generator_efficiency`` is the generator's (shaft -> electrical) efficiency; give it, or a
    :class:`GeneratorMap` beside the engine map.
    """
    speed_rad_per_s: tuple[float, ...] = field(metadata={
        "doc": "engine speeds of the map, strictly increasing (in a file also speed_rpm)"})
    torque_N_m: tuple[float, ...] = field(metadata={
        "doc": "engine torques of the map, strictly increasing: from <= 0 with fuel_rate_kg_per_s, all > 0 with "
               "bsfc_g_per_kWh"})
    torque_max_N_m: tuple[float, ...] = field(metadata={
        "doc": "full-load torque at each map speed (linear between them), within the map's torques"})
    fuel_rate_kg_per_s: tuple[tuple[float, ...], ...] | None = field(default=None, metadata={
        "doc": "fuel rate at each (speed, torque), rows per speed, not falling with the torque (in a file also "
               "fuel_rate_g_per_s); or bsfc_g_per_kWh"})
    generator_efficiency: float | None = field(default=None, metadata={
        "doc": "the generator's shaft-to-electrical efficiency, in (0, 1]; or a [primary_source.generator_map]"})
    bsfc_g_per_kWh: tuple[tuple[float, ...], ...] | None = field(default=None, metadata={
        "doc": "brake-specific fuel consumption at each (speed, torque > 0), g/kWh, rows per speed; with "
               "fuel_rate_zero_torque_kg_per_s (instead of fuel_rate_kg_per_s)"})
    fuel_rate_zero_torque_kg_per_s: tuple[float, ...] | None = field(default=None, metadata={
        "doc": "with bsfc_g_per_kWh: the fuel rate at zero torque at each map speed, kg/s, >= 0 (in a file also "
               "fuel_rate_zero_torque_g_per_s)"})

    def __post_init__(self):
        if (self.fuel_rate_kg_per_s is None) == (self.bsfc_g_per_kWh is None):
            raise FieldError("fuel_rate_kg_per_s", "given" if self.fuel_rate_kg_per_s is not None else "missing",
                             "exactly one of fuel_rate_kg_per_s and bsfc_g_per_kWh")
        if self.bsfc_g_per_kWh is not None:
            w, t, b = speed_torque_map(self.speed_rad_per_s, self.torque_N_m, "bsfc_g_per_kWh", self.bsfc_g_per_kWh)
            if t[0] <= 0.0:
                raise FieldError("torque_N_m", short_value(self.torque_N_m),
                                 "torques > 0 with bsfc_g_per_kWh (a BSFC is undefined at zero torque; the zero-torque "
                                 "fuel is fuel_rate_zero_torque_kg_per_s)")
            if not np.all(np.isfinite(b)) or b.min() <= 0:
                raise FieldError("bsfc_g_per_kWh", f"min {np.nanmin(b):g}", "finite values > 0")
            if self.fuel_rate_zero_torque_kg_per_s is None:
                raise FieldError("fuel_rate_zero_torque_kg_per_s", "missing",
                                 "the fuel rate at zero torque at each map speed, with bsfc_g_per_kWh")
            q0 = checked_vector("fuel_rate_zero_torque_kg_per_s", self.fuel_rate_zero_torque_kg_per_s, lo=0.0)
            if q0.size != w.size:
                raise FieldError("fuel_rate_zero_torque_kg_per_s", short_value(self.fuel_rate_zero_torque_kg_per_s),
                                 f"one value per map speed ({w.size})")
        elif self.fuel_rate_zero_torque_kg_per_s is not None:
            raise FieldError("fuel_rate_zero_torque_kg_per_s", "given", "only with bsfc_g_per_kWh")
        w, t, f = self.fuel_grid()
        name = "fuel_rate_kg_per_s" if self.bsfc_g_per_kWh is None else "bsfc_g_per_kWh"
        if not np.all(np.isfinite(f)) or f.min() < 0:
            raise FieldError(name, f"min fuel rate {np.nanmin(f):g}", "finite values >= 0")
        if np.any(np.diff(f, axis=1) < 0):
            i, j = (int(x) for x in np.argwhere(np.diff(f, axis=1) < 0)[0])
            raise FieldError(name, f"fuel rate {f[i, j + 1]:g} kg/s at {w[i]:g} rad/s, {t[j + 1]:g} N m after "
                             f"{f[i, j]:g} at {t[j]:g} N m", "fuel rates that do not fall as the torque grows")
        if t[0] > 0.0:
            raise FieldError("torque_N_m", short_value(self.torque_N_m), "a first torque <= 0 (the map must include idling)")
        tmax = checked_vector("torque_max_N_m", self.torque_max_N_m, lo=0.0)
        if tmax.size != w.size:
            raise FieldError("torque_max_N_m", short_value(self.torque_max_N_m), f"one value per map speed ({w.size})")
        if tmax.max() > t[-1]:
            raise FieldError("torque_max_N_m", short_value(self.torque_max_N_m),
                             f"values <= the map's largest torque {t[-1]:g} N m (never extrapolated)")
        if self.generator_efficiency is not None and not (0.0 < self.generator_efficiency <= 1.0):
            raise FieldError("generator_efficiency", self.generator_efficiency, "in (0, 1]")

    def fuel_grid(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The map as fuel rates: (speeds (nw,) rad/s, torques (nt,) N m, fuel rate (nw, nt) kg/s); from a BSFC map
        ``bsfc w T / 3.6e9`` at its nodes with the zero-torque column first."""
        if self.bsfc_g_per_kWh is None:
            return speed_torque_map(self.speed_rad_per_s, self.torque_N_m, "fuel_rate_kg_per_s", self.fuel_rate_kg_per_s)
        w = np.asarray(self.speed_rad_per_s, float)
        t = np.asarray(self.torque_N_m, float)
        q = np.asarray(self.bsfc_g_per_kWh, float) * w[:, None] * t[None, :] / 3.6e9   # g/kWh x W -> kg/s
        q0 = np.asarray(self.fuel_rate_zero_torque_kg_per_s, float)
        return w, np.concatenate([[0.0], t]), np.concatenate([q0[:, None], q], axis=1)


@dataclass(frozen=True)
class GeneratorMap:
    """Generator efficiency (shaft -> electrical, in (0, 1]) over shaft speed (rad/s) x torque (N m), bilinear;
    an engine point outside it cannot generate."""
    speed_rad_per_s: tuple[float, ...] = field(metadata={"doc": "shaft speeds of the map, strictly increasing"})
    torque_N_m: tuple[float, ...] = field(metadata={"doc": "shaft torques of the map, strictly increasing"})
    efficiency: tuple[tuple[float, ...], ...] = field(metadata={
        "doc": "efficiency at each (speed, torque), rows per speed, in (0, 1]; outside the map no output"})

    def __post_init__(self):
        _, _, e = speed_torque_map(self.speed_rad_per_s, self.torque_N_m, "efficiency", self.efficiency)
        if not np.all(np.isfinite(e)) or e.min() <= 0 or e.max() > 1:
            raise FieldError("efficiency", f"values in [{np.nanmin(e):g}, {np.nanmax(e):g}]", "values in (0, 1]")


#: the sub-tables of ``[primary_source]`` that hold maps, and their records
MAP_TABLES = {"fuel_table": FuelTable, "engine_map": EngineMap, "generator_map": GeneratorMap}


@dataclass(frozen=True)
class OperatingLine:
    """The least-fuel operating line of an engine map: at each electrical power, the fuel rate and the engine
    speed and torque that give it. Arrays (n,), SI."""
    electrical_power_W: np.ndarray
    fuel_rate_kg_per_s: np.ndarray
    speed_rad_per_s: np.ndarray
    torque_N_m: np.ndarray


def _generator_efficiency(engine: EngineMap, generator: GeneratorMap | None, w, t) -> np.ndarray:
    if generator is None:
        return np.full(np.broadcast(w, t).shape, engine.generator_efficiency)
    e = bilinear(np.asarray(generator.speed_rad_per_s), np.asarray(generator.torque_N_m),
                 np.asarray(generator.efficiency), w, t)
    return np.nan_to_num(e, nan=0.0)             # outside the generator's map: no electrical output


def least_fuel_line(engine: EngineMap, generator: GeneratorMap | None = None, n_power: int = 101,
                    n_speed: int = 200, n_torque: int = 400, rtol: float = 2e-5) -> OperatingLine:
    """The least-fuel operating line ``q(Pg)`` of an engine map and a generator (docs/model.md §7).

    At each electrical power, the engine speed (``n_speed`` speeds evenly spaced over the map's speed range) and
    torque (``n_torque`` per speed, from zero to the full-load torque) of least fuel rate that give it. Along one
    speed the electrical power ``eta_g(w, T) w T`` is taken as increasing in the torque (where a generator map
    makes it fall, only the part up to its maximum counts); at each speed the fuel at a power is interpolated
    linearly between the two torques that bracket it. The full-load curve is walked on a speed grid 20 times
    finer, since the least fuel of the larger powers lies on it.

    The powers: ``n_power`` evenly spaced from 0 to the largest the maps reach, plus the full-load powers at the
    map's speeds (where the line has kinks), then halved wherever the line between two points is more than
    ``rtol`` (relative) off its midpoint, so that the table the kernels interpolate linearly is the line.
    Against brute force over the maps (200,000 random points of the shipped illustrative map) the line is within
    0.01 % of the least fuel at every power (tests/model/test_fuel_maps.py).

    Returns
    -------
    OperatingLine
        Its fuel rate does not fall as the power grows: along each speed the map's fuel does not fall with the
        torque (checked on load), and a larger power leaves fewer speeds to choose from.
    """
    ws, ts, fuel = engine.fuel_grid()
    w = np.linspace(ws[0], ws[-1], n_speed)
    tmax = np.interp(w, ws, np.asarray(engine.torque_max_N_m))
    t = tmax[:, None] * np.linspace(0.0, 1.0, n_torque)[None, :]      # (speed, torque), from 0 to full load
    pg = _generator_efficiency(engine, generator, w[:, None], t) * w[:, None] * t
    q = bilinear(ws, ts, fuel, w[:, None], t)
    rows = []
    for k in range(n_speed):
        top = int(np.argmax(pg[k]))
        rp, rq, rt = pg[k, : top + 1], q[k, : top + 1], t[k, : top + 1]
        keep = np.concatenate([[True], np.diff(rp) > 0])             # strictly increasing powers only
        if keep.sum() >= 2 and not np.any(np.isnan(rq[keep])):
            rows.append((w[k], rp[keep], rq[keep], rt[keep]))
    wf = np.linspace(ws[0], ws[-1], 20 * n_speed)
    tf = np.interp(wf, ws, np.asarray(engine.torque_max_N_m))
    pf = _generator_efficiency(engine, generator, wf, tf) * wf * tf
    qf = bilinear(ws, ts, fuel, wf, tf)
    pg_top = float(max(np.max(pg), np.max(pf)))
    if not pg_top > 0.0:
        raise InputError("engine_map: the maps give no electrical power anywhere (full-load torque or generator "
                         "efficiency zero)")

    def at(p: np.ndarray):
        best = np.full(p.size, np.inf)
        best_w = np.full(p.size, np.nan)
        best_t = np.full(p.size, np.nan)
        for wk, rp, rq, rt in rows:
            reach = np.flatnonzero(p <= rp[-1])
            qk = np.interp(p[reach], rp, rq)
            better = qk < best[reach]
            idx = reach[better]
            best[idx], best_w[idx], best_t[idx] = qk[better], wk, np.interp(p[idx], rp, rt)
        # the full-load curve, each segment between two fine samples interpolated at the powers it spans
        pa, pb, qa, qb = pf[:-1, None], pf[1:, None], qf[:-1, None], qf[1:, None]
        span = (np.minimum(pa, pb) <= p[None, :]) & (p[None, :] <= np.maximum(pa, pb)) & (pa != pb)
        s = np.where(span, (p[None, :] - pa) / np.where(pa != pb, pb - pa, 1.0), np.nan)
        qs = np.where(span, qa + s * (qb - qa), np.inf)
        seg = np.argmin(qs, axis=0)
        cols = np.arange(p.size)
        better = qs[seg, cols] < best
        sb, gb = s[seg[better], cols[better]], seg[better]
        best[better] = qs[gb, cols[better]]
        best_w[better] = wf[gb] + sb * (wf[gb + 1] - wf[gb])
        best_t[better] = tf[gb] + sb * (tf[gb + 1] - tf[gb])
        return best, best_w, best_t

    kinks = _generator_efficiency(engine, generator, ws, np.asarray(engine.torque_max_N_m)) * ws * np.asarray(engine.torque_max_N_m)
    p = np.unique(np.concatenate([np.linspace(0.0, pg_top, n_power), kinks[(kinks > 0) & (kinks < pg_top)]]))
    qv, wv, tv = at(p)
    for _ in range(12):                     # halve the intervals whose chord misses the line's midpoint
        ok = np.isfinite(qv)
        p, qv, wv, tv = p[ok], qv[ok], wv[ok], tv[ok]
        mid = 0.5 * (p[:-1] + p[1:])
        qm, wm, tm = at(mid)
        off = np.abs(qm - 0.5 * (qv[:-1] + qv[1:])) > rtol * np.maximum(qm, 1e-30)
        if not off.any():
            break
        p = np.concatenate([p, mid[off]])
        order = np.argsort(p, kind="stable")
        p = p[order]
        qv, wv, tv = (np.concatenate([a, b[off]])[order] for a, b in ((qv, qm), (wv, wm), (tv, tm)))
    ok = np.isfinite(qv)
    return OperatingLine(p[ok], qv[ok], wv[ok], tv[ok])


