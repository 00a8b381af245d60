"""``dp-hev score``: run a closed-loop controller on a suite and score it against the DP baselines."""

from __future__ import annotations

import json
import os
import sys

from .options import common

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    s = sub.add_parser("score", help="run a closed-loop controller on a suite and score it against the DP baselines",
                       description="Run a closed-loop controller on a suite and score it against the DP baselines: "
                                   "by default the shipped baselines of record (--grid record; dp-hev suite "
                                   "baselines lists them), else baselines solved on --grid and cached. Each case "
                                   "runs on the stages of its baseline's grid.",
                       parents=common("json", "quiet"))
    s.add_argument("--grid", default="record",
                   help="record (default: the shipped baselines of record, each on the grid it records), or a grid "
                        "to solve the baselines on: a shipped name or a path to a grid .toml")
    s.add_argument("controller", help="MODULE:ATTR of a controller class, factory or object, e.g. "
                                      "dp_hev.controllers:AdaptiveEcms")
    s.add_argument("--suite", default="standard",
                   help="suite name (dp-hev suite list; default standard) or a path to a suite .toml")
    s.add_argument("--cases", help="only these cases of the suite, comma-separated")
    s.add_argument("--out", help="directory for results.json, trajectories.zarr and gaps.png")
    s.set_defaults(func=run)


def run(args) -> int:
    from ..base.progress import progress_bar
    from ..closed_loop.suite import format_leaderboard, load_controller, score, write_score_outputs
    # like ``python -m``: a controller module in the working directory imports (the console script's sys.path
    # starts with its own directory, not the working one)
    if os.getcwd() not in sys.path:
        sys.path.insert(0, os.getcwd())
    factory = load_controller(args.controller)
    only = [c.strip() for c in args.cases.split(",")] if args.cases else None
    res = score(factory, args.suite, args.grid, only, progress=None if args.quiet else progress_bar)
    files = write_score_outputs(res, args.out, args.controller) if args.out else {}
    if args.json:
        from ..base.zarr_io import json_safe
        print(json.dumps(json_safe({k: v for k, v in res.items() if not k.startswith("_")} | {"files": files}), indent=2))
    else:
        print(format_leaderboard(res, args.controller))
        for v in files.values():
            print(f"wrote {v}")
    failed = [r for r in res["rows"] if "error" in r]
    for r in failed:
        print(f"dp-hev: case {r['case']} failed: {r['error']}", file=sys.stderr)
    return 1 if failed else 0
