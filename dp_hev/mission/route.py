"""Roads: centre-line loading (CSV, GPX, GeoJSON), projection, arc-length resampling and curvature.

A :class:`Route` is the road as the DP sees it: distance samples ``s`` (uniform spacing), the smoothed
centre line ``x, y`` in a local metric frame, the curvature ``Theta(s)`` and the grade ``sin(gamma)``.

Curvature (MODEL.md §1): the raw centre line is resampled by arc length at ``spacing_m``; x(s) and y(s)
are smoothed with a Gaussian kernel of standard deviation ``smoothing_m`` in distance (drivers cut sharp
corners; this also removes the digitisation noise of map coordinates); the curvature is
``Theta = x' y'' - y' x''`` of the smoothed, arc-length-parametrised curve (its magnitude equals
``sqrt(x''^2 + y''^2)``), and is finally limited to ``|Theta| <= curvature_max_per_m``.

Geographic coordinates are projected to a local east-north tangent plane at the first point with the
WGS84 meridional and prime-vertical radii of curvature (error well below 1e-4 relative over tens of km).
"""

from __future__ import annotations

import csv
import json
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.ndimage import gaussian_filter1d

from ..errors import InputError

__all__ = [
    "Route", "Centreline", "load_centreline", "straight_centreline", "build_route", "project_lat_lon",
    "unproject_lat_lon", "write_gpx", "write_geojson",
]

_WGS84_A = 6378137.0
_WGS84_E2 = 6.69437999014e-3


@dataclass(frozen=True)
class Centreline:
    """A raw road centre line: metric coordinates (m) in a local frame, elevation (m) or None.

    Attributes
    ----------
    x_m, y_m : ndarray, shape (n,)
    elevation_m : ndarray, shape (n,), or None
    origin_lat_lon : (lat, lon) in degrees of the local frame's origin, or None for metric input.
    """
    x_m: np.ndarray
    y_m: np.ndarray
    elevation_m: np.ndarray | None = None
    origin_lat_lon: tuple[float, float] | None = None

    @property
    def length_m(self) -> float:
        return float(np.sum(np.hypot(np.diff(self.x_m), np.diff(self.y_m))))


@dataclass(frozen=True)
class Route:
    """A road resampled by arc length, as consumed by the DP.

    Attributes
    ----------
    s_m : ndarray, shape (n,)
        Distance samples, uniform spacing, ``s_m[0] = 0``, ``s_m[-1] = length_m``.
    x_m, y_m : ndarray, shape (n,)
        Smoothed centre line, m.
    curvature_per_m : ndarray, shape (n,)
        Signed curvature ``Theta(s)``, 1/m, limited to ``|Theta| <= curvature_limit_per_m``.
    sin_grade : ndarray, shape (n,)
        ``sin(gamma)`` of the road grade (0 on flat roads).
    """
    s_m: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    curvature_per_m: np.ndarray
    sin_grade: np.ndarray
    curvature_limit_per_m: float
    smoothing_m: float

    @property
    def length_m(self) -> float:
        return float(self.s_m[-1])

    @property
    def max_curvature_per_m(self) -> float:
        return float(np.max(np.abs(self.curvature_per_m)))

    def segment_max_abs_curvature(self, edges_m: np.ndarray) -> np.ndarray:
        """Max ``|Theta|`` over each interval ``[edges[k], edges[k+1]]``, shape (len(edges)-1,)."""
        return _segment_reduce(self.s_m, np.abs(self.curvature_per_m), edges_m, np.max)

    def segment_mean_sin_grade(self, edges_m: np.ndarray) -> np.ndarray:
        """Mean ``sin(gamma)`` over each interval (so the potential energy change is exact)."""
        z = np.concatenate([[0.0], np.cumsum(0.5 * (self.sin_grade[1:] + self.sin_grade[:-1]) * np.diff(self.s_m))])
        ze = np.interp(edges_m, self.s_m, z)
        return np.diff(ze) / np.diff(edges_m)


def _segment_reduce(s, values, edges, reduce):
    out = np.empty(len(edges) - 1)
    for k in range(len(edges) - 1):
        a, b = edges[k], edges[k + 1]
        inside = values[(s >= a) & (s <= b)]
        ends = np.interp([a, b], s, values)
        out[k] = reduce(np.concatenate([inside, ends]))
    return out


def project_lat_lon(lat_deg, lon_deg, origin=None):
    """Project geographic coordinates (degrees) to a local east-north plane (m) at ``origin``."""
    lat = np.asarray(lat_deg, float)
    lon = np.asarray(lon_deg, float)
    lat0, lon0 = (lat[0], lon[0]) if origin is None else origin
    phi = math.radians(lat0)
    w = math.sqrt(1 - _WGS84_E2 * math.sin(phi) ** 2)
    m_radius = _WGS84_A * (1 - _WGS84_E2) / w ** 3
    n_radius = _WGS84_A / w
    x = np.radians(lon - lon0) * n_radius * math.cos(phi)
    y = np.radians(lat - lat0) * m_radius
    return x, y, (float(lat0), float(lon0))


