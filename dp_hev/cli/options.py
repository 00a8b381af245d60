"""The command line's shared pieces: the one-line-error parser, the common options, small helpers.

Every option that several commands take is defined once here, with one help text; a command builds its
parser from these parents (:func:`common`) and adds only what is its own.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from ..errors import InputError

__all__ = ["Parser", "common", "parameters_arg", "workers", "peak_rss_bytes", "estimate_line", "default_store_name"]

GRIDS = "coarse, default, legacy, fine"


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors (``dp-hev: error: ...``, exit 2) instead of usage + message."""

    def error(self, message):  # noqa: D401 - argparse API
        self.exit(2, f"dp-hev: error: {message} (see '{self.prog} --help')\n")


def _parent() -> argparse.ArgumentParser:
    return argparse.ArgumentParser(add_help=False)


def _json(p):
    p.add_argument("--json", action="store_true", help="print the result as JSON instead of text")


def _quiet(p):
    p.add_argument("--quiet", action="store_true", help="no progress (bar or lines) on stderr")


def _scenario(p):
    p.add_argument("scenario", help="shipped scenario name or path to a scenario .toml")


def _transmission(p):
    p.add_argument("--transmission", choices=("ft", "cvt"), help="override the scenario's transmission")


def _parameters(p):
    p.add_argument("--parameters", help="parameter set name (series-hev, series-hev-epower) or path to a parameter "
                                        ".toml; overrides the scenario's")


def _ratio_mode(p):
    p.add_argument("--ratio-mode", choices=("fixed", "free", "state"),
                   help="ratio handling: fixed (FT), free (CVT, optimal per stage), state (CVT, rate-limited); "
                        "default fixed for FT, state for CVT")


def _overwrite(p):
    p.add_argument("--overwrite", action="store_true", help="replace existing output (store, checkpoint or files)")


def _cluster(p):
    p.add_argument("--workers", type=int, help="local Dask worker processes (default: half the CPUs, at least 1; "
                                               "1 = everything in this process)")
    p.add_argument("--scheduler", help="address of a running dask scheduler (instead of local workers)")


def _retry_failed(p):
    p.add_argument("--retry-failed", action="store_true", help="solve recorded failures again")


_OPTIONS = {"json": _json, "quiet": _quiet, "scenario": _scenario, "transmission": _transmission,
            "parameters": _parameters, "ratio_mode": _ratio_mode, "overwrite": _overwrite, "cluster": _cluster,
            "retry_failed": _retry_failed}


def common(*names: str, grid: str | None = None) -> list[argparse.ArgumentParser]:
    """Parent parsers for the common options ``names`` (keys of ``_OPTIONS``), and ``--grid`` when a default is given.

    Fresh parsers per call: argparse shares a parent's actions with its children, so a per-command default set on
    one child would leak into the others.
    """
    parents = []
    for name in names:
        p = _parent()
        _OPTIONS[name](p)
        parents.append(p)
    if grid is not None:
        p = _parent()
        p.add_argument("--grid", default=grid,
                       help=f"grid: a shipped name ({GRIDS}) or path to a grid .toml (default: %(default)s)")
        parents.append(p)
    return parents


def parameters_arg(args):
    """The parameter set named by ``--parameters`` (overriding the scenario's), or None."""
    if getattr(args, "parameters", None) is None:
        return None
    from ..model.parameters import load_parameters
    return load_parameters(args.parameters)


def workers(args) -> int:
    """``--workers`` checked against ``--scheduler``; default half the CPUs (each worker then runs two Numba
    threads: on 2 cores one in-process worker was faster than two processes, docs/performance.md)."""
    if args.workers is not None and args.scheduler:
        raise InputError("--workers and --scheduler: give one (a scheduler brings its own workers)")
    n = max(1, (os.cpu_count() or 2) // 2) if args.workers is None else args.workers
    if not 1 <= n <= 256:
        raise InputError(f"--workers {n}: allowed 1-256")
    return n


def peak_rss_bytes() -> int:
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # Linux reports KiB


def default_store_name(sc, mode, grid) -> Path:
    return Path(f"{sc.name}_{sc.transmission}_{mode}_{grid.name}.zarr")


def estimate_line(s: dict) -> str:
    """The discretisation-error estimate of a summary, in words."""
    err = s.get("fuel_error_estimate_g")
    if err is None:
        return f"none: {s.get('error_estimate_note', 'not computed')}"
    rl = s.get("rate_limit") or {}
    repair = (f" plus the rate-limit repair cost {max(rl['repair_cost_g'], 0.0):.2f} g"
              if rl.get("method") == "repair" else "")
    return (f"+-{err:.2f} g ({err / s['fuel_g']:.2%}): the optimum lies in [{s['fuel_lower_estimate_g']:.2f}, "
            f"{s['fuel_g']:.2f}] g (two-grid GCI against {s['error_estimate_grid']}{repair})")
