"""``dp-hev rollout``: roll a stored run out again from its value functions (no backward pass)."""

from __future__ import annotations

import json
import time

from .options import common

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    s = sub.add_parser("rollout", help="roll out a stored run again (new process, no backward pass)",
                       parents=common("json"))
    s.add_argument("store", help="run store written by 'dp-hev solve'")
    s.set_defaults(func=run)


def run(args) -> int:
    from ..runs.rollout import rollout_store
    t0 = time.perf_counter()
    _, s = rollout_store(args.store, write=True)
    s["wall_time_s"] = time.perf_counter() - t0
    s["store"] = str(args.store)
    if args.json:
        print(json.dumps(s, indent=2))
        return 0
    when = (f"trip time {s['trip_time_s']:.2f} s (target {s['target_trip_time_s']:.2f})" if "trip_time_s" in s
            else f"cycle {s['cycle']} ({s['duration_s']:.0f} s)")
    print(f"rolled out {args.store}: fuel {s['fuel_g']:.3f} g, {s['fuel_economy_km_per_L']:.2f} km/L, "
          f"{when}, SoC {s['soc_initial']:.4f} -> {s['soc_final']:.4f}")
    return 0
