"""Drive missions: a road, its speed limit, a trip time, a transmission (docs/model.md §2).

A scenario is a TOML file in ``scenarios/`` (route files in ``scenarios/routes/``)::

    name = "rural-6.8km"
    parameters = "series-hev"          # shipped parameter set or path
    transmission = "cvt"               # "ft" or "cvt"
    average_speed_km_per_h = 65.0      # or: trip_time_s = 376.6 (one of the two)
    [route]
    file = "routes/rural-6.8km.gpx"    # or: straight_length_m = 1000.0
    declared_length_m = 6800.0         # optional: checked within 1 %
    smoothing_m = 5.0                  # Gaussian smoothing of the centre line (see dp_hev.mission.route)
    elevation_smoothing_m = 50.0       # Gaussian smoothing of the elevation, m (GPS tracks)
    track = 0                          # optional: one GPX trk (0-based); default: all joined in order
    [speed_limit]
    km_per_h = 80.0                    # default limit
    segments = [{start_m = 0.0, end_m = 500.0, km_per_h = 50.0, source = "osm:way/123"}]  # optional overrides
    [[stops]]                          # optional intermediate stops: reach v_min there and wait dwell_s
    distance_m = 1200.0
    dwell_s = 20.0

Instead of a ``[[stops]]`` list, ``stops = "signals"`` stops at every traffic signal and stop sign recorded in
the route file (a GeoJSON written by ``dp-hev route``), each for ``signal_dwell_s`` (default 0 s). The trip time
``T = L / v_ave`` includes the dwell times: the car drives in ``T - sum(dwell_s)``. ``trip_time_s = T`` may be given
instead of the average speed (``v_ave = L / T``, the route's length as measured).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import FieldError, InputError
from ..model.parameters import ParameterSet, load_parameters
from ..base.records import check_range, read_toml, record_from_table, reject_unknown
from ..base.resources import resolve_named_file
from .route import (ELEVATION_SMOOTHING_M, Route, build_route, load_centreline, route_points, straight_centreline,
                    warn_route)

__all__ = ["SpeedLimit", "RouteSpec", "Stop", "Scenario", "load_scenario", "TRANSMISSIONS", "STOP_KINDS"]

#: Point kinds of a route file that ``stops = "signals"`` stops at.
STOP_KINDS = ("traffic_signals", "stop")

TRANSMISSIONS = ("ft", "cvt")
KMH = 1 / 3.6


@dataclass(frozen=True)
class SpeedLimit:
    """Legal speed limit, piecewise constant in distance.

    Attributes
    ----------
    default_m_per_s : float
    starts_m, ends_m, values_m_per_s : tuple of float
        Segments ``[start, end)`` where the limit is ``value`` instead of the default.
    """
    default_m_per_s: float
    starts_m: tuple[float, ...] = ()
    ends_m: tuple[float, ...] = ()
    values_m_per_s: tuple[float, ...] = ()
    sources: tuple[str, ...] = ()

    def __post_init__(self):
        check_range("km_per_h", self.default_m_per_s / KMH, 1, 300)
        for a, b, v in zip(self.starts_m, self.ends_m, self.values_m_per_s):
            check_range("segments.km_per_h", v / KMH, 1, 300)
            if not a < b:
                raise FieldError("segments.end_m", b, f"> start_m = {a:g}")

    def at(self, s_m) -> np.ndarray:
        """Limit at distances ``s_m`` (m/s)."""
        s = np.asarray(s_m, float)
        out = np.full(s.shape, self.default_m_per_s)
        for a, b, v in zip(self.starts_m, self.ends_m, self.values_m_per_s):
            out = np.where((s >= a) & (s < b), v, out)
        return out

    def segment_min(self, edges_m: np.ndarray) -> np.ndarray:
        """Lowest limit over each interval ``[edges[k], edges[k+1]]`` (m/s), shape (len(edges)-1,)."""
        out = np.minimum(self.at(edges_m[:-1]), self.at(np.nextafter(edges_m[1:], -np.inf)))
        for a, b, v in zip(self.starts_m, self.ends_m, self.values_m_per_s):
            overlap = (edges_m[:-1] < b) & (edges_m[1:] > a)
            out = np.where(overlap, np.minimum(out, v), out)
        return out

    @property
    def max_m_per_s(self) -> float:
        return max((self.default_m_per_s, *self.values_m_per_s))


@dataclass(frozen=True)
class RouteSpec:
    """The ``[route]`` table: a route file or a straight road."""
    file: str = ""
    straight_length_m: float = 0.0
    declared_length_m: float = 0.0
    smoothing_m: float = 5.0
    spacing_m: float = 1.0
    elevation_smoothing_m: float = ELEVATION_SMOOTHING_M
    track: int = -1

    def __post_init__(self):
        if bool(self.file) == (self.straight_length_m > 0):
            raise FieldError("file", self.file, "exactly one of 'file' or 'straight_length_m' (> 0)")
        check_range("straight_length_m", self.straight_length_m, 0, 1e6)
        check_range("declared_length_m", self.declared_length_m, 0, 1e6)
        check_range("smoothing_m", self.smoothing_m, 0, 100)
        check_range("spacing_m", self.spacing_m, 0.1, 10)
        check_range("elevation_smoothing_m", self.elevation_smoothing_m, 0, 1000)
        # a smoothing far below the resampling step filters nothing and its kernel divides by ~0: 0 means off
        for key, top in (("smoothing_m", 100), ("elevation_smoothing_m", 1000)):
            if 0 < getattr(self, key) < 0.1:
                raise FieldError(key, getattr(self, key), f"0 (off) or in [0.1, {top}]")
        if self.track < -1:
            raise FieldError("track", self.track, "an integer >= 0 (the GPX trk to use; omit to join all)")


@dataclass(frozen=True)
class Stop:
    """An intermediate stop: the car reaches ``v_min`` at ``distance_m`` and waits ``dwell_s`` there.

    ``kind`` and ``source`` say where it came from (``"traffic_signals"``, ``"osm:node/123"``, ...).
    """
    distance_m: float
    dwell_s: float = 0.0
    kind: str = "stop"
    source: str = ""

    def __post_init__(self):
        check_range("distance_m", self.distance_m, 0, 1e6, lo_open=True)
        check_range("dwell_s", self.dwell_s, 0, 3600)


@dataclass(frozen=True)
class Scenario:
    """A complete drive mission.

    Attributes
    ----------
    name : str
    parameters : ParameterSet
    transmission : {"ft", "cvt"}
    average_speed_m_per_s : float
    route : Route
    speed_limit : SpeedLimit
    source : dict
        The scenario file's parsed content (stored in result metadata).
    """
    name: str
    parameters: ParameterSet
    transmission: str
    average_speed_m_per_s: float
    route: Route
    speed_limit: SpeedLimit
    description: str = ""
    source: dict = field(default_factory=dict, compare=False, repr=False)
    stops: tuple[Stop, ...] = ()

    def __post_init__(self):
        if self.transmission not in TRANSMISSIONS:
            raise FieldError("transmission", self.transmission, "'ft' or 'cvt'")
        check_range("average_speed_km_per_h", self.average_speed_m_per_s / KMH, 1, 300)
        vmax = self.speed_limit.max_m_per_s
        if self.average_speed_m_per_s >= vmax:
            raise FieldError("average_speed_km_per_h", round(self.average_speed_m_per_s / KMH, 3),
                             f"< the highest speed limit {vmax / KMH:g} km/h (the mission is infeasible)")
        for i, st in enumerate(self.stops):
            if not st.distance_m < self.length_m:
                raise FieldError(f"stops[{i}].distance_m", st.distance_m,
                                 f"in (0, {self.length_m:.1f}) m (inside the route; its ends are stops already)")
        if self.dwell_time_s > 0 and not self.driving_time_s > self.length_m / vmax:
            raise FieldError("average_speed_km_per_h", round(self.average_speed_m_per_s / KMH, 3),
                             f"low enough to leave more than L / v_max = {self.length_m / vmax:.1f} s of driving after "
                             f"the {self.dwell_time_s:g} s of dwell at stops (now {max(self.driving_time_s, 0.0):.1f} s; "
                             f"the mission is infeasible)")

    @property
    def dwell_time_s(self) -> float:
        """Total dwell time at the intermediate stops, s."""
        return float(sum(st.dwell_s for st in self.stops))

    @property
    def driving_time_s(self) -> float:
        """Time spent moving: the trip time less the dwell at stops, s."""
        return self.trip_time_s - self.dwell_time_s

    @property
    def length_m(self) -> float:
        return self.route.length_m

    @property
    def trip_time_s(self) -> float:
        """Target trip time ``T = L / v_ave``."""
        return self.length_m / self.average_speed_m_per_s

    def with_transmission(self, transmission: str) -> "Scenario":
        """A copy with another transmission (validated)."""
        return dataclasses.replace(self, transmission=transmission)

    def with_average_speed(self, average_speed_m_per_s: float) -> "Scenario":
        """A copy with another average speed (validated)."""
        return dataclasses.replace(self, average_speed_m_per_s=average_speed_m_per_s)

    def with_trip_time(self, trip_time_s: float) -> "Scenario":
        """A copy with another target trip time ``T`` (s, dwell at stops included; validated as its average speed
        ``L / T``)."""
        if not trip_time_s > 0:
            raise FieldError("trip_time_s", trip_time_s, f"> 0 s ({self.trip_time_range_s[0]:.1f}-"
                                                         f"{self.trip_time_range_s[1]:.1f} s on this route)")
        return self.with_average_speed(self.length_m / trip_time_s)

    @property
    def trip_time_range_s(self) -> tuple[float, float]:
        """The trip times the average-speed range [1, 300] km/h allows on this route, s."""
        return self.length_m / (300 * KMH), self.length_m / KMH

    def with_parameters(self, parameters: ParameterSet) -> "Scenario":
        """A copy with another parameter set."""
        return dataclasses.replace(self, parameters=parameters)

    def summary(self) -> dict:
        """The facts ``dp-hev info`` prints."""
        return {
            "name": self.name,
            "length_m": self.length_m,
            "trip_time_s": self.trip_time_s,
            "average_speed_m_per_s": self.average_speed_m_per_s,
            "average_speed_km_per_h": self.average_speed_m_per_s * 3.6,
            "speed_limit_max_m_per_s": self.speed_limit.max_m_per_s,
            "max_curvature_per_m": self.route.max_curvature_per_m,
            "curvature_limit_per_m": self.route.curvature_limit_per_m,
            "transmission": self.transmission,
            "parameters": self.parameters.name,
        }

    def route_facts(self) -> dict:
        """Grade, smoothing, clipping and stop facts of the route (``dp-hev info``; not part of a run's key)."""
        r = self.route
        return {
            **r.grade_stats(),
            "smoothing_m": r.smoothing_m, "elevation_smoothing_m": r.elevation_smoothing_m,
            "clipped_curvature_points": r.clipped_curvature_points, "route_samples": int(r.s_m.size),
            "dropped_points": r.dropped_points, "parts_joined": r.parts_joined,
            "speed_limit_segments": len(self.speed_limit.starts_m),
            "stops": len(self.stops), "dwell_time_s": self.dwell_time_s, "driving_time_s": self.driving_time_s,
            "warnings": list(r.warnings),
        }


_TOP_KEYS = ["name", "description", "parameters", "transmission", "average_speed_km_per_h", "trip_time_s", "route",
             "speed_limit",
             "stops", "signal_dwell_s", "attribution"]


def _speed_limit(table, where) -> SpeedLimit:
    if not isinstance(table, dict):
        raise InputError(f"{where}: expected a table")
    reject_unknown(table, ["km_per_h", "segments"], where)
    if "km_per_h" not in table:
        raise InputError(f"{where}: missing key 'km_per_h'")
    default = table["km_per_h"]
    if isinstance(default, bool) or not isinstance(default, (int, float)):
        raise InputError(f"{where}: km_per_h = {default!r}: allowed a number in [1, 300]")
    starts, ends, values, sources = [], [], [], []
    for i, seg in enumerate(table.get("segments", [])):
        w = f"{where} segments[{i}]"
        if not isinstance(seg, dict):
            raise InputError(f"{w}: expected a table {{start_m, end_m, km_per_h}}")
        reject_unknown(seg, ["start_m", "end_m", "km_per_h", "source"], w)
        sources.append(str(seg.get("source", "")))
        try:
            a, b, v = (float(seg[k]) for k in ("start_m", "end_m", "km_per_h"))
        except KeyError as exc:
            raise InputError(f"{w}: missing key {exc.args[0]!r}") from None
        except (TypeError, ValueError):
            raise InputError(f"{w}: start_m, end_m and km_per_h must be numbers") from None
        for k, val in (("start_m", a), ("end_m", b)):
            if not math.isfinite(val) or val < 0:
                raise InputError(f"{w}: {k} = {val!r}: allowed a finite number >= 0")
        starts.append(a), ends.append(b), values.append(v * KMH)
    try:
        return SpeedLimit(float(default) * KMH, tuple(starts), tuple(ends), tuple(values), tuple(sources))
    except FieldError as err:
        raise err.located(where) from None


def load_scenario(name_or_path: str | Path, transmission: str | None = None,
                  parameters: ParameterSet | None = None) -> Scenario:
    """Load a scenario by shipped name or path.

    Parameters
    ----------
    name_or_path : str or Path
    transmission : {"ft", "cvt"}, optional
        Overrides the file's transmission.
    parameters : ParameterSet, optional
        Overrides the file's parameter set.
    """
    path = resolve_named_file(name_or_path, "scenarios")
    d = read_toml(path, "scenario")
    where = str(path)
    reject_unknown(d, _TOP_KEYS, where)
    for key in ("transmission", "route", "speed_limit"):
        if key not in d:
            raise InputError(f"{where}: missing key {key!r}")
    if ("average_speed_km_per_h" in d) == ("trip_time_s" in d):
        raise InputError(f"{where}: {'both' if 'trip_time_s' in d else 'neither'} average_speed_km_per_h "
                         f"{'and' if 'trip_time_s' in d else 'nor'} trip_time_s: give exactly one of the two")
    if parameters is None:
        pname = d.get("parameters", "series-hev")
        if not isinstance(pname, str) or not pname.strip():
            raise InputError(f"{where}: parameters = {pname!r}: allowed a parameter set name or a path to a "
                             f"parameter .toml")
        ppath = Path(pname)
        if not ppath.is_absolute() and (path.parent / ppath).suffix == ".toml":
            ppath = path.parent / ppath
            pname = ppath
        parameters = load_parameters(pname)
    spec = record_from_table(RouteSpec, d["route"], f"{where}: [route]")
    if spec.file:
        rfile = Path(spec.file)
        if not rfile.is_absolute():
            rfile = path.parent / rfile
        if not rfile.is_file():
            raise InputError(f"{where}: [route] file = {spec.file!r}: route file "
                             f"{'is a directory' if rfile.is_dir() else 'not found'} ({rfile}); allowed a .gpx, "
                             f".geojson or .csv file (a path relative to the scenario)")
        line = load_centreline(rfile, None if spec.track < 0 else spec.track)
    else:
        rfile = None
        line = straight_centreline(spec.straight_length_m)
    try:
        route = build_route(line, spacing_m=spec.spacing_m, smoothing_m=spec.smoothing_m,
                            curvature_limit_per_m=parameters.mission.curvature_max_per_m,
                            elevation_smoothing_m=spec.elevation_smoothing_m)
    except InputError as err:
        raise InputError(f"{where}: [route] {'file = ' + repr(spec.file) if spec.file else 'straight_length_m'}: "
                         f"{err}") from None
    warn_route(route, f"{where}: [route]")
    if spec.declared_length_m > 0 and abs(route.length_m - spec.declared_length_m) > 0.01 * spec.declared_length_m:
        raise InputError(f"{where}: [route] declared_length_m = {spec.declared_length_m:g}: the route file measures "
                         f"{route.length_m:.1f} m; allowed within 1 %")
    limit = _speed_limit(d["speed_limit"], f"{where}: [speed_limit]")
    tr = transmission if transmission is not None else d["transmission"]
    if "trip_time_s" in d:
        t_trip = d["trip_time_s"]
        lo, hi = route.length_m / (300 * KMH), route.length_m / KMH
        if isinstance(t_trip, bool) or not isinstance(t_trip, (int, float)) or not lo <= t_trip <= hi:
            raise InputError(f"{where}: trip_time_s = {t_trip!r}: allowed a number in [{lo:.1f}, {hi:.1f}] s "
                             f"(1-300 km/h average on this {route.length_m:.1f} m route)")
        v_ave = route.length_m / float(t_trip) / KMH
    else:
        v_ave = d["average_speed_km_per_h"]
        if isinstance(v_ave, bool) or not isinstance(v_ave, (int, float)):
            raise InputError(f"{where}: average_speed_km_per_h = {v_ave!r}: allowed a number in [1, 300]")
    stops = _stops(d, rfile, where)
    try:
        return Scenario(name=str(d.get("name", path.stem)), parameters=parameters, transmission=tr,
                        average_speed_m_per_s=float(v_ave) * KMH, route=route, speed_limit=limit,
                        description=str(d.get("description", "")), source=d, stops=stops)
    except FieldError as err:
        if "trip_time_s" in d and err.field == "average_speed_km_per_h":
            # the file gave the trip time: say it in its terms (the average speed it implies, and why that fails)
            raise InputError(f"{where}: trip_time_s = {d['trip_time_s']!r} (average speed {err.value:g} km/h on "
                             f"this {route.length_m:.1f} m route): the average speed is allowed {err.allowed}") from None
        raise err.located(where) from None


def _stops(d: dict, route_file: Path | None, where: str) -> tuple[Stop, ...]:
    """The ``[[stops]]`` list, or the route file's signals and stop signs for ``stops = "signals"``."""
    spec = d.get("stops", [])
    dwell = d.get("signal_dwell_s", 0.0)
    if "signal_dwell_s" in d and spec != "signals":
        raise InputError(f"{where}: signal_dwell_s applies to stops = \"signals\" only")
    if isinstance(dwell, bool) or not isinstance(dwell, (int, float)):
        raise InputError(f"{where}: signal_dwell_s = {dwell!r}: allowed a number in [0, 3600]")
    if isinstance(spec, str):
        if spec != "signals":
            raise InputError(f"{where}: stops = {spec!r}: allowed \"signals\" or a [[stops]] list")
        if route_file is None or route_file.suffix.lower() not in (".geojson", ".json"):
            raise InputError(f"{where}: stops = \"signals\" needs a route file written by `dp-hev route` (GeoJSON "
                             f"with its signals); this route has none")
        try:
            return tuple(Stop(float(pt["distance_m"]), float(dwell), pt["kind"], pt.get("source", ""))
                         for pt in route_points(route_file) if pt["kind"] in STOP_KINDS)
        except FieldError as err:
            raise err.located(f"{where}: signal_dwell_s") from None
    if not isinstance(spec, list):
        raise InputError(f"{where}: stops: expected a [[stops]] list of {{distance_m, dwell_s}} or \"signals\"")
    out = []
    for i, table in enumerate(spec):
        out.append(record_from_table(Stop, table, f"{where}: [[stops]][{i}]", defaults_ok=True))
    return tuple(sorted(out, key=lambda st: st.distance_m))
