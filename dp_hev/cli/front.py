"""``dp-hev front``: the fuel-time front of one mission, each point with its bracket, stored and drawn."""

from __future__ import annotations

import json
import math
from pathlib import Path

from ..errors import InputError
from .options import common, default_store_name

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    s = sub.add_parser("front", help="fuel against trip time: the mission solved over a range of trip times, "
                                     "each point with its error bracket",
                       parents=common("scenario", "transmission", "ratio_mode", "json", "quiet", "retry_failed",
                                      grid="default"))
    s.add_argument("--speeds", metavar="A:B:STEP|V1,V2,...",
                   help="target average speeds, km/h (e.g. 50:75:5)")
    s.add_argument("--trip-times", metavar="A:B:STEP|T1,T2,...", help="target trip times, s (dwell at stops included)")
    s.add_argument("--out", default=None,
                   help="front store (a sweep store; finished points are reused; default "
                        "SCENARIO_TRANSMISSION_MODE_GRID_front.zarr)")
    s.add_argument("--png", default=None, help="figure file, .png/.pdf/.svg (default: the store's path with .png)")
    s.set_defaults(func=run)


def run(args) -> int:
    from ..dp.grid import load_grid
    from ..dp.ratio_treatment import ratio_treatment
    from ..mission.scenario import load_scenario
    from ..studies.front import front_axis, front_order_violations, run_front
    axis = front_axis(args.speeds, args.trip_times)
    grid = load_grid(args.grid)
    sc = load_scenario(args.scenario, transmission=args.transmission)
    mode = ratio_treatment(sc.transmission, args.ratio_mode).mode
    plain = default_store_name(sc, mode, grid)
    store = Path(args.out) if args.out else plain.with_name(f"{plain.stem}_front.zarr")
    png = Path(args.png) if args.png else store.with_suffix(".png")
    if png.suffix.lower() not in (".png", ".pdf", ".svg"):
        raise InputError(f"--png {png}: allowed a .png, .pdf or .svg file")
    front = run_front(args.scenario, axis, grid, store, transmission=args.transmission, ratio_mode=mode,
                      progress=not args.quiet, retry_failed=args.retry_failed)
    _draw(front, png, f"{sc.name}, {sc.transmission.upper()} ({mode}), grid {grid.name}")
    bad = front_order_violations(front)
    errors = json.loads(front.attrs["errors"])
    if args.json:
        rows = [{k: _plain(front[k].values[i]) for k in ("target_trip_time_s", "average_speed_km_per_h", "fuel_g",
                                                         "fuel_error_estimate_g", "fuel_lower_estimate_g",
                                                         "trip_time_s", "mu_kg_per_s", "slope_mu_kg_per_s",
                                                         "fuel_economy_km_per_L", "status")}
                for i in range(front.sizes["point"])]
        print(json.dumps({"store": str(store), "figure": str(png), "points": rows, "order_violations": bad,
                          "errors": errors}, indent=2))
        return 0
    print(f"{'trip time [s]':>14} {'v_ave [km/h]':>12} {'fuel [g]':>10} {'bracket [g]':>22} {'km/L':>7} "
          f"{'mu [g/s]':>9} {'-dF/dT [g/s]':>12}")
    for i in range(front.sizes["point"]):
        f = front.isel(point=i)
        if int(f.status) != 0:
            print(f"{float(f.target_trip_time_s):14.1f} {float(f.average_speed_km_per_h):12.2f}   failed")
            continue
        lower = float(f.fuel_lower_estimate_g)
        bracket = f"[{lower:8.2f}, {float(f.fuel_g):8.2f}]" if math.isfinite(lower) else f"{'(no estimate)':>20}"
        slope = float(f.slope_mu_kg_per_s) * 1e3
        print(f"{float(f.target_trip_time_s):14.1f} {float(f.average_speed_km_per_h):12.2f} {float(f.fuel_g):10.2f} "
              f"  {bracket} {float(f.fuel_economy_km_per_L):7.2f} {float(f.mu_kg_per_s) * 1e3:9.4f} "
              f"{(f'{slope:12.4f}' if math.isfinite(slope) else f'{chr(45):>12}')}")
    print(f"\n{front.attrs['runs_total']} points ({front.attrs['runs_solved_now']} solved now) in {store}; figure "
          f"{png}; open with dp_hev.open_front({str(store)!r})")
    if bad:
        print(f"  the brackets of {len(bad)} pair(s) of points say the longer trip costs more (expected only where "
              f"mu <= 0, see dp_hev.studies.front): " + ", ".join(f"{a:.1f} s < {b:.1f} s" for a, b in bad))
    for rid, msg in errors.items():
        print(f"  failed {rid}: {msg}")
    return 0


def _plain(v):
    v = v.item() if hasattr(v, "item") else v
    return None if isinstance(v, float) and math.isnan(v) else v


def _draw(front, png: Path, title: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    from ..analysis.plotting import plot_front, save_figure
    if int((front.status == 0).sum()) == 0:
        return
    save_figure(plot_front({"DP": front}, title=title), png, dpi=110)
