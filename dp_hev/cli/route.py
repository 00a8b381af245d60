"""``dp-hev route``: a route and its scenario from an OpenStreetMap extract."""

from __future__ import annotations

import json

from .options import common

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    s = sub.add_parser("route", help="a route and scenario from an OpenStreetMap extract (.osm / .osm.pbf)",
                       parents=common("overwrite", "json"))
    s.add_argument("osm_file", help="OpenStreetMap extract (.osm or .osm.pbf), e.g. tests/data/osm/monaco-2020.osm.pbf")
    s.add_argument("--from", dest="from_", required=True, metavar="LAT,LON", help="start, degrees")
    s.add_argument("--to", required=True, metavar="LAT,LON", help="destination, degrees")
    s.add_argument("--via", action="append", metavar="LAT,LON", help="intermediate waypoint (repeat, in order)")
    s.add_argument("--out", required=True, help="scenario TOML to write (the route GeoJSON goes beside it)")
    s.add_argument("--route-out", help="route GeoJSON to write (default: --out with .geojson)")
    s.add_argument("--name", help="scenario name (default: the file name)")
    s.add_argument("--average-speed", type=float, help="km/h, below the fastest the route's limits, bends and stops allow (default 75 %% of "
                        "the harmonic-mean speed limit, lowered to 90 %% of that fastest average if above it)")
    s.add_argument("--transmission", choices=("ft", "cvt"), default="cvt",
                   help="the written scenario's transmission (default: %(default)s)")
    s.add_argument("--weight", choices=("length", "time"), default="length",
                   help="shortest path, or fastest at the legal limits")
    s.add_argument("--snap", choices=("main", "nearest"), default="main",
                   help="main: snap each point to the extract's main road network, never to a fragment cut off at "
                        "its border (default); nearest: to the nearest usable road")
    s.add_argument("--stops", choices=("none", "signals"), default="none",
                   help="signals: stop at every traffic signal and stop sign (stops = \"signals\" in the scenario)")
    s.add_argument("--signal-dwell", type=float, default=0.0, help="with --stops signals: wait at each, s (default 0)")
    s.set_defaults(func=run)


def run(args) -> int:
    from ..mission.osm import parse_lat_lon, route_from_osm, waypoint_names, write_route_scenario
    origin = parse_lat_lon(args.from_, "--from")
    dest = parse_lat_lon(args.to, "--to")
    via = [parse_lat_lon(v, f"--via #{i + 1}") for i, v in enumerate(args.via or [])]
    route = route_from_osm(args.osm_file, origin, dest, via, args.weight, args.snap)
    v_ave, fastest = _checked_average_speed(route, args)
    scen, geo, v_ave = write_route_scenario(route, args.out, args.route_out, args.name, v_ave,
                                            args.transmission, args.stops, args.signal_dwell, args.overwrite)
    facts = {"scenario": str(scen), "route_file": str(geo), "length_m": route.length_m, "average_speed_km_per_h": v_ave,
             "fastest_average_speed_km_per_h": fastest,
             "speed_limit_shares": {f"{k:g}": v for k, v in route.limit_shares().items()},
             "speed_limit_segments": len(route.limits), "points": {k: sum(p["kind"] == k for p in route.points)
                                                                  for k in sorted({p["kind"] for p in route.points})},
             "roads": list(route.road_names), "snap_distance_m": list(route.snap_m),
             "snap_roads": list(route.snap_roads), "snap_notes": list(route.snap_notes)}
    if args.json:
        print(json.dumps(facts, indent=2))
        return 0
    shares = ", ".join(f"{k} km/h {v:.0%}" for k, v in facts["speed_limit_shares"].items())
    print(f"route           {route.length_m:.0f} m via {', '.join(route.road_names[:8])}")
    print(f"speed limits    {shares} ({len(route.limits)} segments, from maxspeed or the class default)")
    print("signals, signs  " + (", ".join(f"{n} {k}" for k, n in facts["points"].items()) or "none"))
    print("waypoints       " + "; ".join(f"{n} {d:.0f} m onto {r}" for n, d, r in
                                          zip(waypoint_names(len(route.snap_m)), route.snap_m, route.snap_roads)))
    for note in route.snap_notes:
        print(f"                {note}")
    print(f"fastest         {fastest:.1f} km/h average (the limits, bends{' and stops' if args.stops != 'none' else ''} "
          f"alone; the powertrain can only lower it)")
    print(f"wrote {geo} and {scen} (average speed {v_ave:g} km/h; edit it there)")
    return 0


#: The default average speed is at most this share of the fastest the route allows.
FASTEST_SHARE = 0.9


def _checked_average_speed(route, args) -> tuple[float, float]:
    """The average speed to write and the fastest average the written scenario's kinematics allow (km/h).

    The scenario is drafted in a temporary directory (nothing is written beside ``--out`` before the check) and its
    fastest profile computed (:mod:`dp_hev.simulate.fastest`, with its stops and dwell). A given ``--average-speed``
    above that is an error; the default (75 % of the harmonic-mean limit) is lowered to :data:`FASTEST_SHARE` of it
    with a warning if it is higher."""
    import math
    import tempfile
    import warnings
    from pathlib import Path
    from ..dp.grid import load_grid
    from ..errors import InputError
    from ..mission.osm import write_route_scenario
    from ..mission.route import RouteWarning
    from ..mission.scenario import load_scenario
    from ..simulate.fastest import fastest_average_speed_km_per_h
    with tempfile.TemporaryDirectory(prefix="dp_hev_route_") as tmp:
        draft, _, v_ave = write_route_scenario(route, Path(tmp) / "draft.toml", None, args.name or Path(args.out).stem,
                                               args.average_speed, args.transmission, args.stops, args.signal_dwell)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RouteWarning)     # the route's own warnings come when it is solved
            fastest = fastest_average_speed_km_per_h(load_scenario(draft), load_grid("default"))
    what = "limits, bends, stops and dwell" if args.stops != "none" else "limits and bends"
    if args.average_speed is not None:
        if v_ave >= fastest:
            raise InputError(f"--average-speed {v_ave:g}: above the fastest this route allows ({fastest:.1f} km/h, its "
                             f"{what} alone); allowed [1, {fastest:.1f}) km/h")
        return v_ave, fastest
    if v_ave > FASTEST_SHARE * fastest:
        lowered = float(max(1, math.floor(FASTEST_SHARE * fastest)))
        warnings.warn(f"the default average speed {v_ave:g} km/h is above {FASTEST_SHARE:.0%} of the fastest this "
                      f"route allows ({fastest:.1f} km/h, its {what} alone); writing {lowered:g} km/h", RouteWarning)
        v_ave = lowered
    return v_ave, fastest
