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

Maps are given inline in the parameter file or in a file beside it (``file = "NAME.csv"`` or ``"NAME.mat"``):
a CSV in long format, one row per map node, its columns named as the keys (``speed_rpm``, ``fuel_rate_g_per_s``
and ``electrical_power_kW`` are converted); a MATLAB file with variables named as the keys, 2-D ones shaped
(speeds, torques). :func:`inline_map_files` replaces the ``file`` key by the arrays when the parameter file is
read, so a store records the maps themselves.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import FieldError, InputError

__all__ = ["FuelTable", "EngineMap", "GeneratorMap", "OperatingLine", "least_fuel_line", "bilinear",
           "inline_map_files", "MAP_TABLES", "FUEL_MODELS"]

#: the engine-generator models a parameter set may choose (``primary_source.model``)
FUEL_MODELS = ("linear", "table", "map")

#: column / variable names accepted in a map file besides the keys, with the factor to the key's SI unit
_ALIASES = {
    "speed_rpm": ("speed_rad_per_s", math.pi / 30.0),
    "fuel_rate_g_per_s": ("fuel_rate_kg_per_s", 1e-3),
    "electrical_power_kW": ("electrical_power_W", 1e3),
}


def _vector(name: str, value, *, increasing: bool = False, lo: float | None = None) -> np.ndarray:
    a = np.asarray(value, float)
    if a.ndim != 1 or a.size < 2:
        raise FieldError(name, _short(value), "a list of at least 2 numbers")
    if not np.all(np.isfinite(a)):
        raise FieldError(name, _short(value), "finite numbers")
    if increasing and not np.all(np.diff(a) > 0):
        k = int(np.argmin(np.diff(a) > 0))
        raise FieldError(name, _short(value), f"strictly increasing values (entry {k + 1} = {a[k + 1]:g} "
                                              f"follows {a[k]:g})")
    if lo is not None and a.min() < lo:
        raise FieldError(name, _short(value), f"values >= {lo:g} (found {a.min():g})")
    return a


def _grid(name: str, value) -> np.ndarray:
    """A 2-D array of floats from rows of numbers; rows of unequal length are a one-line error."""
    try:
        a = np.asarray(value, float)
    except (TypeError, ValueError):
        raise FieldError(name, "rows of unequal length", "a list of rows of equal length (speeds x torques)") from None
    if a.ndim != 2:
        raise FieldError(name, f"an array of {a.ndim} dimension(s)", "a list of rows (speeds x torques)")
    return a


