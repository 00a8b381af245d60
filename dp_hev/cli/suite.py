"""``dp-hev suite list|baselines|regenerate|export``: the scored suites, their shipped baselines of record, renewing
them, their cases as plain files."""

from __future__ import annotations

import json

from ..closed_loop.draw import DrawSettings
from ..errors import InputError
from .options import common

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    s = sub.add_parser("suite", help="the scored suites of controller cases (list, export, draw) and their baselines "
                                     "of record (baselines, regenerate)",
                       description="list: the suites and their cases. baselines: each case's shipped baseline of "
                                   "record (grid, fuel, error estimate, whether it matches the installed code). "
                                   "regenerate: solve every case of --suite again (the default grid, refined until "
                                   "the estimate is at most --rtol of the fuel where refinement can reach it) and "
                                   "write the store (default: the shipped one, in a source checkout, or beside a "
                                   "suite file); cases whose stored baseline still matches the code and met --rtol "
                                   "are kept unless --force. export NAME DIR: the suite's cases as scenario TOMLs "
                                   "(routes) and CSVs (cycles) with cases.json (files, baselines of record), for "
                                   "training elsewhere. draw NAME DIR --osm FILE: a route distribution of your own, "
                                   "drawn reproducibly from an OpenStreetMap extract: DIR/NAME.toml, NAME-train.toml, "
                                   "NAME-test.toml and the routes in DIR/NAME/ (then regenerate --suite "
                                   "DIR/NAME.toml solves their baselines).",
                       parents=common("json", "quiet", "overwrite"))
    s.add_argument("action", choices=("list", "baselines", "regenerate", "export", "draw"),
                   help="what to do (see above)")
    s.add_argument("name", nargs="?", help="the suite (the same as --suite; list: only this one; draw: the new one's)")
    s.add_argument("directory", nargs="?", help="export: the folder to write (must not exist, unless --overwrite); "
                                                "draw: the folder of the suite files")
    s.add_argument("--suite", default="standard",
                   help="the suite: a shipped name or a path to a suite .toml (default standard)")
    s.add_argument("--grid", default="default",
                   help="regenerate: the grid to start from (default: %(default)s; a banded grid gains levels "
                        "towards --rtol)")
    s.add_argument("--rtol", type=float, default=None,
                   help="regenerate: the error estimate to refine to, as a share of the fuel (default 0.0025)")
    s.add_argument("--out", help="regenerate: write the store here instead of the shipped location")
    s.add_argument("--force", action="store_true",
                   help="regenerate: solve every case again, also those whose stored baseline matches the code")
    s.add_argument("--cases", metavar="NAME[,NAME]",
                   help="regenerate: solve only these cases again; the others are kept where their stored baseline "
                        "matches the code, also one that stopped short of --rtol")
    d = DrawSettings()
    s.add_argument("--osm", help="draw: the OpenStreetMap extract (.osm or .osm.pbf)")
    s.add_argument("--routes", type=int, default=d.n_routes, help="draw: routes to draw (default %(default)s)")
    s.add_argument("--seed", type=int, default=d.seed, help="draw: the seed of the draw and the split "
                                                            "(default %(default)s)")
    s.add_argument("--length-km", default=f"{d.min_length_m / 1e3:g}:{d.max_length_m / 1e3:g}", metavar="MIN:MAX",
                   help="draw: route lengths kept, km (default %(default)s)")
    s.add_argument("--test-share", type=float, default=d.test_share,
                   help="draw: share of the cases held out as NAME-test (default %(default)s)")
    s.add_argument("--transmission", choices=("ft", "cvt"), default=d.transmission,
                   help="draw: the routes' transmission (default %(default)s)")
    s.set_defaults(func=run)


