"""``dp-hev info``: describe a scenario (length, trip time, limits, curvature, grade)."""

from __future__ import annotations

import json

from .options import common, parameters_arg

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    s = sub.add_parser("info", help="describe a scenario (length, trip time, limits, curvature)",
                       parents=common("scenario", "transmission", "parameters", "json"))
    s.set_defaults(func=run)


def run(args) -> int:
    from ..mission.scenario import load_scenario
    sc = load_scenario(args.scenario, transmission=args.transmission, parameters=parameters_arg(args))
    info = {**sc.summary(), **sc.route_facts()}
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    print(f"scenario        {info['name']}: {sc.description}")
    print(f"length          {info['length_m']:.1f} m")
    print(f"average speed   {info['average_speed_km_per_h']:.2f} km/h -> trip time {info['trip_time_s']:.2f} s")
    if info["stops"]:
        print(f"stops           {info['stops']} intermediate, {info['dwell_time_s']:g} s of dwell -> driving time "
              f"{info['driving_time_s']:.2f} s")
    print(f"speed limit     max {info['speed_limit_max_m_per_s'] * 3.6:.1f} km/h"
          + (f", {info['speed_limit_segments']} segments" if info["speed_limit_segments"] else ""))
    print(f"curvature       max {info['max_curvature_per_m']:.4f} 1/m (limit {info['curvature_limit_per_m']:g}; "
          f"clipped at {info['clipped_curvature_points']} of {info['route_samples']} samples; "
          f"smoothing {info['smoothing_m']:g} m)")
    if info["has_elevation"]:
        print(f"grade           max {info['grade_max']:.2%}, 1st/99th percentile {info['grade_p01']:+.2%} / "
              f"{info['grade_p99']:+.2%}, elevation gain {info['elevation_gain_m']:.1f} m "
              f"(elevation smoothing {info['elevation_smoothing_m']:g} m)")
    else:
        print("grade           flat (no elevation in the route)")
    if info["dropped_points"] or info["parts_joined"] > 1:
        print(f"route file      {info['parts_joined']} track segments joined, {info['dropped_points']} repeated "
              f"points dropped")
    print(f"transmission    {info['transmission']}   parameters {info['parameters']}")
    return 0
