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
                                   "required, its value in series-hev and its meaning. import fastsim FILE|NAME --out "
                                   "CAR.toml: a parameter file extending --base from a FASTSim-3 vehicle file, or "
                                   "from a vehicle FASTSim ships by its name (the optional fastsim package: "
                                   "pip install 'dp_hev[fastsim]'; e.g. 2016_TOYOTA_Prius_Two) (chassis, "
                                   "fuel converter as a fuel table, battery energy and SoC window; the file says "
                                   "what it keeps from the base). import mat FILE.mat --out CAR.toml: the same from "
                                   "a MATLAB map file with ADVISOR's variable names (fc_ engine map, mc_ motor map, "
                                   "ess_ battery table; docs/vehicle.md).",
                       parents=common("json", "overwrite"))
    s.add_argument("action", choices=("show", "keys", "import"))
    s.add_argument("parameters", nargs="?", default="series-hev",
                   help="with show: a parameter set name or a path to a parameter .toml (default series-hev); "
                        "with import: the source format, fastsim or mat")
    s.add_argument("source", nargs="?", help="with import: the vehicle file (a FASTSim-3 vehicle .yaml), or the name "
                                             "of a vehicle FASTSim ships (needs the fastsim package)")
    s.add_argument("--out", metavar="FILE", help="with import: the parameter .toml to write")
    s.add_argument("--base", default="series-hev",
                   help="with import: the shipped set the written file extends (default %(default)s)")
    s.add_argument("--generator-efficiency", type=float, default=0.93,
                   help="with import: the series generator's efficiency, which FASTSim does not give (default "
                        "%(default)s)")
    s.add_argument("--png", metavar="DIR", help="with show: write motor-map.png, fuel-line.png and battery.png here (and engine-map.png "
                        "for an engine-map set, battery-table.png for a battery table)")
    s.add_argument("--run", metavar="STORE", help="with show --png: overlay the operating points of this run store")
    s.set_defaults(func=run)


def run(args) -> int:
    if args.action == "import":
        return _import(args)
    if args.source is not None or args.out is not None:
        raise InputError(f"vehicle {args.action}: a source file and --out go with import only")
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
                _print_table(sec, table)
    if args.png:
        _figures(params, Path(args.png), args.run)
    return 0


def _print_table(name: str, table: dict) -> None:
    """A section as TOML-like lines, its sub-tables after it; a long array shortened to its ends and shape (the
    whole set: --json)."""
    print(f"\n[{name}]")
    subs = {k: v for k, v in table.items() if isinstance(v, dict)}
    for k, v in table.items():
        if k not in subs:
            print(f"{k} = {_short_json(v)}")
    for k, v in subs.items():
        _print_table(f"{name}.{k}", v)


def _short_json(v) -> str:
    import numpy as np
    if isinstance(v, list) and len(v) > 8:
        a = np.asarray(v, dtype=float)
        shape = " x ".join(str(n) for n in a.shape)
        flat = a.ravel()
        return f"[{flat[0]:g}, {flat[1]:g}, ..., {flat[-1]:g}]  # {shape} values (all of them: --json)"
    return json.dumps(v)


def _figures(params, out: Path, store: str | None) -> None:
    import matplotlib
    matplotlib.use("Agg")
    from ..analysis.plotting import plot_battery, plot_battery_table, plot_engine_map, plot_fuel_line, plot_motor_map
    from ..model.motor_map import motor_efficiency_map
    if not out.parent.exists():
        raise InputError(f"--png {out}: parent directory {out.parent} does not exist")
    out.mkdir(exist_ok=True)
    motor = fuel = battery = socs = None
    if store is not None:
        from ..runs.store import open_trajectory
        t = open_trajectory(store)
        motor = (t.motor_speed.values, t.motor_torque.values)
        fuel = (t.generator_power.values, t.fuel_mass_rate.values)
        battery = (t.battery_current.values, t.battery_power.values)
        socs = t.soc.values
    figures = [("motor-map.png", lambda: plot_motor_map(motor_efficiency_map(params), points=motor)),
               ("fuel-line.png", lambda: plot_fuel_line(params, points=fuel)),
               ("battery.png", lambda: plot_battery(params, points=battery))]
    if params.primary_source.model == "map":
        figures.append(("engine-map.png", lambda: plot_engine_map(params, power_points=None if fuel is None else fuel[0])))
    if params.battery.model == "table":
        figures.append(("battery-table.png", lambda: plot_battery_table(params, socs=socs)))
    for name, draw in figures:
        ax = draw()
        ax.figure.savefig(out / name, dpi=120)
        print(f"wrote {out / name}")


