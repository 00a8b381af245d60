"""Maps as data: the checks every map shares, bilinear interpolation, and reading maps from CSV or MATLAB files.

The engine-generator's maps (:mod:`dp_hev.model.fuel_maps`) and the traction motor's
(:mod:`dp_hev.model.traction_maps`) are given the same way: inline in the parameter file, or in a file beside
it (``file = "NAME.csv"`` or ``"NAME.mat"``). A CSV is in long format, one row per map node, its columns named
as the keys (``speed_rpm``, ``fuel_rate_g_per_s``, ``electrical_power_kW`` and ``loss_kW`` are converted; a key
given per speed, such as ``torque_max_N_m``, is repeated on each of that speed's rows); a MATLAB file holds
variables named as the keys, 2-D ones shaped (speeds, torques) or the transpose. :func:`inline_map_files`
replaces the ``file`` key by the arrays when the parameter file is read, so a store records the maps themselves.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import FieldError, InputError

__all__ = ["checked_vector", "checked_grid", "speed_torque_map", "short_value", "bilinear", "inline_map_files",
           "write_map_csv", "PER_SPEED_KEYS", "GRID_KEYS"]

#: column / variable names accepted in a map file besides the keys, with the factor to the key's SI unit
_ALIASES = {
    "speed_rpm": ("speed_rad_per_s", math.pi / 30.0),
    "fuel_rate_g_per_s": ("fuel_rate_kg_per_s", 1e-3),
    "electrical_power_kW": ("electrical_power_W", 1e3),
    "loss_kW": ("loss_W", 1e3),
    "fuel_rate_zero_torque_g_per_s": ("fuel_rate_zero_torque_kg_per_s", 1e-3),
}

#: keys given once per map speed (repeated on each of that speed's rows of a long-format CSV)
PER_SPEED_KEYS = ("torque_max_N_m", "torque_min_N_m", "fuel_rate_zero_torque_kg_per_s")
#: keys that are 2-D grids over (speeds, torques)
GRID_KEYS = ("fuel_rate_kg_per_s", "efficiency", "loss_W", "bsfc_g_per_kWh")


def checked_vector(name: str, value, *, increasing: bool = False, lo: float | None = None) -> np.ndarray:
    a = np.asarray(value, float)
    if a.ndim != 1 or a.size < 2:
        raise FieldError(name, short_value(value), "a list of at least 2 numbers")
    if not np.all(np.isfinite(a)):
        raise FieldError(name, short_value(value), "finite numbers")
    if increasing and not np.all(np.diff(a) > 0):
        k = int(np.argmin(np.diff(a) > 0))
        raise FieldError(name, short_value(value), f"strictly increasing values (entry {k + 1} = {a[k + 1]:g} "
                                              f"follows {a[k]:g})")
    if lo is not None and a.min() < lo:
        raise FieldError(name, short_value(value), f"values >= {lo:g} (found {a.min():g})")
    return a


def checked_grid(name: str, value) -> np.ndarray:
    """A 2-D array of floats from rows of numbers; rows of unequal length are a one-line error."""
    try:
        a = np.asarray(value, float)
    except (TypeError, ValueError):
        raise FieldError(name, "rows of unequal length", "a list of rows of equal length (speeds x torques)") from None
    if a.ndim != 2:
        raise FieldError(name, f"an array of {a.ndim} dimension(s)", "a list of rows (speeds x torques)")
    return a


def speed_torque_map(speeds, torques, name: str, values) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The axes and the grid of a map over speed x torque, checked: increasing axes, a (speeds, torques) grid."""
    w = checked_vector("speed_rad_per_s", speeds, increasing=True, lo=0.0)
    t = checked_vector("torque_N_m", torques, increasing=True)
    g = checked_grid(name, values)
    if g.shape != (w.size, t.size):
        raise FieldError(name, f"an array of shape {g.shape}", f"shape (speeds, torques) = ({w.size}, {t.size})")
    return w, t, g


