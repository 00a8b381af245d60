"""Input fuzzing: random damage to the shipped scenario, grid and parameter files and to route files never gives a
traceback: each file either loads or is refused with one line naming the file.

Each example takes a shipped file and changes one thing: a key deleted, a value replaced by one of another type
or out of any range (NaN, infinities, huge, negative, unicode text, lists, tables), or an unknown key added.
"""

import math
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from dp_hev.base.records import read_toml
from dp_hev.base.resources import resolve_named_file
from dp_hev.dp.grid import load_grid
from dp_hev.errors import InputError
from dp_hev.mission.scenario import load_scenario
from dp_hev.model.parameters import load_parameters

SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else "-inf" if v == -math.inf else repr(v))
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f'"{k}" = {_toml_value(x)}' for k, x in v.items()) + "}"
    raise TypeError(v)


def _toml(d: dict) -> str:
    """A small TOML writer: top-level values, then one level of tables (what the shipped files use)."""
    lines = [f'"{k}" = {_toml_value(v)}' for k, v in d.items() if not isinstance(v, dict)]
    for k, v in d.items():
        if isinstance(v, dict):
            lines.append(f'["{k}"]')
            lines += [f'"{kk}" = {_toml_value(vv)}' for kk, vv in v.items()]
    return "\n".join(lines) + "\n"


VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True), st.integers(-10 ** 30, 10 ** 30), st.booleans(),
    st.text(max_size=12), st.sampled_from([-1.0, 0.0, 1e-300, 1e300, -1e300, 0.5, 1e9]),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=4), st.just({}), st.just({"x": 1}),
)


def _damage(draw, d: dict) -> dict:
    """One change to a copy of ``d``: delete, replace or add a key (at the top level or in one table)."""
    d = {k: (dict(v) if isinstance(v, dict) else v) for k, v in d.items()}
    tables = [k for k, v in d.items() if isinstance(v, dict)]
    where = draw(st.sampled_from([None, *tables]))
    target = d if where is None else d[where]
    action = draw(st.sampled_from(["delete", "replace", "add"]))
    keys = list(target)
    if action == "add" or not keys:
        target[draw(st.text(min_size=1, max_size=10))] = draw(VALUES)
    else:
        key = draw(st.sampled_from(keys))
        if action == "delete":
            del target[key]
        else:
            target[key] = draw(VALUES)
    return d


def _check(loader, text: str, name: str, monkeypatch_dir: Path | None = None):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / name
        path.write_text(text, encoding="utf-8")
        if monkeypatch_dir is not None:           # a scenario's route file, beside it
            for f in monkeypatch_dir.iterdir():
                if f.is_file():
                    (Path(tmp) / f.name).write_bytes(f.read_bytes())
        try:
            loader(path)
        except InputError as err:
            msg = str(err)
            assert "\n" not in msg, msg
            assert name in msg or "override" in msg or msg.startswith("unknown "), msg


@pytest.mark.parametrize("kind, shipped, loader, name", [
    ("parameters", "series-hev", load_parameters, "my-car.toml"),
    ("grids", "coarse", load_grid, "my-grid.toml"),
])
@SETTINGS
@given(data=st.data())
def test_damaged_parameter_and_grid_files_load_or_give_one_line(kind, shipped, loader, name, data):
    base = read_toml(resolve_named_file(shipped, kind), kind)
    _check(loader, _toml(_damage(data.draw, base)), name)


@SETTINGS
@given(data=st.data())
def test_damaged_engine_maps_load_or_give_one_line(data):
    """The engine map of series-hev-engine-map (inline, as a store records it) with one key or one map value damaged."""
    d = load_parameters("series-hev-engine-map").to_dict()
    em = d["primary_source"]["engine_map"]
    if data.draw(st.booleans()):
        d["primary_source"]["engine_map"] = _damage(data.draw, em)
    else:                                       # one number of the fuel grid or an axis
        key = data.draw(st.sampled_from(["fuel_rate_kg_per_s", "speed_rad_per_s", "torque_N_m", "torque_max_N_m"]))
        arr = em[key]
        i = data.draw(st.integers(0, len(arr) - 1))
        value = data.draw(VALUES)
        if key == "fuel_rate_kg_per_s":
            row = list(arr[i])
            row[data.draw(st.integers(0, len(row) - 1))] = value
            arr[i] = row
        else:
            arr[i] = value
    _check(load_parameters, _toml(d), "my-car.toml")


@SETTINGS
@given(data=st.data(), which=st.sampled_from(["straight-1km", "rural-6.8km"]))
def test_damaged_scenario_files_load_or_give_one_line(data, which):
    path = resolve_named_file(which, "scenarios")
    base = read_toml(path, "scenario")
    routes = path.parent / "routes"
    _check(load_scenario, _toml(_damage(data.draw, base)).replace("routes/", ""), "my-road.toml",
           monkeypatch_dir=routes)


COORD = st.one_of(st.floats(-1e4, 1e4), st.just(math.nan), st.just(math.inf), st.floats(-1e-6, 1e-6))


def _points(draw):
    """Route points: random, or a line spoiled by NaN, duplicates, a reversal, a single point or a self-crossing."""
    kind = draw(st.sampled_from(["random", "duplicates", "reversed", "single", "crossing", "empty"]))
    if kind == "random":
        return draw(st.lists(st.tuples(COORD, COORD), max_size=8))
    if kind == "single":
        return [(0.0, 0.0)]
    if kind == "empty":
        return []
    line = [(10.0 * i, 0.0) for i in range(20)]
    if kind == "duplicates":
        return line[:5] + [line[5]] * draw(st.integers(2, 6)) + line[5:]
    if kind == "reversed":
        return line + line[::-1]
    return line + [(95.0, 20.0), (95.0, -20.0), (40.0, 10.0)]     # crossing back over itself


def _route_text(fmt: str, pts) -> str:
    if fmt == "csv":
        return "x_m,y_m\n" + "".join(f"{x!r},{y!r}\n" for x, y in pts)
    if fmt == "geojson":
        import json
        coords = [[7.0 + x * 1e-5, 43.0 + y * 1e-5] for x, y in pts]
        return json.dumps({"type": "Feature", "geometry": {"type": "LineString", "coordinates": coords}})
    body = "".join(f'<trkpt lat="{43.0 + y * 1e-5!r}" lon="{7.0 + x * 1e-5!r}"/>' for x, y in pts)
    return f'<gpx version="1.1"><trk><trkseg>{body}</trkseg></trk></gpx>'


@SETTINGS
@given(data=st.data(), fmt=st.sampled_from(["csv", "geojson", "gpx"]))
def test_damaged_route_files_load_or_give_one_line(data, fmt):
    from dp_hev.mission.route import build_route, load_centreline
    pts = _points(data.draw)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"road.{fmt}"
        path.write_text(_route_text(fmt, pts), encoding="utf-8")
        try:
            line = load_centreline(path)
        except InputError as err:
            assert "\n" not in str(err) and "road." in str(err), str(err)
            return
        try:
            build_route(line)
        except InputError as err:          # the line, not a file (a scenario names its file around it)
            assert "\n" not in str(err), str(err)
