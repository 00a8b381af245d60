"""``dp-hev plot``: the figure of one or several stored runs, without writing Python."""

from __future__ import annotations

from pathlib import Path

from ..errors import InputError
from .options import common

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    s = sub.add_parser("plot", help="draw stored runs: speed and limit, SoC, ratio, powers, motor operating points",
                       parents=common("overwrite"))
    s.add_argument("stores", nargs="+", metavar="STORE", help="run stores (several: overlaid, the first one's "
                                                              "operating points on its motor map)")
    s.add_argument("--x", choices=("distance", "time"), default=None,
                   help="the x axis (default: distance for routes, time when any store is a drive cycle)")
    s.add_argument("--out", default=None, help="figure file, .png/.pdf/.svg (default: the first store's path with .png)")
    s.add_argument("--label", action="append", default=None,
                   help="a legend label per store, in order (default: the store names)")
    s.add_argument("--no-motor-map", action="store_true", help="leave out the motor-map panel")
    s.set_defaults(func=run)


def run(args) -> int:
    import matplotlib
    matplotlib.use("Agg")
    from ..analysis.plotting import plot_runs, save_figure
    from ..model.motor_map import motor_efficiency_map
    from ..model.parameters import parameters_from_dict
    from ..runs.store import open_run_group, open_trajectory
    stores = [Path(s) for s in args.stores]
    labels = args.label or [s.name.removesuffix(".zarr") for s in stores]
    if len(labels) != len(stores):
        raise InputError(f"--label given {len(labels)} times for {len(stores)} stores; allowed one per store")
    trajs = {}
    for s, lab in zip(stores, labels):
        open_run_group(s)
        trajs[lab] = open_trajectory(s).load()
    cycles = [lab for lab, t in trajs.items() if "distance" not in t.dims]
    x = args.x or ("time" if cycles else "distance")
    if x == "distance" and cycles:
        raise InputError(f"--x distance: {cycles[0]} is a drive cycle, which has no distance axis; allowed --x time")
    out = Path(args.out) if args.out else stores[0].with_suffix(".png")
    if out.suffix.lower() not in (".png", ".pdf", ".svg"):
        raise InputError(f"--out {out}: allowed a .png, .pdf or .svg file")
    if out.exists() and not args.overwrite:
        raise InputError(f"{out}: exists; use --overwrite to replace it")
    mmap = None
    if not args.no_motor_map:
        params = parameters_from_dict(open_run_group(stores[0]).attrs["parameters"], where=f"{stores[0]} parameters")
        mmap = motor_efficiency_map(params)
    fig = plot_runs(trajs, x=x, motor_map=mmap, title=", ".join(labels))
    save_figure(fig, out, dpi=110)
    print(f"wrote {out}")
    return 0
