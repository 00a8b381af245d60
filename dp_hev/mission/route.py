"""Roads: centre-line loading (CSV, GPX, GeoJSON), projection, arc-length resampling and curvature.

A :class:`Route` is the road as the DP sees it: distance samples ``s`` (uniform spacing), the smoothed
centre line ``x, y`` in a local metric frame, the curvature ``Theta(s)`` and the grade ``sin(gamma)``.

Curvature (docs/model.md §1): the raw centre line is resampled by arc length at ``spacing_m``; x(s) and y(s)
are smoothed with a Gaussian kernel of standard deviation ``smoothing_m`` in distance (drivers cut sharp
corners; this also removes the digitisation noise of map coordinates); the curvature is
``Theta = x' y'' - y' x''`` of the smoothed, arc-length-parametrised curve (its magnitude equals
``sqrt(x''^2 + y''^2)``), and is finally limited to ``|Theta| <= curvature_max_per_m``.

Elevation (docs/model.md §1, grade extension) is smoothed on its own length scale ``elevation_smoothing_m``
(receiver elevation is noisy over metres while road grades change over hundreds of metres, so one
smoothing length cannot serve both): ``z(s)`` is filtered with a Gaussian of that standard deviation
and ``sin(gamma) = z' / sqrt(1 + z'^2)``. Nothing is clipped silently: a grade above
:data:`GRADE_PLAUSIBLE` after smoothing, or many curvature points at the limit, become warnings on the
:class:`Route` (``warnings``) that the scenario loader and the CLI report.

Real files are tidied on loading: consecutive points closer than :data:`DUPLICATE_POINT_M` are dropped
(receivers repeat a fix at standstill), GPX tracks and segments are joined in file order with empty
ones skipped (or one chosen with ``track``), and the counts are kept for ``dp-hev info``.

Geographic coordinates are projected to a local east-north tangent plane at the first point with the
WGS84 meridional and prime-vertical radii of curvature (error well below 1e-4 relative over tens of km).
"""

from __future__ import annotations

import csv
import json
import math
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError

__all__ = [
    "Route", "Centreline", "RouteWarning", "GRADE_PLAUSIBLE", "DUPLICATE_POINT_M", "ELEVATION_SMOOTHING_M",
    "CLIPPED_CURVATURE_WARN_FRACTION", "load_centreline", "straight_centreline", "build_route", "project_lat_lon",
    "unproject_lat_lon", "write_gpx", "write_geojson", "warn_route", "route_points",
]

_WGS84_A = 6378137.0
_WGS84_E2 = 6.69437999014e-3

#: Consecutive points closer than this (m) are one point (a repeated fix), dropped on loading.
DUPLICATE_POINT_M = 0.01
#: A road grade above this after smoothing is implausible for a public road driven by car (the steepest
#: main roads are ~12-15 %): kept, but reported as a warning (usually elevation noise; raise
#: ``elevation_smoothing_m``).
GRADE_PLAUSIBLE = 0.15
#: Default standard deviation (m) of the elevation smoothing. Chosen by measurement on the synthetic receiver
#: track of ``tests/mission/gps_track.py`` (a fix every 8 m, 3 m white elevation noise plus a 3 m wander, a 4 %
#: climb with 300 m vertical curves; no real track with receiver elevation is available offline), over 5 noise
#: draws, |grade error| 99th percentile: 23.7 % at 10 m (the 0.2 value), 6.7 % at 25 m, 2.4 % at 50 m, 1.8 % at
#: 75 m, 1.75 % at 100 m (the wander's own slope remains), while the noise-free road's grade is bent by at most
#: 0.05 / 0.13 / 0.27 / 0.40 / 0.53 % at its vertical curves: 50 m takes most of the gain for little bias.
ELEVATION_SMOOTHING_M = 50.0
#: Warn when more than this fraction of the route's samples had their curvature clipped at the limit.
CLIPPED_CURVATURE_WARN_FRACTION = 0.01


class RouteWarning(UserWarning):
    """A route that loads but looks suspicious (clipped curvature, implausible grade)."""


