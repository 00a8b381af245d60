"""A synthetic GPS track of a known road, with a receiver's faults, for the route-robustness tests.

The road: 3 km, a gentle S-bend (radii ~400 m), flat for 500 m, then climbing at 4 % for 1.5 km through
parabolic vertical curves of 300 m, then flat. The receiver: a fix every ~8 m (1 Hz at ~30 km/h) with 1.5 m
horizontal jitter, elevation with 3 m of white noise plus a 3 m slow wander (knots ~1 km apart) (GPS vertical error is 1.5-3x
the horizontal and drifts over minutes), a stop where the same fix repeats, the track split over two
``trk`` (one with two ``trkseg``) and an empty ``trk``.
"""

import numpy as np

LENGTH_M = 3000.0


def true_road(s):
    """(x, y, z, grade) of the known road at distances ``s`` (m); ``grade = dz/ds``."""
    s = np.asarray(s, float)
    heading = 0.35 * np.sin(2 * np.pi * s / LENGTH_M)           # S-bend
    ds = np.gradient(s) if s.size > 1 else np.ones(1)
    x = np.cumsum(np.cos(heading) * ds) - np.cos(heading[0]) * ds[0]
    y = np.cumsum(np.sin(heading) * ds) - np.sin(heading[0]) * ds[0]
    g_max, a, b, curve = 0.04, 500.0, 2000.0, 300.0
    # grade: ramps linearly over each vertical curve (parabolic elevation), constant in between
    grade = g_max * np.clip((s - a) / curve, 0, 1) * np.clip((b + curve - s) / curve, 0, 1)
    z = 100.0 + np.concatenate([[0.0], np.cumsum(0.5 * (grade[1:] + grade[:-1]) * np.diff(s))])
    return x, y, z, grade


def noisy_points(seed=1):
    """(lat, lon, ele) of the receiver's fixes, and the index where the stop's repeated fixes start."""
    rng = np.random.default_rng(seed)
    s = np.arange(0.0, LENGTH_M + 1e-9, 8.0)
    s = np.concatenate([s[:150], np.full(6, s[150]), s[150:]])     # standing still: the fix repeats
    x, y, z, _ = true_road(np.linspace(0, LENGTH_M, 30001))
    fine = np.linspace(0, LENGTH_M, 30001)
    px, py, pz = (np.interp(s, fine, q) for q in (x, y, z))
    jitter = rng.normal(0.0, 1.5, (2, s.size))
    jitter[:, 150:156] = jitter[:, 150:151]                            # a repeated fix is the same point
    wander = np.interp(s, np.linspace(0, LENGTH_M, 4), rng.normal(0.0, 3.0, 4))   # knots ~1 km apart
    ele = pz + rng.normal(0.0, 3.0, s.size) + wander
    ele[150:156] = ele[150]
    lat0, lon0 = 46.5, 11.3
    lat = lat0 + np.degrees((py + jitter[1]) / 6367000.0)
    lon = lon0 + np.degrees((px + jitter[0]) / (6388000.0 * np.cos(np.radians(lat0))))
    return lat, lon, ele


def gpx_text(lat, lon, ele, splits=(120, 260)):
    """A GPX 1.1 file: points split into trk 1 (two trkseg at ``splits[0]``), an empty trk, and trk 2."""
    def pts(a, b):
        return "".join(f'<trkpt lat="{lat[i]:.8f}" lon="{lon[i]:.8f}"><ele>{ele[i]:.1f}</ele></trkpt>\n'
                       for i in range(a, b))
    i, j = splits
    return ('<?xml version="1.0"?>\n<gpx version="1.1" creator="test" xmlns="http://www.topografix.com/GPX/1/1">\n'
            f"<trk><name>one</name><trkseg>{pts(0, i)}</trkseg><trkseg>{pts(i, j)}</trkseg></trk>\n"
            "<trk><name>empty</name><trkseg></trkseg></trk>\n"
            f"<trk><name>two</name><trkseg>{pts(j, lat.size)}</trkseg></trk>\n</gpx>\n")


def true_grade_at(route):
    """The known road's grade at each sample of ``route`` (matched by nearest point in the plane)."""
    from scipy.spatial import cKDTree
    s = np.linspace(0, LENGTH_M, 30001)
    x, y, _, g = true_road(s)
    # the route's frame is centred on its first (jittered) fix: align it with the road's by its start
    _, i = cKDTree(np.column_stack([x - x[0], y - y[0]])).query(np.column_stack([route.x_m - route.x_m[0],
                                                                              route.y_m - route.y_m[0]]))
    return g[i]
