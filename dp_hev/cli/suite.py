"""``dp-hev suite list``: the scored suites of closed-loop controller cases."""

from __future__ import annotations

import json

from .options import common

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    s = sub.add_parser("suite", help="the scored suites of controller cases (list)", parents=common("json"))
    s.add_argument("action", choices=("list",), help="list the suites and their cases")
    s.set_defaults(func=run)


def run(args) -> int:
    from ..closed_loop.suite import SUITES
    if args.json:
        print(json.dumps({name: [{"case": c.name, "kind": c.kind, "source": c.source, "transmission": c.transmission,
                                  "until_s": c.until_s, "description": c.description} for c in cases]
                          for name, cases in SUITES.items()}, indent=2))
        return 0
    for name, cases in SUITES.items():
        print(f"suite {name}:")
        for c in cases:
            print(f"  {c.name:20s} {c.kind:6s} {c.source}{'' if c.until_s is None else f' (0-{c.until_s:g} s)'} "
                  f"{c.transmission.upper():4s} {c.description}")
    return 0
