"""``dp-hev compare``: the DP against the continuous optimum (CasADi + IPOPT) of the same OCP."""

from __future__ import annotations

import json
from pathlib import Path

from ..errors import InputError
from .options import common

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    s = sub.add_parser("compare", help="the DP against the continuous optimum (CasADi + IPOPT) of the same OCP",
                       parents=common("scenario", "transmission", "ratio_mode", "json", "quiet", grid="default"))
    s.add_argument("--formulation", choices=("relaxed", "paper"), default="relaxed",
                   help="relaxed (what the DP solves) or paper (jerk-limited forces; also solves relaxed)")
    s.add_argument("--out", help="DP run store (default SCENARIO_TRANSMISSION_MODE_GRID.zarr; reused when it matches)")
    s.add_argument("--mesh-rtol", type=float,
                   help="the continuous reference is refined until its fuel changes by at most this share between two "
                        "meshes (default 3e-4, dp_hev.continuous.reference.MESH_RTOL)")
    s.add_argument("--max-meshes", type=int,
                   help="meshes of the continuous reference at most, each halving every stage of the one before "
                        "(default 4)")
    s.set_defaults(func=run)


def run(args) -> int:
    from ..continuous.compare import compare, format_comparison
    from ..continuous.reference import MAX_MESHES, MESH_RTOL
    from ..dp.grid import load_grid
    grid = load_grid(args.grid)
    if args.out and not Path(args.out).parent.exists():
        raise InputError(f"{args.out}: parent directory {Path(args.out).parent} does not exist")
    max_meshes = MAX_MESHES if args.max_meshes is None else args.max_meshes
    mesh_rtol = MESH_RTOL if args.mesh_rtol is None else args.mesh_rtol
    if not 1 <= max_meshes <= 6:
        raise InputError(f"--max-meshes {max_meshes}: allowed 1-6 (each mesh halves every stage of the one before)")
    if not 1e-6 <= mesh_rtol <= 0.1:
        raise InputError(f"--mesh-rtol {mesh_rtol:g}: allowed in [1e-06, 0.1]")
    res = compare(args.scenario, grid, transmission=args.transmission, ratio_mode=args.ratio_mode,
                  formulation=args.formulation, store=args.out, progress=not args.quiet,
                  mesh_rtol=mesh_rtol, max_meshes=max_meshes)
    print(json.dumps(res, indent=2) if args.json else format_comparison(res))
    return 0
