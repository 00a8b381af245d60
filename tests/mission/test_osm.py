"""Routes from OpenStreetMap: tag parsing, the road graph, routing, and the scenario it writes."""

import json
from pathlib import Path

import numpy as np
import pytest

from dp_hev.errors import InputError
from dp_hev.mission.osm import (ATTRIBUTION, DEFAULT_LIMITS_KMH, parse_lat_lon, parse_maxspeed, read_road_graph,
                                route_between, route_from_osm, write_route_scenario)
from dp_hev.mission.scenario import load_scenario

MONACO = Path(__file__).parents[1] / "data" / "osm" / "monaco-2020.osm.pbf"
# Fontvieille -> port -> casino -> Larvotto: the shipped scenario's waypoints
FROM, VIA, TO = (43.7300, 7.4155), [(43.7353, 7.4215), (43.7383, 7.4265)], (43.7499, 7.4387)


@pytest.fixture(scope="module")
def monaco():
    return read_road_graph(MONACO)


@pytest.mark.parametrize("tag,kmh,how", [
    ("50", 50.0, "maxspeed=50"), ("30 mph", 30 * 1.609344, "maxspeed=30 mph"), ("20 knots", 37.04, "maxspeed=20 knots"),
    ("50;30", 30.0, "maxspeed=50;30"), ("walk", 10.0, "maxspeed=walk"), ("FR:urban", 50.0, "maxspeed=FR:urban"),
    ("DE:rural", 80.0, "maxspeed=DE:rural"), ("70 km/h", 70.0, "maxspeed=70 km/h"),
    ("none", None, "no numeric limit"), ("signals", None, "no numeric limit"), ("fast", None, "no numeric limit"),
    ("0", None, "no numeric limit"), (None, None, "no maxspeed"),
])
def test_maxspeed_parsing(tag, kmh, how):
    got, note = parse_maxspeed(tag)
    assert (got is None) == (kmh is None)
    if kmh is not None:
        assert got == pytest.approx(kmh)
    assert how in note


def test_graph_keeps_driveable_ways_and_one_way_streets(monaco):
    g = monaco.graph
    assert g.number_of_edges() > 5000
    highways = {d["highway"] for _, _, d in g.edges(data=True)}
    assert not highways & {"footway", "steps", "path", "pedestrian", "construction"}
    one_way = [(a, b) for a, b, d in g.edges(data=True) if not g.has_edge(b, a)]
    assert len(one_way) > 100                     # Monaco's one-way streets are driven one way only
    assert set(monaco.points.values()) <= {"traffic_signals", "stop", "give_way"} and len(monaco.points) > 10


def test_route_follows_the_map_with_piecewise_limits(monaco):
    r = route_between(monaco, [FROM, *VIA, TO])
    assert 3000 < r.length_m < 8000
    assert max(r.snap_m) < 50
    # the limits cover the route without gaps and change along it: 30, 50 and 70 km/h, from the map's tags
    assert r.limits[0].start_m == 0 and r.limits[-1].end_m == pytest.approx(r.length_m)
    assert all(a.end_m == pytest.approx(b.start_m) for a, b in zip(r.limits[:-1], r.limits[1:]))
    assert set(r.limit_shares()) == {30.0, 50.0, 70.0}
    tagged = [s for s in r.limits if s.km_per_h in (30.0, 70.0)]
    assert tagged and all("maxspeed=" in s.source for s in tagged)
    # every edge's way is a real way of the extract, and the path is connected in the graph
    g = monaco.graph
    assert all(g.has_edge(a, b) for a, b in zip(r.node_ids[:-1], r.node_ids[1:]))
    assert len(r.edge_way_ids) == r.node_ids.size - 1
    assert np.all(np.diff(r.distance_m) > 0)
    assert any(p["kind"] == "traffic_signals" for p in r.points)
    assert "Avenue de Monte-Carlo" in r.road_names


def test_fastest_path_is_not_longer_in_time(monaco):
    short = route_between(monaco, [FROM, TO], "length")
    fast = route_between(monaco, [FROM, TO], "time")

    def time_at_limits(r):
        return sum((s.end_m - s.start_m) / (s.km_per_h / 3.6) for s in r.limits)
    assert time_at_limits(fast) <= time_at_limits(short) + 1e-6
    assert fast.length_m >= short.length_m - 1e-6


