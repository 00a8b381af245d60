"""``dp-hev convergence``: the DP's fuel on refined grids against the continuous optimum on its own mesh."""

from __future__ import annotations

import json

from ..errors import InputError
from .options import common

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    s = sub.add_parser("convergence", help="DP fuel on refined grids against the continuous optimum",
                       description="DP fuel on refined grids against the continuous optimum. The grid's speed and SoC "
                                   "steps are refined (a banded grid keeps its number of levels).",
                       parents=common("scenario", "transmission", "ratio_mode", "json", "quiet", grid="legacy"))
    s.add_argument("--factors", default="0.5,1,2", help="refinement factors of the grid's speed and SoC steps")
    s.add_argument("--png", help="write the log-log plot of the gap here")
    s.set_defaults(func=run)


def run(args) -> int:
    from ..continuous.convergence import convergence_study, plot_convergence
    from ..dp.grid import load_grid
    try:
        factors = tuple(float(x) for x in args.factors.split(","))
    except ValueError:
        raise InputError(f"--factors {args.factors!r}: expected comma-separated numbers, e.g. 0.5,1,2") from None
    if not factors or any(not (0.1 <= f <= 16) for f in factors):
        raise InputError(f"--factors {args.factors!r}: each factor must be in [0.1, 16]")
    rows = convergence_study(args.scenario, transmission=args.transmission, ratio_mode=args.ratio_mode,
                             factors=factors, base=load_grid(args.grid), progress=not args.quiet)
    if args.png:
        import matplotlib
        matplotlib.use("Agg")
        fig = plot_convergence({f"{args.scenario} {args.transmission or ''}".strip(): rows})
        fig.savefig(args.png, dpi=120)
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    ref = rows[0]["reference"]
    meshes = ", ".join(f"{m['stages']} stages: {m['fuel_g']:.3f} g" for m in ref["meshes"])
    print(f"continuous reference (own mesh, target trip time {ref['trip_time_s']:.2f} s): {ref['fuel_g']:.3f} g "
          f"({'converged' if ref['converged'] else 'NOT converged'} at {ref['rtol']:.2%}; meshes {meshes})")
    print("| stages | speed step [m/s] | SoC step | DP fuel [g] | estimate E [g] | bracket holds | gap to reference [%] "
          "| continuous on the DP's stages [g] | DP time [s] | IPOPT |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        e = r["fuel_error_estimate_g"]
        holds = "-" if r["bracket_holds"] is None else ("yes" if r["bracket_holds"] else "NO")
        print(f"| {r['stages']} | {r['speed_step_m_per_s']:g} | {r['soc_step']:g} | {r['dp_fuel_g']:.3f} "
              f"| {'-' if e is None else f'{e:.3f}'} | {holds} "
              f"| {r['gap_pct']:+.3f} | {r['continuous_dp_stages_fuel_g']:.3f} | {r['dp_wall_s']:.1f} | {r['ipopt_status']} |")
    return 0
