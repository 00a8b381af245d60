"""Routes from OpenStreetMap: a road graph from an extract, a path between coordinates, its limits and signals.

Data flow: ``.osm`` / ``.osm.pbf`` extract --(pyosmium)--> :class:`RoadGraph` (a ``networkx.DiGraph`` of the
driveable ways, one edge per pair of consecutive way nodes and direction of travel) --(shortest or fastest
path through the waypoints)--> :class:`OsmRoute` (centre line, per-edge way ids, piecewise speed limit with
the source of every limit, traffic signals and stop signs with their distances) --> a route GeoJSON and a
scenario TOML (:func:`write_route_scenario`) that :func:`dp_hev.mission.scenario.load_scenario` reads.

Why pyosmium + networkx and not osmnx: measured on this project's machine, pyosmium (4.7 MB + 4.1 MB of
libraries) and networkx (19 MB) install with no further dependencies and read both ``.osm`` and
``.osm.pbf`` (the Monaco extract in 0.1 s); osmnx pulls geopandas, shapely, pyproj and pyogrio (GDAL) and reads
offline only ``.osm`` XML.

Speed limits (``maxspeed``, with ``maxspeed:forward``/``maxspeed:backward`` for the direction driven): numbers
in km/h, ``"30 mph"``/``"15 knots"`` converted, lists (``"50;30"``) take the lowest, ``"walk"`` is
10 km/h, country zones (``"FR:urban"``) from :data:`ZONE_LIMITS_KMH`; ``"none"``, ``"signals"``,
``"variable"``, unknown text or no tag fall back to :data:`DEFAULT_LIMITS_KMH` by highway class. Every
limit segment records where it came from.

Distances along the route are measured in the same local east-north projection (at the route's first
point) that :func:`dp_hev.mission.route.load_centreline` applies to the written GeoJSON, so a signal's
``distance_m`` is a distance on the route the DP sees.
"""

from __future__ import annotations

import json
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..base.atomic_text import write_text_atomically
from ..errors import InputError
from .route import project_lat_lon

__all__ = [
    "DRIVEABLE_HIGHWAYS", "DEFAULT_LIMITS_KMH", "ZONE_LIMITS_KMH", "POINT_KINDS", "ATTRIBUTION", "RoadGraph",
    "OsmRoute", "LimitSegment", "parse_maxspeed", "read_road_graph", "route_between", "route_from_osm",
    "write_route_scenario", "parse_lat_lon", "SNAP_DISTANCE_MAX_M", "SNAP_MODES", "main_network", "waypoint_names",
]

#: Highway classes a car may drive on (OSM ``highway=*``); everything else (footway, steps, path,
#: pedestrian, construction, ...) is left out.
DRIVEABLE_HIGHWAYS = (
    "motorway", "motorway_link", "trunk", "trunk_link", "primary", "primary_link", "secondary", "secondary_link",
    "tertiary", "tertiary_link", "unclassified", "residential", "living_street", "service", "road",
)
#: ``service=*`` values left out even though ``highway=service`` is driveable (not through roads).
_SERVICE_EXCLUDED = ("parking_aisle", "driveway", "drive-through", "emergency_access")
#: Default legal limit (km/h) by highway class where a way has no usable ``maxspeed``. **Assumption**: the
#: French/Monegasque urban defaults (built-up area 50 km/h; living streets 20; service roads 30), 80 on rural
#: trunk roads and 130 on motorways; a user with another country's rules edits the limits in the scenario.
DEFAULT_LIMITS_KMH = {
    "motorway": 130.0, "motorway_link": 70.0, "trunk": 80.0, "trunk_link": 50.0, "primary": 50.0,
    "primary_link": 50.0, "secondary": 50.0, "secondary_link": 50.0, "tertiary": 50.0, "tertiary_link": 50.0,
    "unclassified": 50.0, "residential": 50.0, "living_street": 20.0, "service": 30.0, "road": 50.0,
}
#: Implicit country limits (``maxspeed=CC:zone``), km/h.
ZONE_LIMITS_KMH = {"urban": 50.0, "rural": 80.0, "motorway": 130.0, "trunk": 110.0, "living_street": 20.0,
                   "walk": 10.0, "zone30": 30.0, "zone20": 20.0, "bicycle_road": 30.0}