def _speed_torque_map(speeds, torques, name: str, values) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The axes and the grid of a map over speed x torque, checked: increasing axes, a (speeds, torques) grid."""
    w = _vector("speed_rad_per_s", speeds, increasing=True, lo=0.0)
    t = _vector("torque_N_m", torques, increasing=True)
    g = _grid(name, values)
    if g.shape != (w.size, t.size):
        raise FieldError(name, f"an array of shape {g.shape}", f"shape (speeds, torques) = ({w.size}, {t.size})")
    return w, t, g


def _short(value) -> str:
    """A value for a message: a long list shortened (the message stays one line)."""
    a = np.asarray(value, dtype=object).ravel()
    return [float(x) if isinstance(x, (int, float)) else x for x in a] if a.size <= 6 else \
        f"[{a[0]}, {a[1]}, ..., {a[-1]}] ({a.size} values)"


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
        p = _vector("electrical_power_W", self.electrical_power_W, increasing=True)
        q = _vector("fuel_rate_kg_per_s", self.fuel_rate_kg_per_s, lo=0.0)
        if p.size != q.size:
            raise FieldError("fuel_rate_kg_per_s", _short(self.fuel_rate_kg_per_s),
                             f"as many values as electrical_power_W ({p.size})")
        if p[0] != 0.0:
            raise FieldError("electrical_power_W", _short(self.electrical_power_W),
                             "a first point at 0 W (the idling engine's fuel rate)")
        if np.any(np.diff(q) < 0):
            k = int(np.argmax(np.diff(q) < 0))
            raise FieldError("fuel_rate_kg_per_s", _short(self.fuel_rate_kg_per_s),
                             f"values that do not fall as the power grows (entry {k + 1} = {q[k + 1]:g} after {q[k]:g})")


@dataclass(frozen=True)
class EngineMap:
    """Engine fuel map: fuel rate (kg/s) over engine speed (rad/s) x torque (N m), bilinear between its nodes,
    with the full-load torque at each map speed; the generator on the engine's shaft.

    ``generator_efficiency`` is the generator's (shaft -> electrical) efficiency; give it, or a
    :class:`GeneratorMap` beside the engine map.
    """
    speed_rad_per_s: tuple[float, ...] = field(metadata={
        "doc": "engine speeds of the map, strictly increasing (in a file also speed_rpm)"})
    torque_N_m: tuple[float, ...] = field(metadata={
        "doc": "engine torques of the map, strictly increasing from <= 0"})
    fuel_rate_kg_per_s: tuple[tuple[float, ...], ...] = field(metadata={
        "doc": "fuel rate at each (speed, torque), rows per speed, not falling with the torque (in a file also "
               "fuel_rate_g_per_s)"})
    torque_max_N_m: tuple[float, ...] = field(metadata={
        "doc": "full-load torque at each map speed (linear between them), within the map's torques"})
    generator_efficiency: float | None = field(default=None, metadata={
        "doc": "the generator's shaft-to-electrical efficiency, in (0, 1]; or a [primary_source.generator_map]"})

    def __post_init__(self):
        w, t, f = _speed_torque_map(self.speed_rad_per_s, self.torque_N_m, "fuel_rate_kg_per_s", self.fuel_rate_kg_per_s)
        if not np.all(np.isfinite(f)) or f.min() < 0:
            raise FieldError("fuel_rate_kg_per_s", f"min {np.nanmin(f):g}", "finite values >= 0")
        if np.any(np.diff(f, axis=1) < 0):
            i, j = (int(x) for x in np.argwhere(np.diff(f, axis=1) < 0)[0])
            raise FieldError("fuel_rate_kg_per_s", f"{f[i, j + 1]:g} at {w[i]:g} rad/s, {t[j + 1]:g} N m after "
                             f"{f[i, j]:g} at {t[j]:g} N m", "fuel rates that do not fall as the torque grows")
        if t[0] > 0.0:
            raise FieldError("torque_N_m", _short(self.torque_N_m), "a first torque <= 0 (the map must include idling)")
        tmax = _vector("torque_max_N_m", self.torque_max_N_m, lo=0.0)
        if tmax.size != w.size:
            raise FieldError("torque_max_N_m", _short(self.torque_max_N_m), f"one value per map speed ({w.size})")
        if tmax.max() > t[-1]:
            raise FieldError("torque_max_N_m", _short(self.torque_max_N_m),
                             f"values <= the map's largest torque {t[-1]:g} N m (never extrapolated)")
        if self.generator_efficiency is not None and not (0.0 < self.generator_efficiency <= 1.0):
            raise FieldError("generator_efficiency", self.generator_efficiency, "in (0, 1]")


@dataclass(frozen=True)
class GeneratorMap:
    """Generator efficiency (shaft -> electrical, in (0, 1]) over shaft speed (rad/s) x torque (N m), bilinear;
    an engine point outside it cannot generate."""
    speed_rad_per_s: tuple[float, ...] = field(metadata={"doc": "shaft speeds of the map, strictly increasing"})
    torque_N_m: tuple[float, ...] = field(metadata={"doc": "shaft torques of the map, strictly increasing"})
    efficiency: tuple[tuple[float, ...], ...] = field(metadata={
        "doc": "efficiency at each (speed, torque), rows per speed, in (0, 1]; outside the map no output"})

    def __post_init__(self):
        _, _, e = _speed_torque_map(self.speed_rad_per_s, self.torque_N_m, "efficiency", self.efficiency)
        if not np.all(np.isfinite(e)) or e.min() <= 0 or e.max() > 1:
            raise FieldError("efficiency", f"values in [{np.nanmin(e):g}, {np.nanmax(e):g}]", "values in (0, 1]")


#: the sub-tables of ``[primary_source]`` that hold maps, and their records
MAP_TABLES = {"fuel_table": FuelTable, "engine_map": EngineMap, "generator_map": GeneratorMap}


def bilinear(x_axis: np.ndarray, y_axis: np.ndarray, grid: np.ndarray, x, y) -> np.ndarray:
    """Bilinear interpolation of ``grid`` (len(x_axis), len(y_axis)) at points ``(x, y)``; NaN outside the axes.

    Parameters
    ----------
    x_axis, y_axis : (nx,), (ny,) strictly increasing
    grid : (nx, ny)
    x, y : array_like, broadcast together

    Returns
    -------
    ndarray of the broadcast shape
    """
    x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
    inside = (x >= x_axis[0]) & (x <= x_axis[-1]) & (y >= y_axis[0]) & (y <= y_axis[-1])
    i = np.clip(np.searchsorted(x_axis, x, side="right") - 1, 0, x_axis.size - 2)
    j = np.clip(np.searchsorted(y_axis, y, side="right") - 1, 0, y_axis.size - 2)
    tx = (x - x_axis[i]) / (x_axis[i + 1] - x_axis[i])
    ty = (y - y_axis[j]) / (y_axis[j + 1] - y_axis[j])
    v = ((1 - tx) * (1 - ty) * grid[i, j] + tx * (1 - ty) * grid[i + 1, j]
         + (1 - tx) * ty * grid[i, j + 1] + tx * ty * grid[i + 1, j + 1])
    return np.where(inside, v, np.nan)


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
    ws = np.asarray(engine.speed_rad_per_s)
    ts = np.asarray(engine.torque_N_m)
    fuel = np.asarray(engine.fuel_rate_kg_per_s)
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


# --- reading maps from files ------------------------------------------------------------------------------------

def _read_csv(path: Path) -> dict[str, np.ndarray]:
    import csv
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = [r for r in csv.reader(fh) if r and not r[0].lstrip().startswith("#")]
    except FileNotFoundError:
        raise InputError(f"{path}: map file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read map file ({exc})") from None
    if len(rows) < 3:
        raise InputError(f"{path}: a map CSV needs a header row and at least 2 data rows")
    header = [h.strip() for h in rows[0]]
    cols: dict[str, list[float]] = {h: [] for h in header}
    for n, r in enumerate(rows[1:], start=2):
        if len(r) != len(header):
            raise InputError(f"{path}: row {n} has {len(r)} fields, the header {len(header)}")
        for h, x in zip(header, r):
            try:
                cols[h].append(float(x))
            except ValueError:
                raise InputError(f"{path}: row {n}, column {h!r}: {x!r} is not a number") from None
    return {h: np.asarray(v) for h, v in cols.items()}


def _read_mat(path: Path) -> dict[str, np.ndarray]:
    from scipy.io import loadmat
    try:
        raw = loadmat(path)
    except FileNotFoundError:
        raise InputError(f"{path}: map file not found") from None
    except Exception as exc:                         # scipy raises several types for a damaged file
        raise InputError(f"{path}: cannot read MATLAB file ({type(exc).__name__}: {exc})") from None
    out = {}
    for k, v in raw.items():
        if k.startswith("__"):
            continue
        try:
            out[k] = np.asarray(v, float)
        except (TypeError, ValueError):
            raise InputError(f"{path}: variable {k!r} is not a numeric array (a struct or cell?)") from None
    return out


def _si(cols: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    out = {}
    for name, v in cols.items():
        key, factor = _ALIASES.get(name, (name, 1.0))
        out[key] = v * factor
    return out


def _from_long_format(cols: dict[str, np.ndarray], record: type, path: Path) -> dict[str, Any]:
    """Columns of a long-format CSV -> the record's keys (axes, 2-D grids, per-speed curves)."""
    names = [f.name for f in dataclasses.fields(record)]
    if record is FuelTable:
        order = np.argsort(cols.get("electrical_power_W", np.zeros(0)), kind="stable")
        return {k: cols[k][order].tolist() for k in names if k in cols}
    if "speed_rad_per_s" not in cols or "torque_N_m" not in cols:
        raise InputError(f"{path}: a map CSV needs the columns speed_rad_per_s (or speed_rpm) and torque_N_m")
    w_all, t_all = cols["speed_rad_per_s"], cols["torque_N_m"]
    w, iw = np.unique(w_all, return_inverse=True)
    t, it = np.unique(t_all, return_inverse=True)
    if w_all.size != w.size * t.size or np.unique(iw * t.size + it).size != w_all.size:
        raise InputError(f"{path}: {w_all.size} rows are not a full grid of {w.size} speeds x {t.size} torques "
                         f"(one row per speed and torque)")
    out: dict[str, Any] = {"speed_rad_per_s": w.tolist(), "torque_N_m": t.tolist()}
    for k in names:
        if k in out or k not in cols:
            continue
        v = cols[k]
        if k == "torque_max_N_m":                   # one value per speed, repeated on each of its rows
            per = np.full(w.size, np.nan)
            per[iw] = v
            if not np.allclose(np.bincount(iw, v) / np.bincount(iw), per):
                raise InputError(f"{path}: column torque_max_N_m differs between rows of one speed")
            out[k] = per.tolist()
        elif k == "generator_efficiency":
            out[k] = float(v[0])
        else:
            g = np.empty((w.size, t.size))
            g[iw, it] = v
            out[k] = g.tolist()
    return out