@dataclass(frozen=True)
class Centreline:
    """A raw road centre line: metric coordinates (m) in a local frame, elevation (m) or None.

    Attributes
    ----------
    x_m, y_m : ndarray, shape (n,)
    elevation_m : ndarray, shape (n,), or None
    origin_lat_lon : (lat, lon) in degrees of the local frame's origin, or None for metric input.
    dropped_points : int
        Repeated points dropped on loading.
    parts_joined : int
        GPX tracks/segments joined into this line (1 for other formats).
    """
    x_m: np.ndarray
    y_m: np.ndarray
    elevation_m: np.ndarray | None = None
    origin_lat_lon: tuple[float, float] | None = None
    dropped_points: int = 0
    parts_joined: int = 1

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
    curvature_limit_per_m, smoothing_m, elevation_smoothing_m : float
        The limit and the two smoothing lengths used.
    elevation_m : ndarray, shape (n,), or None
        Smoothed elevation (None without elevation data).
    clipped_curvature_points : int
        Samples whose curvature was clipped at the limit.
    dropped_points, parts_joined : int
        From the :class:`Centreline`.
    warnings : tuple of str
        What looked suspicious (reported by the scenario loader and ``dp-hev info``).
    """
    s_m: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    curvature_per_m: np.ndarray
    sin_grade: np.ndarray
    curvature_limit_per_m: float
    smoothing_m: float
    elevation_smoothing_m: float = ELEVATION_SMOOTHING_M
    elevation_m: np.ndarray | None = None
    clipped_curvature_points: int = 0
    dropped_points: int = 0
    parts_joined: int = 1
    warnings: tuple[str, ...] = ()

    @property
    def length_m(self) -> float:
        return float(self.s_m[-1])

    @property
    def max_curvature_per_m(self) -> float:
        return float(np.max(np.abs(self.curvature_per_m)))

    def grade_stats(self) -> dict:
        """Grade and elevation facts (``dp-hev info``): max |grade|, 1st/99th percentile, elevation gain."""
        g = self.sin_grade / np.sqrt(1.0 - np.minimum(self.sin_grade ** 2, 0.99))    # tan(gamma), the "grade"
        gain = float(np.sum(np.maximum(np.diff(self.elevation_m), 0.0))) if self.elevation_m is not None else 0.0
        return {
            "grade_max": float(np.max(np.abs(g))), "grade_p01": float(np.percentile(g, 1)),
            "grade_p99": float(np.percentile(g, 99)), "elevation_gain_m": gain,
            "has_elevation": self.elevation_m is not None,
        }

    def segment_max_abs_curvature(self, edges_m: np.ndarray) -> np.ndarray:
        """Max ``|Theta|`` over each interval ``[edges[k], edges[k+1]]``, shape (len(edges)-1,)."""
        return _segment_reduce(self.s_m, np.abs(self.curvature_per_m), edges_m, np.max)

    def curvature_profile(self, edges_m: np.ndarray, n_sub: int) -> np.ndarray:
        """(K, n_sub + 1): ``|Theta|`` bounds at ``n_sub + 1`` equally spaced points of each stage.

        Each stage is split into ``n_sub`` equal sub-intervals; a point carries the largest ``|Theta|`` of the
        sub-intervals it bounds (the route samples inside them and the interpolated values at their ends). A
        constraint that is convex along the sub-interval, checked at its two points with these bounds, then holds
        all along it (:func:`dp_hev.dp.stage_tables.stage_kinematics`). ``n_sub = 1`` gives the stage's largest
        ``|Theta|`` at both ends.
        """
        edges = np.asarray(edges_m, float)
        K = edges.size - 1
        t = np.linspace(0.0, 1.0, n_sub + 1)
        sub = (edges[:-1, None] + np.diff(edges)[:, None] * t[None, :-1]).reshape(-1)
        sub = np.concatenate([sub, edges[-1:]])
        vals = np.abs(self.curvature_per_m)
        at_ends = np.interp(sub, self.s_m, vals)
        first = np.searchsorted(self.s_m, sub, side="left")
        # the largest sample in [sub_j, sub_{j+1}) (a sample on the last point is its interpolated value); empty
        # ranges contribute nothing
        inner = np.maximum.reduceat(vals, np.minimum(first, vals.size - 1))
        inner = np.where(first[1:] > first[:-1], inner[:-1], 0.0)
        m = np.maximum(np.maximum(at_ends[:-1], at_ends[1:]), inner).reshape(K, n_sub)
        out = np.empty((K, n_sub + 1))
        out[:, 0], out[:, -1] = m[:, 0], m[:, -1]
        out[:, 1:-1] = np.maximum(m[:, :-1], m[:, 1:])
        return out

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


def _gpx_point(path, el):
    try:
        lat, lon = float(el.attrib["lat"]), float(el.attrib["lon"])
    except (KeyError, ValueError):
        raise InputError(f"{path}: GPX point without valid lat/lon attributes") from None
    e = [c for c in el if _strip_ns(c.tag) == "ele"]
    try:
        ele = float(e[0].text) if e and e[0].text and e[0].text.strip() else math.nan
    except ValueError:
        raise InputError(f"{path}: GPX <ele> {e[0].text.strip()!r} is not a number") from None
    return lat, lon, ele


def _load_gpx(path: Path, track: int | None = None) -> Centreline:
    """GPX tracks (``trk``/``trkseg``/``trkpt``) joined in file order, empty ones skipped; or a route (``rtept``).

    ``track``: 0-based index of the one ``trk`` to use (counting every ``trk`` in the file).
    """
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise InputError(f"{path}: malformed GPX ({exc})") from None
    tracks = [el for el in root.iter() if _strip_ns(el.tag) == "trk"]
    if track is not None:
        if not 0 <= track < len(tracks):
            raise InputError(f"{path}: track = {track}: the file holds {len(tracks)} tracks; allowed 0 to "
                             f"{len(tracks) - 1}" if tracks else f"{path}: track = {track}: the file holds no tracks")
        tracks = [tracks[track]]
    parts = []
    for trk in tracks:
        segs = [el for el in trk if _strip_ns(el.tag) == "trkseg"]
        for seg in segs:
            pts = [_gpx_point(path, el) for el in seg if _strip_ns(el.tag) == "trkpt"]
            if pts:
                parts.append(pts)
    if track is not None and not parts:
        raise InputError(f"{path}: track = {track} holds no track points; choose another track")
    if not parts:
        pts = [_gpx_point(path, el) for el in root.iter() if _strip_ns(el.tag) == "rtept"]
        if pts:
            parts.append(pts)
    if not parts:
        raise InputError(f"{path}: GPX holds no track points (trkpt) or route points (rtept)")
    pts = np.array([p for part in parts for p in part], float)
    line = _geographic(path, pts[:, 0], pts[:, 1], pts[:, 2])
    return Centreline(line.x_m, line.y_m, line.elevation_m, line.origin_lat_lon, parts_joined=len(parts))


def _geographic(path, lat, lon, ele) -> Centreline:
    if not (np.all(np.isfinite(lat)) and np.all(np.abs(lat) <= 90)):
        raise InputError(f"{path}: latitude outside [-90, 90] or not a number")
    if not (np.all(np.isfinite(lon)) and np.all(np.abs(lon) <= 180)):
        raise InputError(f"{path}: longitude outside [-180, 180] or not a number")
    x, y, origin = project_lat_lon(lat, lon)
    return Centreline(x, y, _fill_elevation(x, y, ele), origin)


def _fill_elevation(x, y, ele):
    """Elevation with missing values (NaN) filled by interpolation in distance; None when fewer than two exist."""
    if ele is None:
        return None
    ele = np.asarray(ele, float)
    ok = np.isfinite(ele)
    if ok.sum() < 2:
        return None
    if ok.all():
        return ele
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    return np.interp(s, s[ok], ele[ok])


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


def route_points(path: str | Path) -> list[dict]:
    """The point features of a route GeoJSON (signals, stop signs, ... as written by ``dp-hev route``).

    Returns a list of ``{"kind", "distance_m", "source", "lat", "lon"}``, in order of distance; points
    without a ``kind`` or ``distance_m`` property are skipped.
    """
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise InputError(f"{path}: cannot read the route's points ({exc})") from None
    out = []
    for f in doc.get("features", []) if isinstance(doc, dict) else []:
        geom, props = (f.get("geometry") or {}), (f.get("properties") or {})
        if geom.get("type") != "Point" or "kind" not in props or "distance_m" not in props:
            continue
        lon, lat = geom["coordinates"][:2]
        out.append({"kind": str(props["kind"]), "distance_m": float(props["distance_m"]),
                    "source": str(props.get("source", "")), "lat": float(lat), "lon": float(lon)})
    return sorted(out, key=lambda pt: pt["distance_m"])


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
        return Centreline(x, y, _fill_elevation(x, y, ele), None)
    lat, lon = column("lat", "latitude"), column("lon", "lng", "longitude")
    if lat is not None and lon is not None:
        return _geographic(path, lat, lon, ele)
    raise InputError(f"{path}: CSV needs columns x_m,y_m or lat,lon (found {', '.join(cols)})")


def load_centreline(path: str | Path, track: int | None = None) -> Centreline:
    """Load a road centre line from ``.csv``, ``.gpx`` or ``.geojson``/``.json``.

    Repeated points (closer than :data:`DUPLICATE_POINT_M`) are dropped and counted. ``track`` chooses one
    GPX ``trk`` (0-based); by default all non-empty tracks and segments are joined in file order.
    """
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: route file not found")
    suffix = path.suffix.lower()
    if track is not None and suffix != ".gpx":
        raise InputError(f"{path}: track = {track}: only GPX files hold several tracks")
    if suffix == ".gpx":
        line = _load_gpx(path, track)
    elif suffix in (".geojson", ".json"):
        line = _load_geojson(path)
    elif suffix == ".csv":
        line = _load_csv(path)
    else:
        raise InputError(f"{path}: unknown route format {suffix!r}; allowed .csv, .gpx, .geojson")
    line = _drop_repeated(path, line)
    if len(line.x_m) < 3:
        raise InputError(f"{path}: route has {len(line.x_m)} distinct points; at least 3 are needed")
    return line


def _drop_repeated(path, line: Centreline) -> Centreline:
    """Drop points closer than :data:`DUPLICATE_POINT_M` to the last kept one (and check for NaN)."""
    x, y = line.x_m, line.y_m
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise InputError(f"{path}: route coordinates contain NaN or infinite values")
    keep = np.ones(x.size, bool)
    last = 0
    for i in range(1, x.size):   # against the last *kept* point, so a slow creep of tiny steps is not lost
        if math.hypot(x[i] - x[last], y[i] - y[last]) < DUPLICATE_POINT_M:
            keep[i] = False
        else:
            last = i
    if keep.all():
        return line
    ele = None if line.elevation_m is None else line.elevation_m[keep]
    return Centreline(x[keep], y[keep], ele, line.origin_lat_lon, int((~keep).sum()), line.parts_joined)


#: The shortest route a mission may have, m.
MIN_ROUTE_LENGTH_M = 10.0


def straight_centreline(length_m: float) -> Centreline:
    """A straight road of ``length_m`` along x."""
    n = max(3, int(round(length_m)) + 1)
    return Centreline(np.linspace(0.0, length_m, n), np.zeros(n), None, None)


def build_route(line: Centreline, spacing_m: float = 1.0, smoothing_m: float = 5.0,
                curvature_limit_per_m: float = 0.1, elevation_smoothing_m: float = ELEVATION_SMOOTHING_M) -> Route:
    """Resample by arc length, smooth, and compute curvature and grade (see the module docstring).

    Parameters
    ----------
    line : Centreline
    spacing_m : float
        Resampling step in distance, m.
    smoothing_m : float
        Standard deviation of the Gaussian smoothing of the centre line in distance, m (0 disables it).
    curvature_limit_per_m : float
        ``|Theta|`` limit applied after smoothing.
    elevation_smoothing_m : float
        Standard deviation of the Gaussian smoothing of the elevation in distance, m (0 disables it).
    """
    from scipy.ndimage import gaussian_filter1d   # here: SciPy costs 0.3 s to import, and only routes need it
    seg = np.hypot(np.diff(line.x_m), np.diff(line.y_m))
    s_raw = np.concatenate([[0.0], np.cumsum(seg)])
    length = s_raw[-1]
    if not length >= MIN_ROUTE_LENGTH_M:
        # (a shorter one has no room for a launch and a stop, and its smoothing kernel would span millions of samples)
        raise InputError(f"the route is {length:.3g} m long: allowed at least {MIN_ROUTE_LENGTH_M:g} m")
    n = max(3, int(math.ceil(length / spacing_m)) + 1)
    s = np.linspace(0.0, length, n)
    h = s[1] - s[0]
    x = np.interp(s, s_raw, line.x_m)
    y = np.interp(s, s_raw, line.y_m)
    if smoothing_m > 0:
        # 'nearest' keeps the end points where they are; curvature there is biased (documented).
        xs = gaussian_filter1d(x, smoothing_m / h, mode="nearest")
        ys = gaussian_filter1d(y, smoothing_m / h, mode="nearest")
    else:
        xs, ys = x, y
    dx, dy = np.gradient(xs, h), np.gradient(ys, h)
    ddx, ddy = np.gradient(dx, h), np.gradient(dy, h)
    speed = np.hypot(dx, dy)
    speed = np.where(speed > 1e-9, speed, 1e-9)
    theta_raw = (dx * ddy - dy * ddx) / speed ** 3
    clipped = int(np.count_nonzero(np.abs(theta_raw) > curvature_limit_per_m))
    theta = np.clip(theta_raw, -curvature_limit_per_m, curvature_limit_per_m)
    notes = []
    if clipped > CLIPPED_CURVATURE_WARN_FRACTION * n:
        worst = int(np.argmax(np.abs(theta_raw)))
        notes.append(f"curvature clipped at its limit {curvature_limit_per_m:g} 1/m at {clipped} of {n} samples "
                     f"({clipped / n:.1%}; sharpest {abs(theta_raw[worst]):.3f} 1/m at {s[worst]:.0f} m): a noisy or "
                     f"kinked centre line; raise [route] smoothing_m")
    z = None
    if line.elevation_m is not None:
        z = np.interp(s, s_raw, line.elevation_m)
        if elevation_smoothing_m > 0:
            z = gaussian_filter1d(z, elevation_smoothing_m / h, mode="nearest")
        slope = np.gradient(z, h)                      # tan(gamma) over the horizontal arc length
        sin_grade = slope / np.sqrt(1.0 + slope ** 2)
        worst = int(np.argmax(np.abs(slope)))
        if abs(slope[worst]) > GRADE_PLAUSIBLE:
            above = int(np.count_nonzero(np.abs(slope) > GRADE_PLAUSIBLE))
            notes.append(f"grade {slope[worst]:+.1%} at {s[worst]:.0f} m ({above} samples above the plausible "
                         f"{GRADE_PLAUSIBLE:.0%}) after smoothing the elevation over {elevation_smoothing_m:g} m: "
                         f"noisy receiver elevation? raise [route] elevation_smoothing_m")
    else:
        sin_grade = np.zeros(n)
    return Route(s, xs, ys, theta, sin_grade, curvature_limit_per_m, smoothing_m, elevation_smoothing_m, z,
                 clipped, line.dropped_points, line.parts_joined, tuple(notes))


def warn_route(route: Route, where: str) -> None:
    """Issue the route's :attr:`Route.warnings` as :class:`RouteWarning`."""
    for note in route.warnings:
        warnings.warn(f"{where}: {note}", RouteWarning, stacklevel=3)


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