def test_written_scenario_loads_with_the_map_limits(tmp_path, monaco):
    r = route_between(monaco, [FROM, *VIA, TO])
    scen, geo, v_ave = write_route_scenario(r, tmp_path / "m.toml", transmission="ft")
    doc = json.loads(geo.read_text())
    assert doc["attribution"] == ATTRIBUTION and doc["features"][0]["properties"]["attribution"] == ATTRIBUTION
    assert doc["features"][0]["properties"]["osm_way_ids"] == list(r.edge_way_ids)
    sc = load_scenario(scen)
    assert sc.transmission == "ft" and sc.length_m == pytest.approx(r.length_m, rel=1e-6)
    assert sc.average_speed_m_per_s * 3.6 == pytest.approx(v_ave) and v_ave < 50
    # the scenario's limit profile is the route's, segment by segment
    for seg in r.limits:
        mid = 0.5 * (seg.start_m + seg.end_m)
        assert sc.speed_limit.at(mid) * 3.6 == pytest.approx(seg.km_per_h)
    assert "maxspeed=30" in " ".join(sc.speed_limit.sources)


def test_signals_become_stops_when_asked(tmp_path, monaco):
    r = route_between(monaco, [FROM, *VIA, TO])
    scen, _, _ = write_route_scenario(r, tmp_path / "m.toml", stops="signals", signal_dwell_s=12.0)
    sc = load_scenario(scen)
    expected = [p for p in r.points if p["kind"] in ("traffic_signals", "stop")]
    assert len(sc.stops) == len(expected) >= 1
    assert [s.distance_m for s in sc.stops] == pytest.approx([p["distance_m"] for p in expected])
    assert all(s.dwell_s == 12.0 and s.source.startswith("osm:node/") for s in sc.stops)
    assert sc.driving_time_s == pytest.approx(sc.trip_time_s - 12.0 * len(expected))


OSM_XML = """<?xml version='1.0' encoding='UTF-8'?>
<osm version="0.6">
  <node id="1" lat="45.0000" lon="7.0000"/>
  <node id="2" lat="45.0000" lon="7.0030"/>
  <node id="3" lat="45.0000" lon="7.0060"><tag k="highway" v="traffic_signals"/></node>
  <node id="4" lat="45.0000" lon="7.0090"/>
  <node id="5" lat="45.0030" lon="7.0090"/>
  <node id="6" lat="45.0100" lon="7.0200"/>
  <node id="7" lat="45.0100" lon="7.0230"/>
  <way id="10"><nd ref="1"/><nd ref="2"/><nd ref="3"/><tag k="highway" v="primary"/><tag k="maxspeed" v="30 mph"/></way>
  <way id="11"><nd ref="3"/><nd ref="4"/><tag k="highway" v="residential"/></way>
  <way id="12"><nd ref="4"/><nd ref="5"/><tag k="highway" v="secondary"/><tag k="oneway" v="yes"/>
    <tag k="maxspeed:forward" v="40"/><tag k="maxspeed" v="60"/></way>
  <way id="13"><nd ref="1"/><nd ref="5"/><tag k="highway" v="footway"/></way>
  <way id="14"><nd ref="6"/><nd ref="7"/><tag k="highway" v="residential"/></way>
</osm>
"""


@pytest.fixture
def tiny(tmp_path):
    p = tmp_path / "tiny.osm"
    p.write_text(OSM_XML)
    return p


def test_tags_oneway_and_defaults_on_a_small_map(tiny):
    g = read_road_graph(tiny)
    assert not g.graph.has_edge(1, 5)                      # footway left out
    assert g.graph.has_edge(4, 5) and not g.graph.has_edge(5, 4)   # one-way
    r = route_from_osm(tiny, (45.0, 7.0), (45.003, 7.009))
    kmh = [s.km_per_h for s in r.limits]
    assert kmh == pytest.approx([30 * 1.609344, DEFAULT_LIMITS_KMH["residential"], 40.0])
    assert "default residential" in r.limits[1].source and "maxspeed=40" in r.limits[2].source
    assert [p["kind"] for p in r.points] == ["traffic_signals"]
    assert r.points[0]["distance_m"] == pytest.approx(r.distance_m[2])
    with pytest.raises(InputError, match="cannot be left there .the wrong end of a one-way street"):
        route_from_osm(tiny, (45.003, 7.009), (45.0, 7.0))     # from the end of the one-way street
    # a disconnected road: snapped to the main network there is none within reach; the 0.3 snapping finds no path
    with pytest.raises(InputError, match="is cut off from the extract's main network"):
        route_from_osm(tiny, (45.0, 7.0), (45.01, 7.023))
    with pytest.raises(InputError, match="no driveable path"):
        route_from_osm(tiny, (45.0, 7.0), (45.01, 7.023), snap="nearest")