def _from_mat(cols: dict[str, np.ndarray], record: type, path: Path) -> dict[str, Any]:
    out: dict[str, Any] = {}
    names = [f.name for f in dataclasses.fields(record)]
    for k in names:
        if k not in cols:
            continue
        v = cols[k]
        if k == "generator_efficiency":
            out[k] = float(v.ravel()[0])
        elif v.ndim == 2 and 1 in v.shape:
            out[k] = v.ravel().tolist()
        else:
            out[k] = v.tolist()
    if "speed_rad_per_s" in out and "torque_N_m" in out:
        shape = (len(out["speed_rad_per_s"]), len(out["torque_N_m"]))
        for k in ("fuel_rate_kg_per_s", "efficiency"):
            g = np.asarray(out.get(k, []), float)
            if g.ndim == 2 and g.shape != shape and g.T.shape == shape:
                out[k] = g.T.tolist()                # stored (torques, speeds): MATLAB's meshgrid habit
    return out


def inline_map_files(primary_source: dict, base_dir: Path, where: str) -> dict:
    """``[primary_source]`` with each map sub-table's ``file = ...`` replaced by the file's arrays.

    Parameters
    ----------
    primary_source : dict
        The parsed ``[primary_source]`` table of one parameter file.
    base_dir : Path
        The parameter file's folder (a relative ``file`` is taken from there).
    where : str
        Location for messages.
    """
    out = dict(primary_source)
    for name, record in MAP_TABLES.items():
        table = out.get(name)
        if not isinstance(table, dict) or "file" not in table:
            continue
        table = dict(table)
        ref = table.pop("file")
        if not isinstance(ref, str) or not ref:
            raise InputError(f"{where}: [primary_source.{name}] file = {ref!r}: allowed the path of a .csv or .mat file")
        path = base_dir / ref
        if path.suffix.lower() == ".csv":
            values = _from_long_format(_si(_read_csv(path)), record, path)
        elif path.suffix.lower() == ".mat":
            values = _from_mat(_si(_read_mat(path)), record, path)
        else:
            raise InputError(f"{where}: [primary_source.{name}] file = {ref!r}: allowed a .csv or .mat file")
        both = sorted(set(values) & set(table))
        if both:
            raise InputError(f"{where}: [primary_source.{name}] {both[0]!r} is both in {ref} and in the table; "
                             f"allowed one of the two")
        missing = [f.name for f in dataclasses.fields(record)
                   if f.default is dataclasses.MISSING and f.name not in values and f.name not in table]
        if missing:
            raise InputError(f"{path}: no column or variable {missing[0]!r} for [primary_source.{name}]")
        out[name] = {**values, **table}
    return out
