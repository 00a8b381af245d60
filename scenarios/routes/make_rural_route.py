"""Generate ``rural-6.8km.gpx``: a synthetic flat rural road of 6.8 km (run once; the GPX is shipped).

The road is built the way road designers lay out alignments: straights, circular arcs of radius
30-600 m, and clothoid transitions (curvature linear in distance) between them. The centre line is
integrated at 1 m, placed near Trento (46.07 N, 11.12 E), and written as a GPX track sampled every
10 m, like a digitised map trace.

Usage: ``python scenarios/routes/make_rural_route.py``
"""

from pathlib import Path

import numpy as np

from dp_hev.route import unproject_lat_lon, write_gpx

LENGTH_M = 6800.0
# (kind, length of the arc or straight in m, radius in m (+left/-right), transition length in m)
LAYOUT = [
    ("straight", 600, 0, 0), ("arc", 250, +400, 40), ("straight", 400, 0, 0), ("arc", 180, -150, 40),
    ("straight", 300, 0, 0), ("arc", 60, +35, 20), ("straight", 500, 0, 0), ("arc", 300, -600, 50),
    ("straight", 650, 0, 0), ("arc", 200, +250, 40), ("straight", 150, 0, 0), ("arc", 70, -40, 20),
    ("straight", 550, 0, 0), ("arc", 150, +120, 30), ("straight", 450, 0, 0), ("arc", 250, -300, 40),
    ("straight", 350, 0, 0), ("arc", 50, +30, 20),
]


def curvature_profile(step=1.0):
    kappa = []
    for kind, length, radius, trans in LAYOUT:
        if kind == "straight":
            kappa += [0.0] * int(length / step)
        else:
            k = 1.0 / radius
            ramp = np.linspace(0, k, int(trans / step), endpoint=False)
            kappa += list(ramp) + [k] * int(length / step) + list(ramp[::-1])
    rest = LENGTH_M - len(kappa) * step
    if rest < 100:
        raise SystemExit(f"layout too long for {LENGTH_M} m (rest {rest} m)")
    kappa += [0.0] * int(round(rest / step))
    return np.array(kappa), step


def main():
    kappa, step = curvature_profile()
    heading = np.concatenate([[0.0], np.cumsum(kappa) * step]) + np.radians(30.0)
    x = np.concatenate([[0.0], np.cumsum(np.cos(heading[:-1]) * step)])
    y = np.concatenate([[0.0], np.cumsum(np.sin(heading[:-1]) * step)])
    idx = np.arange(0, len(x), 10)
    if idx[-1] != len(x) - 1:
        idx = np.append(idx, len(x) - 1)
    lat, lon = unproject_lat_lon(x[idx], y[idx], (46.07, 11.12))
    out = Path(__file__).with_name("rural-6.8km.gpx")
    write_gpx(out, lat, lon, elevation=np.full(len(idx), 200.0), name="rural-6.8km (synthetic)")
    print(f"wrote {out}: {len(idx)} points, {len(kappa) * step:.0f} m, max curvature {kappa.max():.4f} 1/m")


if __name__ == "__main__":
    main()