def _fastsim_text(source: str, **kwargs) -> str:
    """The imported set's text from a FASTSim-3 vehicle file, or, where ``source`` is no file, from the vehicle of that
    name FASTSim ships (the optional ``fastsim`` package)."""
    from ..model.fastsim_import import fastsim_parameter_text, fastsim_resource_yaml
    if Path(source).is_file():
        return fastsim_parameter_text(source, **kwargs)
    resource, yaml_text, version = fastsim_resource_yaml(source)
    return fastsim_parameter_text(Path(f"FASTSim {version}'s {resource}"), vehicle_yaml=yaml_text,
                                  source=f"{resource} (shipped with FASTSim {version})", **kwargs)


def _import(args) -> int:
    """``vehicle import fastsim|mat FILE --out CAR.toml``: written only once the set it makes loads (never half-written)."""
    import os
    from ..base.zarr_io import temporary_sibling
    from ..model.parameters import load_parameters
    if args.parameters not in ("fastsim", "mat"):
        raise InputError(f"vehicle import {args.parameters}: allowed the format fastsim (FASTSim-3 vehicle YAML) or "
                         f"mat (a MATLAB map file)")
    if args.source is None or args.out is None:
        what = ("the vehicle file (or the name of a vehicle FASTSim ships)" if args.parameters == "fastsim"
                else "the .mat map file")
        raise InputError(f"vehicle import {args.parameters}: give {what} and --out CAR.toml")
    out = Path(args.out)
    if out.suffix != ".toml":
        raise InputError(f"--out {out}: allowed a .toml file")
    if out.exists() and not args.overwrite:
        raise InputError(f"--out {out}: already exists; pass --overwrite to replace it")
    if not out.parent.exists():
        raise InputError(f"--out {out}: parent directory {out.parent} does not exist")
    if args.parameters == "mat":
        from ..model.mat_import import mat_parameter_text
        text = mat_parameter_text(args.source, base=args.base, generator_efficiency=args.generator_efficiency,
                                  name=out.stem)
    else:
        text = _fastsim_text(args.source, base=args.base, generator_efficiency=args.generator_efficiency,
                             name=out.stem)
    tmp = temporary_sibling(out).with_suffix(".toml")
    try:
        tmp.write_text(text, encoding="utf-8")
        params = load_parameters(tmp)          # what it makes must load, or nothing is written
        os.replace(tmp, out)
    except InputError as err:
        raise InputError(f"vehicle import: the imported set does not load: {str(err).replace(str(tmp), str(out))}") from None
    finally:
        if tmp.exists():
            tmp.unlink()
    line = params.primary_source.operating_line()
    summary = {"wrote": str(out), "name": params.name, "extends": args.base, "mass_kg": params.vehicle.mass_kg,
               "generator_power_max_W": params.primary_source.generator_power_max_W,
               "idle_fuel_rate_kg_per_s": float(line[1][0]), "fuel_table_points": int(line[0].size),
               "models": {"primary_source": params.primary_source.model, "motor": params.motor.model,
                          "battery": params.battery.model}}
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"wrote {out}: {params.name}, {params.vehicle.mass_kg:g} kg, generator "
              f"{params.primary_source.generator_power_max_W / 1e3:.1f} kW, fuel table of {line[0].size} points, "
              f"models: engine-generator {params.primary_source.model}, motor {params.motor.model}, battery "
              f"{params.battery.model} (extends {args.base}; the file lists what it keeps)")
    return 0