#: Node tags (``highway=*``) recorded along the route, with their distance; ``stops = "signals"`` in a
#: scenario stops at the first two (:data:`dp_hev.mission.scenario.STOP_KINDS`).
POINT_KINDS = ("traffic_signals", "stop", "give_way")
ATTRIBUTION = "Map data (c) OpenStreetMap contributors, ODbL 1.0 (https://www.openstreetmap.org/copyright)"
#: A waypoint farther than this from every driveable road is an error (a typo, or outside the extract).
SNAP_DISTANCE_MAX_M = 200.0

_UNIT = {"mph": 1.609344, "knots": 1.852, "kmh": 1.0, "km/h": 1.0, "kph": 1.0}


def parse_maxspeed(value: str | None) -> tuple[float | None, str]:
    """``maxspeed`` tag -> (limit in km/h or None, how it was read).

    >>> parse_maxspeed("30 mph")
    (48.28032, 'maxspeed=30 mph')
    >>> parse_maxspeed("none")
    (None, 'maxspeed=none (no numeric limit)')
    """
    if value is None:
        return None, "no maxspeed"
    text = value.strip().lower()
    lows = []
    for part in text.split(";"):
        part = part.strip()
        m = re.fullmatch(r"(\d+(?:\.\d+)?)\s*(mph|knots|km/h|kmh|kph)?", part)
        if m:
            lows.append(float(m.group(1)) * _UNIT[m.group(2) or "kmh"])
            continue
        if part == "walk":
            lows.append(ZONE_LIMITS_KMH["walk"])
            continue
        m = re.fullmatch(r"[a-z]{2}:([a-z_0-9]+)", part)
        if m and m.group(1) in ZONE_LIMITS_KMH:
            lows.append(ZONE_LIMITS_KMH[m.group(1)])
    if lows and all(1.0 <= x <= 300.0 for x in lows):
        return min(lows), f"maxspeed={value}"
    return None, f"maxspeed={value} (no numeric limit)"


def parse_lat_lon(text: str, what: str) -> tuple[float, float]:
    """``"LAT,LON"`` -> (lat, lon) in degrees, with a one-line error naming ``what`` and the allowed range."""
    try:
        lat_s, lon_s = text.split(",")
        lat, lon = float(lat_s), float(lon_s)
    except ValueError:
        raise InputError(f"{what} {text!r}: expected LAT,LON in degrees, e.g. 43.7384,7.4246") from None
    if not (math.isfinite(lat) and -90 <= lat <= 90 and math.isfinite(lon) and -180 <= lon <= 180):
        raise InputError(f"{what} {text!r}: latitude allowed in [-90, 90], longitude in [-180, 180]")
    return lat, lon


@dataclass(frozen=True)
class RoadGraph:
    """The driveable road network of an extract.

    Attributes
    ----------
    graph : networkx.DiGraph
        Nodes are OSM node ids with ``lat``, ``lon`` (degrees); an edge per direction of travel with
        ``length_m``, ``way_id``, ``highway``, ``limit_kmh``, ``limit_source``, ``name``.
    points : dict
        OSM node id -> ``highway`` kind (:data:`POINT_KINDS`) for the tagged nodes of driveable ways.
    source : str
        The extract's file name.
    """
    graph: object
    points: dict
    source: str


def _driveable(tags) -> bool:
    hw = tags.get("highway")
    if hw not in DRIVEABLE_HIGHWAYS or tags.get("area") == "yes":
        return False
    if hw == "service" and tags.get("service") in _SERVICE_EXCLUDED:
        return False
    motor = tags.get("motor_vehicle", tags.get("motorcar"))
    if motor in ("no", "private", "agricultural", "forestry"):
        return False
    if tags.get("access") in ("no", "private") and motor not in ("yes", "permissive", "destination"):
        return False
    return True


def _directions(tags) -> tuple[bool, bool]:
    """(forward allowed, backward allowed) along the way's node order."""
    oneway = tags.get("oneway", "")
    if oneway in ("yes", "true", "1"):
        return True, False
    if oneway == "-1" or oneway == "reverse":
        return False, True
    if oneway == "no":
        return True, True
    if tags.get("junction") in ("roundabout", "circular") or tags.get("highway") in ("motorway",):
        return True, False
    return True, True


