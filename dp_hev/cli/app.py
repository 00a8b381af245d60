"""The ``dp-hev`` entry point: the parser of every command, and the one place where errors become exit codes."""

from __future__ import annotations

import argparse
import gc
import os
import sys
import warnings

from .._version import __version__
from ..errors import InputError
from . import (bench, compare, convergence, export, front, info, motor_map, plot, reproduce, rollout, route,
               score, solve, suite, sweep, vehicle)
from .options import Parser

__all__ = ["main", "build_parser", "script"]

#: the commands, in the order ``dp-hev --help`` lists them; each module has ``add_parser(sub)`` and ``run(args)``
COMMANDS = (info, route, vehicle, motor_map, solve, rollout, export, plot, reproduce, compare, convergence, sweep, front,
            suite, score, bench)


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="dp-hev", description="Global-optimum DP baselines for series-HEV energy "
                                          "management with a fixed transmission (FT) or a CVT.")
    p.add_argument("--version", action="version", version=f"dp_hev {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=Parser)
    for command in COMMANDS:
        command.add_parser(sub)
    return p


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    """Our warnings (a suspicious route, ...) as one ``dp-hev: warning:`` line; others as Python prints them."""
    from ..mission.route import RouteWarning
    if issubclass(category, RouteWarning):
        print(f"dp-hev: warning: {message}", file=sys.stderr)
    else:
        sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))


def main(argv: list[str] | None = None) -> int:
    """Run one command; the exit status (0, 1 for a failed score case, 2 for a user error, 130 for Ctrl-C)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    warnings.showwarning = _one_line_warning
    try:
        rc = args.func(args)
        sys.stdout.flush()     # inside the try: a closed pipe surfaces here, not at interpreter exit
        return rc
    except InputError as err:
        print(f"dp-hev: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("dp-hev: interrupted; no incomplete store was left behind (an interrupted solve continues with "
              "--resume)", file=sys.stderr)
        return 130
    except MemoryError:
        print("dp-hev: error: out of memory; use a coarser grid", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # the reader went away (`dp-hev info ... | head`): stop quietly, as the Python docs advise
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1


def script() -> int:
    """The console script: :func:`main`, then a quick exit.

    The interpreter's last garbage collection walks every object xarray, pandas and Numba made at import
    (0.2 s on a 2-core machine); :func:`gc.freeze` moves them out of its reach. Only here, never in
    :func:`main`: a process that goes on (a test calling ``main``) must keep collecting them.
    """
    rc = main()
    gc.freeze()
    return rc
