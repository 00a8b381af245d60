import json

import numpy as np
import pytest

from dp_hev.errors import InputError
from dp_hev.mission.scenario import load_scenario
from dp_hev.mission.route import (Centreline, build_route, load_centreline, project_lat_lon, straight_centreline,
                          unproject_lat_lon, write_geojson, write_gpx)


def _circle(radius, arc_m, step):
    phi = np.arange(0, arc_m / radius, step / radius)
    return radius * np.sin(phi), radius * (1 - np.cos(phi))


@pytest.mark.parametrize("radius", [60.0, 200.0, 600.0])
def test_circle_curvature_within_1_percent(radius):
    x, y = _circle(radius, 800.0, 2.0)
    r = build_route(Centreline(x, y), spacing_m=1.0, smoothing_m=5.0)
    inner = (r.s_m > 60) & (r.s_m < r.length_m - 60)
    np.testing.assert_allclose(r.curvature_per_m[inner], 1 / radius, rtol=0.01)


def test_straight_has_zero_curvature():
    r = build_route(straight_centreline(1000.0))
    assert r.length_m == pytest.approx(1000.0)
    assert np.max(np.abs(r.curvature_per_m)) < 1e-12


def test_curvature_limit_applied():
    x, y = _circle(5.0, 25.0, 0.5)   # radius 5 m: 0.2 1/m > 0.1
    r = build_route(Centreline(x, y), spacing_m=0.5, smoothing_m=0.0, curvature_limit_per_m=0.1)
    assert r.max_curvature_per_m == pytest.approx(0.1)


def _geo_circle():
    x, y = _circle(150.0, 600.0, 10.0)
    lat, lon = unproject_lat_lon(x, y, (46.0, 11.0))
    return x, y, lat, lon


def test_projection_round_trip():
    x, y, lat, lon = _geo_circle()
    xp, yp, origin = project_lat_lon(lat, lon)
    np.testing.assert_allclose(xp, x, atol=1e-6)
    np.testing.assert_allclose(yp, y, atol=1e-6)
    assert origin == pytest.approx((46.0, 11.0))


@pytest.mark.parametrize("fmt", ["gpx", "geojson"])
def test_geographic_round_trip(tmp_path, fmt):
    x, y, lat, lon = _geo_circle()
    ele = np.linspace(100, 110, x.size)
    path = tmp_path / f"r.{fmt}"
    (write_gpx if fmt == "gpx" else write_geojson)(path, lat, lon, ele)
    line = load_centreline(path)
    np.testing.assert_allclose(line.x_m, x, atol=1e-3)
    np.testing.assert_allclose(line.y_m, y, atol=1e-3)
    np.testing.assert_allclose(line.elevation_m, ele, atol=0.01)
    r = build_route(line)
    assert np.all(r.sin_grade > 0)          # climbing road: grade kept


def test_gpx_route_points(tmp_path):
    _, _, lat, lon = _geo_circle()
    pts = "".join(f'<rtept lat="{a}" lon="{b}"/>' for a, b in zip(lat, lon))
    p = tmp_path / "r.gpx"
    p.write_text(f'<gpx xmlns="http://www.topografix.com/GPX/1/1"><rte>{pts}</rte></gpx>')
    assert load_centreline(p).x_m.size == lat.size


def test_csv_metric_and_geographic(tmp_path):
    x, y, lat, lon = _geo_circle()
    p = tmp_path / "m.csv"
    p.write_text("x_m,y_m\n" + "".join(f"{a},{b}\n" for a, b in zip(x, y)))
    np.testing.assert_allclose(load_centreline(p).y_m, y)
    p = tmp_path / "g.csv"
    p.write_text("lat,lon\n" + "".join(f"{a:.9f},{b:.9f}\n" for a, b in zip(lat, lon)))
    np.testing.assert_allclose(load_centreline(p).x_m, x, atol=1e-3)


@pytest.mark.parametrize("name,content,fragment", [
    ("a.gpx", "<gpx><trk>", "malformed GPX"),
    ("a.gpx", "<gpx></gpx>", "no track points"),
    ("a.geojson", "{", "malformed GeoJSON"),
    ("a.geojson", json.dumps({"type": "Point", "coordinates": [1, 2]}), "must be a LineString"),
    ("a.csv", "x_m,y_m\n0,0\n1,0\n", "at least 3"),
    ("a.csv", "x_m,y_m\n0,0\n1,0\n1,0\n1,0\n", "2 distinct points"),
    ("a.csv", "u,v\n0,0\n", "needs columns"),
    ("a.csv", "lat,lon\n95,0\n96,0\n97,0\n", "latitude outside"),
    ("a.kml", "x", "unknown route format"),
])
def test_bad_route_files(tmp_path, name, content, fragment):
    p = tmp_path / name
    p.write_text(content)
    with pytest.raises(InputError, match=fragment):
        load_centreline(p)


def test_repeated_points_dropped_not_refused(tmp_path):
    # 0.2 refused repeated points; receivers repeat a fix at standstill, so they are dropped and counted
    p = tmp_path / "a.csv"
    p.write_text("x_m,y_m\n0,0\n1,0\n1,0\n1.005,0\n2,0\n3,0\n")
    line = load_centreline(p)
    assert line.dropped_points == 2 and line.x_m.tolist() == [0, 1, 2, 3]


def test_missing_elevation_filled_along_the_road(tmp_path):
    p = tmp_path / "a.csv"
    p.write_text("x_m,y_m,elevation_m\n0,0,10\n10,0,\n20,0,12\n30,0,13\n")
    with pytest.raises(InputError, match="non-number"):
        load_centreline(p)                    # an empty CSV cell is not a number
    p.write_text("x_m,y_m,elevation_m\n0,0,10\n10,0,nan\n20,0,12\n30,0,13\n")
    np.testing.assert_allclose(load_centreline(p).elevation_m, [10, 11, 12, 13])


def test_curvature_profile_bounds_the_curvature_along_every_sub_interval():
    """Each sub-interval's |curvature| (sampled 100x finer than the route) stays below both of its points."""
    sc = load_scenario("monaco-3.8km")
    r = sc.route
    rng = np.random.default_rng(3)
    edges = np.unique(np.concatenate([np.linspace(0, sc.length_m, 120), rng.uniform(0, sc.length_m, 40)]))
    pts = r.curvature_profile(edges, 8)
    assert pts.shape == (edges.size - 1, 9)
    np.testing.assert_allclose(pts.max(axis=1), r.segment_max_abs_curvature(edges), rtol=0, atol=0)
    for k in range(0, edges.size - 1, 5):
        sub = np.linspace(edges[k], edges[k + 1], 9)
        for i in range(8):
            s = np.linspace(sub[i], sub[i + 1], 101)
            worst = np.abs(np.interp(s, r.s_m, r.curvature_per_m)).max()
            assert worst <= pts[k, i] + 1e-12 and worst <= pts[k, i + 1] + 1e-12