def unproject_lat_lon(x_m, y_m, origin):
    """Inverse of :func:`project_lat_lon`."""
    lat0, lon0 = origin
    phi = math.radians(lat0)
    w = math.sqrt(1 - _WGS84_E2 * math.sin(phi) ** 2)
    m_radius = _WGS84_A * (1 - _WGS84_E2) / w ** 3
    n_radius = _WGS84_A / w
    lat = lat0 + np.degrees(np.asarray(y_m) / m_radius)
    lon = lon0 + np.degrees(np.asarray(x_m) / (n_radius * math.cos(phi)))
    return lat, lon


def _strip_ns(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def _load_gpx(path: Path) -> Centreline:
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise InputError(f"{path}: malformed GPX ({exc})") from None
    pts = [el for el in root.iter() if _strip_ns(el.tag) == "trkpt"]
    if not pts:
        pts = [el for el in root.iter() if _strip_ns(el.tag) == "rtept"]
    if not pts:
        raise InputError(f"{path}: GPX holds no track points (trkpt) or route points (rtept)")
    lat, lon, ele = [], [], []
    for el in pts:
        try:
            lat.append(float(el.attrib["lat"]))
            lon.append(float(el.attrib["lon"]))
        except (KeyError, ValueError):
            raise InputError(f"{path}: GPX point without valid lat/lon attributes") from None
        e = [c for c in el if _strip_ns(c.tag) == "ele"]
        ele.append(float(e[0].text) if e and e[0].text else math.nan)
    return _geographic(path, np.array(lat), np.array(lon), np.array(ele))


def _geographic(path, lat, lon, ele) -> Centreline:
    if not (np.all(np.isfinite(lat)) and np.all(np.abs(lat) <= 90)):
        raise InputError(f"{path}: latitude outside [-90, 90] or not a number")
    if not (np.all(np.isfinite(lon)) and np.all(np.abs(lon) <= 180)):
        raise InputError(f"{path}: longitude outside [-180, 180] or not a number")
    x, y, origin = project_lat_lon(lat, lon)
    elevation = ele if ele is not None and np.all(np.isfinite(ele)) else None
    return Centreline(x, y, elevation, origin)


def _load_geojson(path: Path) -> Centreline:
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: malformed GeoJSON ({exc})") from None
    geom = doc
    if isinstance(doc, dict) and doc.get("type") == "FeatureCollection":
        lines = [f.get("geometry") for f in doc.get("features", [])
                 if isinstance(f, dict) and (f.get("geometry") or {}).get("type") == "LineString"]
        if len(lines) != 1:
            raise InputError(f"{path}: GeoJSON FeatureCollection must hold exactly one LineString (found {len(lines)})")
        geom = lines[0]
    elif isinstance(doc, dict) and doc.get("type") == "Feature":
        geom = doc.get("geometry")
    if not isinstance(geom, dict) or geom.get("type") != "LineString":
        raise InputError(f"{path}: GeoJSON must be a LineString (or a Feature/FeatureCollection of one)")
    coords = geom.get("coordinates")
    try:
        arr = np.array(coords, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{path}: GeoJSON coordinates are not a list of [lon, lat(, ele)] numbers") from None
    if arr.ndim != 2 or arr.shape[1] not in (2, 3):
        raise InputError(f"{path}: GeoJSON coordinates are not a list of [lon, lat(, ele)] numbers")
    ele = arr[:, 2] if arr.shape[1] == 3 else None
    return _geographic(path, arr[:, 1], arr[:, 0], ele)


def _load_csv(path: Path) -> Centreline:
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
    except csv.Error as exc:
        raise InputError(f"{path}: malformed CSV ({exc})") from None
    if not rows:
        raise InputError(f"{path}: CSV has no data rows")
    cols = {k.strip().lower(): k for k in rows[0] if k is not None}

    def column(*names):
        for n in names:
            if n in cols:
                try:
                    return np.array([float(r[cols[n]]) for r in rows])
                except (TypeError, ValueError):
                    raise InputError(f"{path}: CSV column {cols[n]!r} holds a non-number") from None
        return None

    ele = column("elevation_m", "ele", "elevation", "z_m")
    x, y = column("x_m", "x"), column("y_m", "y")
    if x is not None and y is not None:
        return Centreline(x, y, ele, None)
    lat, lon = column("lat", "latitude"), column("lon", "lng", "longitude")
    if lat is not None and lon is not None:
        return _geographic(path, lat, lon, ele)
    raise InputError(f"{path}: CSV needs columns x_m,y_m or lat,lon (found {', '.join(cols)})")


def load_centreline(path: str | Path) -> Centreline:
    """Load a road centre line from ``.csv``, ``.gpx`` or ``.geojson``/``.json``."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: route file not found")
    suffix = path.suffix.lower()
    if suffix == ".gpx":
        line = _load_gpx(path)
    elif suffix in (".geojson", ".json"):
        line = _load_geojson(path)
    elif suffix == ".csv":
        line = _load_csv(path)
    else:
        raise InputError(f"{path}: unknown route format {suffix!r}; allowed .csv, .gpx, .geojson")
    _check_points(path, line)
    return line


def _check_points(path, line: Centreline) -> None:
    x, y = line.x_m, line.y_m
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise InputError(f"{path}: route coordinates contain NaN or infinite values")
    step = np.hypot(np.diff(x), np.diff(y))
    dup = np.flatnonzero(step < 1e-3)
    if dup.size:
        raise InputError(f"{path}: duplicate consecutive route points at index {dup[0] + 1} "
                         f"(points closer than 1 mm); remove them")
    if len(x) < 3:
        raise InputError(f"{path}: route has {len(x)} distinct points; at least 3 are needed")


def straight_centreline(length_m: float) -> Centreline:
    """A straight road of ``length_m`` along x."""
    n = max(3, int(round(length_m)) + 1)
    return Centreline(np.linspace(0.0, length_m, n), np.zeros(n), None, None)


def build_route(line: Centreline, spacing_m: float = 1.0, smoothing_m: float = 5.0,
                curvature_limit_per_m: float = 0.1) -> Route:
    """Resample by arc length, smooth, and compute curvature and grade (see the module docstring).

    Parameters
    ----------
    line : Centreline
    spacing_m : float
        Resampling step in distance, m.
    smoothing_m : float
        Standard deviation of the Gaussian smoothing in distance, m (0 disables it).
    curvature_limit_per_m : float
        ``|Theta|`` limit applied after smoothing.
    """
    seg = np.hypot(np.diff(line.x_m), np.diff(line.y_m))
    s_raw = np.concatenate([[0.0], np.cumsum(seg)])
    length = s_raw[-1]
    n = max(3, int(math.ceil(length / spacing_m)) + 1)
    s = np.linspace(0.0, length, n)
    h = s[1] - s[0]
    x = np.interp(s, s_raw, line.x_m)
    y = np.interp(s, s_raw, line.y_m)
    if smoothing_m > 0:
        sigma = smoothing_m / h
        # 'nearest' keeps the end points where they are; curvature there is biased (documented).
        xs = gaussian_filter1d(x, sigma, mode="nearest")
        ys = gaussian_filter1d(y, sigma, mode="nearest")
    else:
        xs, ys = x, y
    dx, dy = np.gradient(xs, h), np.gradient(ys, h)
    ddx, ddy = np.gradient(dx, h), np.gradient(dy, h)
    speed = np.hypot(dx, dy)
    speed = np.where(speed > 1e-9, speed, 1e-9)
    theta = (dx * ddy - dy * ddx) / speed ** 3
    theta = np.clip(theta, -curvature_limit_per_m, curvature_limit_per_m)
    if line.elevation_m is not None:
        z = np.interp(s, s_raw, line.elevation_m)
        if smoothing_m > 0:
            z = gaussian_filter1d(z, max(sigma, 10.0 / h), mode="nearest")
        sin_grade = np.clip(np.gradient(z, h), -0.3, 0.3)
    else:
        sin_grade = np.zeros(n)
    return Route(s, xs, ys, theta, sin_grade, curvature_limit_per_m, smoothing_m)


def write_gpx(path: str | Path, lat, lon, elevation=None, name: str = "route") -> None:
    """Write a GPX 1.1 track."""
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             '<gpx version="1.1" creator="dp_hev" xmlns="http://www.topografix.com/GPX/1/1">',
             f"  <trk><name>{name}</name><trkseg>"]
    for i, (la, lo) in enumerate(zip(lat, lon)):
        ele = "" if elevation is None else f"<ele>{elevation[i]:.2f}</ele>"
        lines.append(f'    <trkpt lat="{la:.8f}" lon="{lo:.8f}">{ele}</trkpt>')
    lines += ["  </trkseg></trk>", "</gpx>", ""]
    Path(path).write_text("\n".join(lines), encoding="utf-8")


def write_geojson(path: str | Path, lat, lon, elevation=None) -> None:
    """Write a GeoJSON LineString Feature."""
    coords = [[float(lo), float(la)] + ([float(elevation[i])] if elevation is not None else [])
              for i, (la, lo) in enumerate(zip(lat, lon))]
    doc = {"type": "Feature", "properties": {}, "geometry": {"type": "LineString", "coordinates": coords}}
    Path(path).write_text(json.dumps(doc), encoding="utf-8")