def run(args) -> int:
    from ..closed_loop.suite import SUITES, suite_cases
    if args.name is not None:
        args.suite = args.name
    if args.action == "draw":
        return _draw(args)
    if args.directory is not None and args.action != "export":
        raise InputError(f"suite {args.action}: unexpected argument {args.directory!r} (a folder is for export)")
    if args.action == "list":
        return _list(args, SUITES if args.name is None else {args.suite: suite_cases(args.suite)})
    if args.action == "export":
        return _export(args)
    from ..base.records import check_range
    from ..closed_loop.baselines import RECORD_RTOL, record_status, regenerate_record
    cases = suite_cases(args.suite)
    origins = list(dict.fromkeys(c.origin for c in cases))
    if args.action == "regenerate":
        rtol = RECORD_RTOL if args.rtol is None else args.rtol
        check_range("--rtol", rtol, 1e-5, 0.5)
        kw = {"say": lambda text: None} if args.quiet else {}
        # the suite named, not the suites its cases come from: one that extends another is refused
        only = None if args.cases is None else [c.strip() for c in args.cases.split(",") if c.strip()]
        path = regenerate_record(args.suite, args.grid, rtol, args.out, progress=not args.quiet, force=args.force,
                                 only=only, **kw)
        if not args.json:
            print(f"wrote {path}")
    names = {c.name for c in cases}
    rows = [r for o in origins for r in record_status(o) if r["case"] in names]
    if args.json:
        # one JSON document (regenerate: where it wrote, then the same rows as baselines)
        written = {"written": str(path)} if args.action == "regenerate" else {}
        print(json.dumps(written | {"suite": args.suite, "baselines": rows}, indent=2))
        return 0
    print(f"suite {args.suite}: baselines of record")
    print("| case | grid | fuel [g] | error estimate [g] | [%] | matches this code | solved (UTC) |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        if not r["shipped"]:
            print(f"| {r['case']} | none shipped | | | | | |")
            continue
        est = "n/a" if r["fuel_error_estimate_g"] is None else f"{r['fuel_error_estimate_g']:.3f}"
        pct = "n/a" if r["error_pct"] is None else f"{r['error_pct']:.3f}"
        print(f"| {r['case']} | {r['grid']} | {r['fuel_g']:.3f} | {est} | {pct} | "
              f"{'yes' if r['matches_code'] else 'no: solved again on use'} | {r['solved_utc']} |")
    return 0


def _draw(args) -> int:
    import re
    from pathlib import Path
    from ..base.records import check_range
    from ..closed_loop.draw import write_route_suite
    if args.name is None or args.directory is None or args.osm is None:
        raise InputError("suite draw: expected NAME DIR --osm FILE (the new suite's name, the folder of its files, "
                         "the extract), e.g. dp-hev suite draw mine suites --osm city.osm.pbf")
    if not re.fullmatch(r"[A-Za-z0-9_-]+", args.name):
        raise InputError(f"suite draw: NAME {args.name!r}: allowed letters, digits, '-' and '_' (it names files)")
    out = Path(args.directory)
    if not out.is_dir():
        raise InputError(f"{out}: not a directory (create it first)")
    if not Path(args.osm).is_file():
        raise InputError(f"--osm {args.osm}: file not found")
    existing = [p for p in (out / f"{args.name}.toml", out / args.name) if p.exists()]
    if existing and not args.overwrite:
        raise InputError(f"{existing[0]}: exists; pass --overwrite to draw the suite again")
    check_range("--routes", args.routes, 1, 1000)
    check_range("--test-share", args.test_share, 0.0, 1.0, lo_open=True, hi_open=True)
    try:
        lo, hi = (float(x) for x in args.length_km.split(":"))
    except ValueError:
        raise InputError(f"--length-km {args.length_km!r}: expected MIN:MAX in km, e.g. 1:6") from None
    if not (0.1 <= lo < hi <= 100):
        raise InputError(f"--length-km {args.length_km}: allowed 0.1 <= MIN < MAX <= 100 km")
    settings = DrawSettings(n_routes=args.routes, seed=args.seed, min_length_m=lo * 1e3, max_length_m=hi * 1e3,
                            test_share=args.test_share, transmission=args.transmission)
    import sys
    say = (lambda text: None) if args.quiet else (lambda text: print(f"dp-hev: {text}", file=sys.stderr, flush=True))
    facts = write_route_suite(args.osm, out, out, args.name, settings, say=say)
    if args.json:
        print(json.dumps(facts, indent=2))
    else:
        print(f"wrote {out / args.name}.toml ({len(facts['routes'])} routes), {args.name}-train.toml "
              f"({len(facts['train'])} cases), {args.name}-test.toml ({len(facts['test'])} cases) and the routes in "
              f"{out / args.name}/; next: dp-hev suite regenerate --suite {out / args.name}.toml")
    return 0


def _export(args) -> int:
    from ..closed_loop.suite_export import export_suite
    name = args.suite
    if args.directory is None:
        raise InputError("suite export: expected NAME DIR (the suite and the folder to write), e.g. "
                         "dp-hev suite export city-test city-test-cases")
    facts = export_suite(name, args.directory, overwrite=args.overwrite)
    if args.json:
        print(json.dumps({"written": args.directory, "suite": name, "cases": len(facts["cases"])}))
    else:
        n_route = sum(r["kind"] == "route" for r in facts["cases"])
        print(f"wrote {args.directory}: {n_route} route scenarios, {len(facts['cases']) - n_route} cycle CSVs and "
              f"cases.json (suite {name})")
    return 0


def _list(args, SUITES) -> int:
    if args.json:
        print(json.dumps({name: [{"case": c.name, "kind": c.kind, "source": c.source, "transmission": c.transmission,
                                  "from_s": c.from_s, "until_s": c.until_s, "description": c.description} for c in cases]
                          for name, cases in SUITES.items()}, indent=2))
        return 0
    for name, cases in SUITES.items():
        print(f"suite {name}:")
        for c in cases:
            window = ("" if c.until_s is None and c.from_s is None else
                      f" ({c.from_s or 0:g}-{'end' if c.until_s is None else f'{c.until_s:g}'} s)")
            print(f"  {c.name:20s} {c.kind:6s} {c.source}{window} "
                  f"{c.transmission.upper():4s} {c.description}")
    return 0
