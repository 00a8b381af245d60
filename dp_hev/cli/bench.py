"""``dp-hev bench``: the Bellman kernel and end-to-end solves, ratios printed side by side."""

from __future__ import annotations

import json

from .options import common

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    s = sub.add_parser("bench", help="benchmark the Bellman kernel and end-to-end solves", parents=common("json", "quiet"))
    g = s.add_mutually_exclusive_group()
    g.add_argument("--quick", action="store_true",
                   help="the kernels, start-up, the drive cycle and three short solves (straight FT, rural FT, rural "
                        "CVT free) only")
    g.add_argument("--full", action="store_true",
                   help="also the legacy grid's four solves (the plain DP of 0.3: its rural CVT state solve takes "
                        "minutes), for the default/legacy time ratios")
    s.set_defaults(func=run)


def run(args) -> int:
    from ..studies.bench import format_benchmark, run_benchmark
    res = run_benchmark(quick=args.quick, progress=not args.quiet, full=args.full)
    print(json.dumps(res, indent=2) if args.json else format_benchmark(res))
    return 0