def _haversine_m(lat1, lon1, lat2, lon2) -> float:
    p1, p2 = math.radians(lat1), math.radians(lat2)
    a = math.sin((p2 - p1) / 2) ** 2 + math.cos(p1) * math.cos(p2) * math.sin(math.radians(lon2 - lon1) / 2) ** 2
    return 2 * 6371008.8 * math.asin(math.sqrt(a))


def read_road_graph(path: str | Path) -> RoadGraph:
    """Read the driveable ways of an ``.osm`` / ``.osm.pbf`` (or ``.osm.bz2``...) extract into a graph.

    Raises
    ------
    InputError
        Missing or unreadable file, or an extract without driveable ways.
    """
    import networkx as nx
    import osmium

    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: OpenStreetMap extract not found")
    if not any(str(path).lower().endswith(ext) for ext in (".osm", ".osm.pbf", ".pbf", ".osm.bz2", ".osm.gz")):
        raise InputError(f"{path}: unknown extract format; allowed .osm, .osm.pbf (.osm.bz2, .osm.gz)")
    tagged, graph = {}, nx.DiGraph()
    try:
        for obj in osmium.FileProcessor(str(path)).with_locations():
            if obj.is_node():
                kind = obj.tags.get("highway")
                if kind in POINT_KINDS:
                    tagged[obj.id] = kind
            elif obj.is_way() and _driveable(obj.tags):
                _add_way(graph, obj)
    except RuntimeError as exc:     # pyosmium reports unreadable/corrupt input as RuntimeError
        raise InputError(f"{path}: cannot read the extract ({exc})") from None
    if graph.number_of_edges() == 0:
        raise InputError(f"{path}: the extract holds no driveable roads (highway={'|'.join(DRIVEABLE_HIGHWAYS[:6])}...)")
    points = {n: k for n, k in tagged.items() if n in graph}
    return RoadGraph(graph, points, path.name)


def _add_way(graph, way) -> None:
    tags = way.tags
    hw = tags["highway"]
    fwd, bwd = _directions(tags)
    nodes = []
    for n in way.nodes:
        if not n.location.valid():       # a node missing from a clipped extract: the way ends there
            break
        nodes.append((n.ref, n.location.lat, n.location.lon))
    if len(nodes) < 2:
        return
    default = DEFAULT_LIMITS_KMH[hw]
    common = tags.get("maxspeed")
    for direction, ok in (("forward", fwd), ("backward", bwd)):
        if not ok:
            continue
        limit, how = parse_maxspeed(tags.get(f"maxspeed:{direction}", common))
        source = f"{how}, way/{way.id}" if limit is not None else f"default {hw} ({how}), way/{way.id}"
        attrs = {"way_id": way.id, "highway": hw, "limit_kmh": limit if limit is not None else default,
                 "limit_source": source, "name": tags.get("name", "")}
        seq = nodes if direction == "forward" else nodes[::-1]
        for (a, la1, lo1), (b, la2, lo2) in zip(seq[:-1], seq[1:]):
            if a == b:
                continue
            length = _haversine_m(la1, lo1, la2, lo2)
            graph.add_node(a, lat=la1, lon=lo1)
            graph.add_node(b, lat=la2, lon=lo2)
            # two ways joining the same pair of nodes: keep the shorter (then the faster) one
            if graph.has_edge(a, b) and graph[a][b]["length_m"] <= length:
                continue
            graph.add_edge(a, b, length_m=length, **attrs)


@dataclass(frozen=True)
class LimitSegment:
    """A stretch ``[start_m, end_m)`` of constant legal limit and where the limit came from."""
    start_m: float
    end_m: float
    km_per_h: float
    source: str
    way_ids: tuple[int, ...]