CLIPPED_XML = """<?xml version='1.0' encoding='UTF-8'?>
<osm version="0.6">
  <node id="1" lat="45.0000" lon="7.0000"/>
  <node id="2" lat="45.0000" lon="7.0030"/>
  <node id="3" lat="45.0000" lon="7.0060"/>
  <node id="4" lat="45.0006" lon="7.0060"/>
  <node id="5" lat="45.0006" lon="7.0075"/>
  <way id="20"><nd ref="1"/><nd ref="2"/><nd ref="3"/><tag k="highway" v="primary"/><tag k="name" v="Main Road"/></way>
  <way id="21"><nd ref="4"/><nd ref="5"/><tag k="highway" v="residential"/><tag k="name" v="Cut Lane"/></way>
</osm>
"""


def test_a_fragment_cut_off_at_the_border_is_passed_over_and_named(tmp_path):
    """A clipped extract: Cut Lane, 67 m from Main Road's end, connects to nothing (its link left the extract).
    The destination beside it snaps to Main Road, and the output says why; --snap nearest takes Cut Lane and
    finds no path."""
    p = tmp_path / "clipped.osm"
    p.write_text(CLIPPED_XML)
    r = route_from_osm(p, (45.0, 7.0), (45.0006, 7.0062))
    assert r.node_ids[-1] == 3 and r.snap_roads[-1] == "Main Road"
    assert len(r.snap_notes) == 1 and "--to: the nearest road (Cut Lane, " in r.snap_notes[0]
    assert "cut off from the extract's main network" in r.snap_notes[0] and "snapped to Main Road" in r.snap_notes[0]
    with pytest.raises(InputError, match="no driveable path"):
        route_from_osm(p, (45.0, 7.0), (45.0006, 7.0062), snap="nearest")
    with pytest.raises(InputError, match="--snap 'closest': allowed 'main' or 'nearest'"):
        route_from_osm(p, (45.0, 7.0), (45.0006, 7.0062), snap="closest")


def _text_file(path, text="x"):
    path.write_text(text)
    return path


@pytest.mark.parametrize("call,fragment", [
    (lambda t: read_road_graph(t.parent / "missing.osm.pbf"), "extract not found"),
    (lambda t: read_road_graph(_text_file(t.with_suffix(".txt"))), "unknown extract format"),
    (lambda t: read_road_graph(_text_file(t.with_suffix(".osm"), "<osm><way")), "cannot read the extract"),
    (lambda t: route_from_osm(t, (10.0, 10.0), (45.0, 7.0)), "--from 10.000000,10.000000: no driveable road within 200 m"),
    (lambda t: parse_lat_lon("45.0;7.0", "--to"), "--to '45.0;7.0': expected LAT,LON"),
    (lambda t: parse_lat_lon("95,7", "--via #1"), "latitude allowed in [-90, 90]"),
    (lambda t: route_from_osm(t, (45.0, 7.0), (45.0, 7.003), weight="scenic"), "allowed 'length' or 'time'"),
])
def test_bad_osm_input(tiny, call, fragment):
    with pytest.raises(InputError) as err:
        call(tiny)
    assert fragment in str(err.value)


def test_nothing_overwritten_without_permission(tiny, tmp_path):
    r = route_from_osm(tiny, (45.0, 7.0), (45.003, 7.009))
    scen = tmp_path / "s.toml"
    scen.write_text("keep")
    with pytest.raises(InputError, match="exists; pass --overwrite"):
        write_route_scenario(r, scen)
    assert scen.read_text() == "keep" and not (tmp_path / "s.geojson").exists()
    with pytest.raises(InputError, match=r"--average-speed 90: allowed in \[1, 50\) km/h"):
        write_route_scenario(r, tmp_path / "t.toml", average_speed_km_per_h=90.0)
    assert not (tmp_path / "t.geojson").exists()