def short_value(value) -> str:
    """A value for a message: a long list shortened (the message stays one line)."""
    a = np.asarray(value, dtype=object).ravel()
    return [float(x) if isinstance(x, (int, float)) else x for x in a] if a.size <= 6 else \
        f"[{a[0]}, {a[1]}, ..., {a[-1]}] ({a.size} values)"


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
    if "torque_N_m" not in names:                 # a 1-D table (a fuel line): sorted by its first column
        order = np.argsort(cols.get(names[0], np.zeros(0)), kind="stable")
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
        if k in PER_SPEED_KEYS:                     # one value per speed, repeated on each of its rows
            per = np.full(w.size, np.nan)
            per[iw] = v
            if not np.allclose(np.bincount(iw, v) / np.bincount(iw), per):
                raise InputError(f"{path}: column {k} differs between rows of one speed")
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
        for k in GRID_KEYS:
            g = np.asarray(out.get(k, []), float)
            if g.ndim == 2 and g.shape != shape and g.T.shape == shape:
                out[k] = g.T.tolist()                # stored (torques, speeds): MATLAB's meshgrid habit
    return out


def inline_map_files(section: dict, base_dir: Path, where: str, section_name: str,
                     records: dict[str, type]) -> dict:
    """A parameter section with each map sub-table's ``file = ...`` replaced by the file's arrays.

    Parameters
    ----------
    section : dict
        The parsed section of one parameter file (``[primary_source]``, ``[motor]``).
    base_dir : Path
        The parameter file's folder (a relative ``file`` is taken from there).
    where : str
        Location for messages.
    section_name : str
        The section's name, for messages.
    records : dict
        The section's map sub-tables: name -> the record they become.
    """
    out = dict(section)
    for name, record in records.items():
        table = out.get(name)
        if not isinstance(table, dict) or "file" not in table:
            continue
        table = dict(table)
        ref = table.pop("file")
        if not isinstance(ref, str) or not ref:
            raise InputError(f"{where}: [{section_name}.{name}] file = {ref!r}: allowed the path of a .csv or .mat file")
        path = base_dir / ref
        if path.suffix.lower() == ".csv":
            values = _from_long_format(_si(_read_csv(path)), record, path)
        elif path.suffix.lower() == ".mat":
            values = _from_mat(_si(_read_mat(path)), record, path)
        else:
            raise InputError(f"{where}: [{section_name}.{name}] file = {ref!r}: allowed a .csv or .mat file")
        both = sorted(set(values) & set(table))
        if both:
            raise InputError(f"{where}: [{section_name}.{name}] {both[0]!r} is both in {ref} and in the table; "
                             f"allowed one of the two")
        required = [f.name for f in dataclasses.fields(record) if f.default is dataclasses.MISSING]
        missing = [k for k in required if k not in values and k not in table]
        if missing:
            raise InputError(f"{path}: no column or variable {missing[0]!r} for [{section_name}.{name}]")
        out[name] = {**values, **table}
    return out


def write_map_csv(record, path: Path, digits: int = 10) -> Path:
    """Write a speed x torque map record as the long-format CSV :func:`inline_map_files` reads: one row per node
    (columns ``speed_rad_per_s``, ``torque_N_m``, the per-speed keys repeated, the grids), ``digits`` significant
    digits. Written to a temporary file and renamed, so an existing file is replaced whole or not at all."""
    path = Path(path)
    w = np.asarray(record.speed_rad_per_s, float)
    t = np.asarray(record.torque_N_m, float)
    cols: dict[str, np.ndarray] = {"speed_rad_per_s": np.repeat(w, t.size), "torque_N_m": np.tile(t, w.size)}
    for f in dataclasses.fields(record):
        v = getattr(record, f.name)
        if v is None or f.name in cols:
            continue
        if f.name in PER_SPEED_KEYS:
            cols[f.name] = np.repeat(np.asarray(v, float), t.size)
        elif f.name in GRID_KEYS:
            cols[f.name] = np.asarray(v, float).ravel()
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", encoding="utf-8", newline="") as fh:
        fh.write(",".join(cols) + "\n")
        for row in zip(*cols.values()):
            fh.write(",".join(f"{x:.{digits}g}" for x in row) + "\n")
    tmp.replace(path)
    return path