@dataclass(frozen=True)
class OsmRoute:
    """A path through the road graph, as the scenario needs it.

    Attributes
    ----------
    lat, lon : ndarray, shape (n,)
        Path nodes, degrees.
    node_ids : ndarray, shape (n,), int
    distance_m : ndarray, shape (n,)
        Distance of each node along the path in the local projection (see the module docstring).
    edge_way_ids : tuple of int, length n-1
    limits : tuple of LimitSegment
        Consecutive edges of the same limit merged; they cover ``[0, length_m]``.
    points : tuple of dict
        ``{"kind", "distance_m", "source", "lat", "lon"}`` for each signal, stop or give-way sign on the path.
    waypoints : tuple of (lat, lon)
        From, via..., to, as given; ``snap_m`` how far each was from the node it was snapped to, ``snap_roads``
        the road (name or highway kind) there, and ``snap_notes`` a sentence for each point that was not snapped to
        its nearest road because that road is cut off from the extract's main network.
    """
    lat: np.ndarray
    lon: np.ndarray
    node_ids: np.ndarray
    distance_m: np.ndarray
    edge_way_ids: tuple
    limits: tuple
    points: tuple
    waypoints: tuple
    snap_m: tuple
    weight: str
    source: str
    road_names: tuple = field(default=())
    snap_roads: tuple = field(default=())
    snap_notes: tuple = field(default=())

    @property
    def length_m(self) -> float:
        return float(self.distance_m[-1])

    def limit_shares(self) -> dict:
        """Share of the route's length at each limit (km/h -> fraction)."""
        out: dict = {}
        for seg in self.limits:
            out[seg.km_per_h] = out.get(seg.km_per_h, 0.0) + (seg.end_m - seg.start_m) / self.length_m
        return dict(sorted(out.items()))


#: ``--snap`` choices: ``main`` snaps a waypoint to the extract's main network (what can reach, and be reached
#: from, its largest strongly connected part), as routers do; ``nearest`` to the nearest usable road, even a
#: fragment cut off at the extract's border.
SNAP_MODES = ("main", "nearest")


def main_network(road: RoadGraph) -> tuple[set, set]:
    """``(can_reach, reachable)``: the nodes that can reach the largest strongly connected part of the road graph,
    and those reachable from it (both include it). A clipped extract's border leaves fragments in neither."""
    import networkx as nx
    g = road.graph
    if g.number_of_nodes() == 0:
        return set(), set()
    core = max(nx.strongly_connected_components(g), key=len)
    seed = next(iter(core))
    return nx.ancestors(g, seed) | core, nx.descendants(g, seed) | core


def _road_at(g, n) -> str:
    """The name (else the highway kind) of a road at node ``n``."""
    edges = list(g.out_edges(n, data=True)) + list(g.in_edges(n, data=True))
    named = [e for e in edges if e[2].get("name")]
    e = (named or edges)[0][2] if edges else {}
    return e.get("name") or e.get("highway", "road")


def _snap(road: RoadGraph, lat: float, lon: float, what: str, leave: bool = True,
          enter: bool = True, network: tuple[set, set] | None = None) -> tuple[int, float, str | None]:
    """The node a waypoint snaps to, its distance (m) and, when the nearest usable road was passed over because
    it is cut off from the main network (``network``, :func:`main_network`), a sentence saying so."""
    g = road.graph
    ids = np.fromiter(g.nodes, np.int64, g.number_of_nodes())
    la = np.array([g.nodes[n]["lat"] for n in ids])
    lo = np.array([g.nodes[n]["lon"] for n in ids])
    x, y, _ = project_lat_lon(la, lo, origin=(lat, lon))
    # only nodes the path can leave (a start), enter (an end) or both (a via point): not the wrong end of a
    # one-way stub
    usable = np.array([(not leave or g.out_degree(n) > 0) and (not enter or g.in_degree(n) > 0) for n in ids])
    d_all = np.hypot(x, y)
    d = np.where(usable, d_all, np.inf)
    note = None
    if network is not None:
        can_reach, reachable = network
        on_main = np.array([(not leave or n in can_reach) and (not enter or n in reachable) for n in ids])
        d_near, d = d, np.where(on_main, d, np.inf)
        j, i = int(np.argmin(d_near)), int(np.argmin(d))
        if d_near[j] <= SNAP_DISTANCE_MAX_M and not on_main[j]:
            if not d[i] <= SNAP_DISTANCE_MAX_M:
                raise InputError(f"{what} {lat:.6f},{lon:.6f}: the nearest road ({_road_at(g, ids[j])}, "
                                 f"{d_near[j]:.0f} m) is cut off from the extract's main network (a fragment at "
                                 f"its border) and no road of the main network is within {SNAP_DISTANCE_MAX_M:g} m; "
                                 f"move the point or use a larger extract")
            note = (f"{what}: the nearest road ({_road_at(g, ids[j])}, {d_near[j]:.0f} m) is cut off from the "
                    f"extract's main network (a fragment at its border); snapped to {_road_at(g, ids[i])}, "
                    f"{d[i]:.0f} m away")
    else:
        i = int(np.argmin(d))
    if not d[i] <= SNAP_DISTANCE_MAX_M and d_all.min() <= SNAP_DISTANCE_MAX_M:
        raise InputError(f"{what} {lat:.6f},{lon:.6f}: the road {d_all.min():.0f} m away cannot be "
                         f"{'left' if leave and not enter else 'entered' if enter and not leave else 'passed'} "
                         f"there (the wrong end of a one-way street); move the point onto a road driven that way")
    if not d[i] <= SNAP_DISTANCE_MAX_M:
        raise InputError(f"{what} {lat:.6f},{lon:.6f}: no driveable road within {SNAP_DISTANCE_MAX_M:g} m in "
                         f"{road.source} (nearest {d[i]:.0f} m; allowed a point on or beside a road of the extract)")
    return int(ids[i]), float(d[i]), note


