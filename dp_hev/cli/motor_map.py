"""``dp-hev motor-map``: the PMS motor's efficiency map as a Zarr store and/or a figure."""

from __future__ import annotations

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    s = sub.add_parser("motor-map", help="compute the PMS motor efficiency map (Zarr store and/or PNG)")
    s.add_argument("--parameters", default="series-hev", help="parameter set name or path (default series-hev)")
    s.add_argument("--out", help="Zarr store to write")
    s.add_argument("--png", help="PNG figure to write")
    s.set_defaults(func=run)


def run(args) -> int:
    from ..base.zarr_io import check_destination
    from ..model.motor_map import motor_efficiency_map, write_motor_map
    from ..model.parameters import load_parameters
    params = load_parameters(args.parameters or "series-hev")
    out = check_destination(args.out, overwrite=True) if args.out else None
    ds = motor_efficiency_map(params)
    if out is not None:
        write_motor_map(ds, out)
        print(f"wrote {out} (efficiency over {ds.sizes['speed']} speeds x {ds.sizes['torque']} torques)")
    if args.png:
        import matplotlib
        matplotlib.use("Agg")
        from ..analysis.plotting import plot_motor_map
        ax = plot_motor_map(ds)
        ax.figure.savefig(args.png, dpi=130)
        print(f"wrote {args.png}")
    eff = ds.efficiency
    peak = eff.where(eff == eff.max(), drop=True)
    print(f"peak efficiency {float(eff.max()):.4f} at {float(peak.speed[0]):.0f} rad/s, {float(peak.torque[0]):.0f} N m; "
          f"torque limit {float(ds.torque_max.max()):.1f} N m")
    return 0
