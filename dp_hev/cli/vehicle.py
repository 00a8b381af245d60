"""``dp-hev vehicle``: a parameter set as it is used (``show``, merged through ``extends``), and every key (``keys``)."""

from __future__ import annotations

import json
from pathlib import Path

from ..errors import InputError
from .options import common

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    s = sub.add_parser("vehicle", help="a parameter set as used (show, its curves as PNG) or the reference of every key",
                       description="show: the merged parameter set (a file that extends another, resolved) and, with "
                                   "--png, its curves: the motor efficiency map with its torque envelope, the "
                                   "engine-generator's operating line (an engine map with its least-fuel line) and the battery's "
                                   "power; --run overlays a run's "
                                   "operating points. keys: every key of a parameter set, its unit, whether it is "
                                   "required, its value in series-hev and its meaning.",
                       parents=common("json"))
    s.add_argument("action", choices=("show", "keys"))
    s.add_argument("parameters", nargs="?", default="series-hev",
                   help="with show: a parameter set name or a path to a parameter .toml (default series-hev)")
    s.add_argument("--png", metavar="DIR", help="with show: write motor-map.png, fuel-line.png and battery.png here (and engine-map.png "
                        "for an engine-map set)")
    s.add_argument("--run", metavar="STORE", help="with show --png: overlay the operating points of this run store")
    s.set_defaults(func=run)


def run(args) -> int:
    if args.action == "keys":
        from ..model.parameter_reference import format_parameter_keys, parameter_keys
        rows = parameter_keys()
        print(json.dumps(rows, indent=2) if args.json else format_parameter_keys(rows))
        return 0
    from ..model.parameters import load_parameters
    if args.run and not args.png:
        raise InputError("--run: overlays operating points on the figures; give --png DIR too")
    params = load_parameters(args.parameters)
    d = params.to_dict()
    if args.json:
        print(json.dumps(d, indent=2))
    else:
        print(f"# parameter set {d['name']!r}: {d['description']}")
        for sec, table in d.items():
            if isinstance(table, dict):
                print(f"\n[{sec}]")
                for k, v in table.items():
                    print(f"{k} = {json.dumps(v)}")
    if args.png:
        _figures(params, Path(args.png), args.run)
    return 0


def _figures(params, out: Path, store: str | None) -> None:
    import matplotlib
    matplotlib.use("Agg")
    from ..analysis.plotting import plot_battery, plot_engine_map, plot_fuel_line, plot_motor_map
    from ..model.motor_map import motor_efficiency_map
    if not out.parent.exists():
        raise InputError(f"--png {out}: parent directory {out.parent} does not exist")
    out.mkdir(exist_ok=True)
    motor = fuel = battery = None
    if store is not None:
        from ..runs.store import open_trajectory
        t = open_trajectory(store)
        motor = (t.motor_speed.values, t.motor_torque.values)
        fuel = (t.generator_power.values, t.fuel_mass_rate.values)
        battery = (t.battery_current.values, t.battery_power.values)
    figures = [("motor-map.png", lambda: plot_motor_map(motor_efficiency_map(params), points=motor)),
               ("fuel-line.png", lambda: plot_fuel_line(params, points=fuel)),
               ("battery.png", lambda: plot_battery(params, points=battery))]
    if params.primary_source.model == "map":
        figures.append(("engine-map.png", lambda: plot_engine_map(params)))
    for name, draw in figures:
        ax = draw()
        ax.figure.savefig(out / name, dpi=120)
        print(f"wrote {out / name}")
