"""``dp-hev bench``: the Bellman kernel and end-to-end solves, ratios printed side by side."""

from __future__ import annotations

import json

from .options import common

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    s = sub.add_parser("bench", help="benchmark the Bellman kernel and end-to-end solves", parents=common("json", "quiet"))
    s.add_argument("--quick", action="store_true", help="kernel benchmark and the straight only")
    s.set_defaults(func=run)


def run(args) -> int:
    from ..studies.bench import format_benchmark, run_benchmark
    res = run_benchmark(quick=args.quick, progress=not args.quiet)
    print(json.dumps(res, indent=2) if args.json else format_benchmark(res))
    return 0