def waypoint_names(n: int) -> list[str]:
    """How the command line names ``n`` waypoints: ``--from``, ``--via #1`` ... , ``--to``."""
    return ["--from"] + [f"--via #{i + 1}" for i in range(n - 2)] + ["--to"]


def route_between(road: RoadGraph, waypoints: list[tuple[float, float]], weight: str = "length",
                  snap: str = "main") -> OsmRoute:
    """The shortest (``weight="length"``) or fastest at the legal limits (``"time"``) path through ``waypoints``.

    ``snap="main"`` (the default) snaps each waypoint to the extract's main network (:func:`main_network`), so a
    road fragment cut off at a clipped extract's border is never a start or an end; ``"nearest"`` to the nearest
    usable road (the 0.3 behaviour).

    Raises
    ------
    InputError
        A waypoint away from every road, or no driveable path between two consecutive waypoints.
    """
    import networkx as nx

    if weight not in ("length", "time"):
        raise InputError(f"--weight {weight!r}: allowed 'length' or 'time'")
    if snap not in SNAP_MODES:
        raise InputError(f"--snap {snap!r}: allowed {' or '.join(repr(m) for m in SNAP_MODES)}")
    if len(waypoints) < 2:
        raise InputError("a route needs --from and --to")
    g = road.graph
    names = waypoint_names(len(waypoints))
    last = len(waypoints) - 1
    network = main_network(road) if snap == "main" else None
    snapped = [_snap(road, la, lo, w, leave=i < last, enter=i > 0, network=network)
               for i, ((la, lo), w) in enumerate(zip(waypoints, names))]
    cost = "length_m" if weight == "length" else (lambda a, b, e: e["length_m"] / (e["limit_kmh"] / 3.6))
    nodes = [snapped[0][0]]
    for (a, _, _), (b, _, _), wa, wb in zip(snapped[:-1], snapped[1:], names[:-1], names[1:]):
        if a == b:
            continue
        try:
            leg = nx.shortest_path(g, a, b, weight=cost)
        except nx.NetworkXNoPath:
            raise InputError(f"no driveable path from {wa} to {wb} in {road.source} (one-way streets or a "
                             f"disconnected part of the extract); move the points or add --via") from None
        nodes.extend(leg[1:])
    if len(nodes) < 3:
        raise InputError(f"the route from --from to --to has {len(nodes)} nodes; allowed points farther apart "
                         f"(at least two road segments)")
    nodes = _drop_u_turns(nodes)
    lat = np.array([g.nodes[n]["lat"] for n in nodes])
    lon = np.array([g.nodes[n]["lon"] for n in nodes])
    x, y, _ = project_lat_lon(lat, lon)
    dist = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    edges = [g[a][b] for a, b in zip(nodes[:-1], nodes[1:])]
    limits = _limit_segments(edges, dist)
    pts = tuple({"kind": road.points[n], "distance_m": float(dist[i]), "source": f"osm:node/{n}",
                 "lat": float(lat[i]), "lon": float(lon[i])}
                for i, n in enumerate(nodes) if n in road.points and 0 < i < len(nodes) - 1)
    seen, road_names = set(), []
    for e in edges:
        if e["name"] and e["name"] not in seen:
            seen.add(e["name"])
            road_names.append(e["name"])
    return OsmRoute(lat, lon, np.array(nodes, np.int64), dist, tuple(int(e["way_id"]) for e in edges), limits, pts,
                    tuple(waypoints), tuple(s for _, s, _ in snapped), weight, road.source, tuple(road_names),
                    tuple(_road_at(g, n) for n, _, _ in snapped), tuple(m for _, _, m in snapped if m))


