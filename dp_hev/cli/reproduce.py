"""``dp-hev reproduce``: the paper's CVT-vs-FT study (figures, run stores, results.md/json)."""

from __future__ import annotations

import json
from pathlib import Path

from ..errors import InputError
from .options import common, workers

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    s = sub.add_parser("reproduce", help="reproduce the paper's CVT-vs-FT study: figures, run stores, results.md/json",
                       parents=common("cluster", "json", "quiet", grid="default"))
    s.add_argument("--out", help="output directory (default reproduce-GRID); matching runs already there are reused")
    s.set_defaults(func=run)


def run(args) -> int:
    from ..dp.grid import load_grid
    from ..studies.reproduce import format_table, reproduce
    grid = load_grid(args.grid)
    out = Path(args.out or f"reproduce-{grid.name}")
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: exists and is not a directory; choose another --out")
    if not out.parent.exists():
        raise InputError(f"{out}: parent directory {out.parent} does not exist")
    n = workers(args)
    res = reproduce(out, grid, progress=not args.quiet, workers=n, scheduler=args.scheduler)
    if args.json:
        print(json.dumps(res, indent=2))
        return 0
    print(format_table(res["table"]))
    print(f"\n{len(res['runs'])} runs ({sum(r['reused'] for r in res['runs'])} reused) in "
          f"{res['wall_time_s']:.0f} s; figures, stores and results.md/json in {out}/")
    return 0