def _drop_u_turns(nodes: list) -> list:
    """Remove ``a, b, a`` reversals where a via point made the path turn back on itself."""
    out = []
    for n in nodes:
        if len(out) >= 2 and out[-2] == n:
            out.pop()
            continue
        out.append(n)
    return out


def _limit_segments(edges: list, dist: np.ndarray) -> tuple:
    segs = []
    for i, e in enumerate(edges):
        a, b = float(dist[i]), float(dist[i + 1])
        if segs and segs[-1]["km_per_h"] == e["limit_kmh"]:
            segs[-1]["end_m"] = b
            if e["way_id"] not in segs[-1]["way_ids"]:
                segs[-1]["way_ids"].append(e["way_id"])
                segs[-1]["sources"].append(e["limit_source"])
            continue
        segs.append({"start_m": a, "end_m": b, "km_per_h": float(e["limit_kmh"]), "way_ids": [e["way_id"]],
                     "sources": [e["limit_source"]]})
    out = []
    for s in segs:
        kinds = sorted({src.split(",")[0] for src in s["sources"]})
        out.append(LimitSegment(s["start_m"], s["end_m"], s["km_per_h"], "; ".join(kinds), tuple(s["way_ids"])))
    return tuple(out)


def route_from_osm(osm_file: str | Path, origin: tuple[float, float], destination: tuple[float, float],
                   via: list[tuple[float, float]] = (), weight: str = "length", snap: str = "main") -> OsmRoute:
    """Read ``osm_file`` and route from ``origin`` through ``via`` to ``destination`` (lat, lon in degrees)."""
    return route_between(read_road_graph(osm_file), [origin, *via, destination], weight, snap)


def _route_geojson(route: OsmRoute, name: str) -> dict:
    line = {
        "type": "Feature",
        "geometry": {"type": "LineString", "coordinates": [[round(float(lo), 8), round(float(la), 8)]
                                                            for la, lo in zip(route.lat, route.lon)]},
        "properties": {
            "name": name, "source": f"OpenStreetMap extract {route.source}", "attribution": ATTRIBUTION,
            "length_m": route.length_m, "weight": route.weight, "roads": list(route.road_names),
            "waypoints": [list(w) for w in route.waypoints], "snap_distance_m": list(route.snap_m),
            "osm_node_ids": route.node_ids.tolist(), "osm_way_ids": list(route.edge_way_ids),
            "speed_limits": [{"start_m": s.start_m, "end_m": s.end_m, "km_per_h": s.km_per_h, "source": s.source,
                              "osm_way_ids": list(s.way_ids)} for s in route.limits],
        },
    }
    points = [{"type": "Feature", "geometry": {"type": "Point", "coordinates": [p["lon"], p["lat"]]},
               "properties": {"kind": p["kind"], "distance_m": p["distance_m"], "source": p["source"]}}
              for p in route.points]
    return {"type": "FeatureCollection", "attribution": ATTRIBUTION, "features": [line, *points]}


def _toml_str(s: str) -> str:
    return json.dumps(s, ensure_ascii=False)     # a JSON string is a valid TOML basic string


def scenario_text(route: OsmRoute, name: str, route_file: str, average_speed_km_per_h: float,
                  transmission: str = "cvt", stops: str = "none", signal_dwell_s: float = 0.0,
                  parameters: str = "series-hev", smoothing_m: float = 10.0) -> str:
    """The scenario TOML of ``route`` (speed limits as segments, the most common limit as the default)."""
    shares = route.limit_shares()
    default = max(shares, key=shares.get)
    lines = [
        f"# Built by `dp-hev route` from {route.source}: {route.length_m:.0f} m, "
        f"{'shortest' if route.weight == 'length' else 'fastest'} path via {', '.join(route.road_names[:6]) or 'unnamed roads'}.",
        f"# {ATTRIBUTION}",
        "# Speed limits from the ways' maxspeed tags (source per segment); OSM has no elevation: the road is flat.",
        f"name = {_toml_str(name)}",
        f"description = {_toml_str(f'{route.length_m / 1e3:.1f} km OpenStreetMap route ({route.source}), v_ave = {average_speed_km_per_h:g} km/h')}",
        f"attribution = {_toml_str(ATTRIBUTION)}",
        f"parameters = {_toml_str(parameters)}",
        f"transmission = {_toml_str(transmission)}",
        f"average_speed_km_per_h = {average_speed_km_per_h:g}",
    ]
    if stops == "signals":
        lines += ['stops = "signals"   # reach v_min at every traffic signal and stop sign of the route file',
                  f"signal_dwell_s = {signal_dwell_s:g}"]
    lines += ["", "[route]", f"file = {_toml_str(route_file)}", f"declared_length_m = {route.length_m:.1f}",
              "# OSM centre lines turn at their nodes (junction corners): 10 m keeps the smoothed curvature at turns",
              "# near a driven radius (5 m clipped 1.5 % of the Monaco route's samples at the 0.1 1/m limit)",
              f"smoothing_m = {smoothing_m:.1f}", "", "[speed_limit]", f"km_per_h = {default:g}", "segments = ["]
    for s in route.limits:
        if s.km_per_h != default:
            lines.append(f"    {{start_m = {s.start_m:.1f}, end_m = {s.end_m:.1f}, km_per_h = {s.km_per_h:g}, "
                         f"source = {_toml_str(s.source + ', ways ' + ','.join(map(str, s.way_ids[:4])) + ('...' if len(s.way_ids) > 4 else ''))}}},")
    lines += ["]", ""]
    return "\n".join(lines)


def write_route_scenario(route: OsmRoute, scenario_path: str | Path, route_path: str | Path | None = None,
                         name: str | None = None, average_speed_km_per_h: float | None = None,
                         transmission: str = "cvt", stops: str = "none", signal_dwell_s: float = 0.0,
                         overwrite: bool = False, smoothing_m: float = 10.0) -> tuple[Path, Path, float]:
    """Write the route GeoJSON and the scenario TOML (each atomically; nothing is written on an error).

    ``smoothing_m`` is the written ``[route] smoothing_m`` (the centre line's smoothing length, m).

    ``average_speed_km_per_h`` defaults to 75 % of the route's length-weighted harmonic mean limit (an urban
    trip well below the limits), rounded to 1 km/h. Returns ``(scenario_path, route_path, average speed)``.
    """
    scenario_path = Path(scenario_path)
    if scenario_path.suffix.lower() != ".toml":
        raise InputError(f"--out {scenario_path}: expected a scenario file name ending in .toml")
    route_path = Path(route_path) if route_path is not None else scenario_path.with_suffix(".geojson")
    for p in (scenario_path, route_path):
        if p.exists() and not overwrite:
            raise InputError(f"{p}: exists; pass --overwrite to replace it")
        if not p.parent.is_dir():
            raise InputError(f"{p}: directory {p.parent} does not exist")
    if stops not in ("none", "signals"):
        raise InputError(f"--stops {stops!r}: allowed 'none' or 'signals'")
    if not (math.isfinite(signal_dwell_s) and 0 <= signal_dwell_s <= 3600):
        raise InputError(f"--signal-dwell {signal_dwell_s!r}: allowed in [0, 3600] s")
    if average_speed_km_per_h is None:
        hm = route.length_m / sum((s.end_m - s.start_m) / s.km_per_h for s in route.limits)
        average_speed_km_per_h = float(max(5, round(0.75 * hm)))
    top = max(s.km_per_h for s in route.limits)
    if not (math.isfinite(average_speed_km_per_h) and 1 <= average_speed_km_per_h < top):
        raise InputError(f"--average-speed {average_speed_km_per_h:g}: allowed in [1, {top:g}) km/h (below the "
                         f"route's highest limit)")
    name = name or scenario_path.stem
    rel = os.path.relpath(route_path.resolve(), scenario_path.resolve().parent)
    text = scenario_text(route, name, Path(rel).as_posix(), average_speed_km_per_h, transmission, stops, signal_dwell_s,
                         smoothing_m=smoothing_m)
    write_text_atomically(route_path, json.dumps(_route_geojson(route, name), indent=1))
    write_text_atomically(scenario_path, text)
    return scenario_path, route_path, average_speed_km_per_h
