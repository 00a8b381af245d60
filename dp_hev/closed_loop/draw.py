"""A route distribution for the scored suites: real routes drawn reproducibly from an OpenStreetMap extract.

A learned or tuned controller is judged on drives it has not seen. :func:`draw_routes` draws origin-destination
pairs (and, for a share of them, one via point, so that a small extract still gives long trips) from the nodes
of the extract's main road network (its largest strongly connected part, :func:`~dp_hev.mission.osm.main_network`)
with a seeded generator, routes each by the shortest path and keeps those of the wanted length, in draw order,
until it has ``n``. The same extract, seed and settings give the same routes on any machine: the draw uses NumPy's
``default_rng(seed)`` on the sorted node ids, and the shortest paths are deterministic for a given extract.

:func:`write_route_suite` writes each route as a scenario (the map's speed limits, a stop at every traffic signal
and stop sign, an average speed drawn as a share of the fastest the route allows), the drive-cycle segments as
cycle windows, and three suites: NAME (every case: it defines them, and its store of baselines of record holds
them), NAME-train and NAME-test (a seeded split, fixed and published with its seed in the suite files).
``scenarios/make_city_suite.py`` calls it to build the shipped ``city`` suites.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

from ..base.atomic_text import write_text_atomically
from ..errors import InputError

__all__ = ["DrawSettings", "CycleSegment", "draw_routes", "write_route_suite"]


@dataclass(frozen=True)
class DrawSettings:
    """How routes are drawn (every field is recorded in the written suite files).

    Attributes
    ----------
    n_routes : int
        Routes to keep.
    seed : int
        Seed of :func:`numpy.random.default_rng` for the draw, the average speeds and the split.
    min_length_m, max_length_m : float
        Kept route lengths, m.
    via_share : float
        Share of the draws that route through one via point (a small extract's longer trips), in [0, 1].
    speed_share : tuple of float
        The written average speed is drawn uniformly in this range of the fastest the route allows (its limits,
        bends and stops alone), rounded down to 0.5 km/h.
    test_share : float
        Share of the cases in the held-out ``test`` split (at least one case on each side).
    transmission : str
        The route cases' transmission.
    """
    n_routes: int = 48
    seed: int = 20261224
    min_length_m: float = 1000.0
    max_length_m: float = 6000.0
    via_share: float = 0.5
    speed_share: tuple = (0.6, 0.85)
    test_share: float = 0.25
    transmission: str = "ft"


@dataclass(frozen=True)
class CycleSegment:
    """A window ``[from_s, until_s]`` of a shipped drive cycle (a phase between two standstills) and a
    transmission."""
    name: str
    cycle: str
    from_s: float
    until_s: float
    transmission: str
    description: str = ""


#: Draws tried per route kept before giving up (a setting that almost no pair satisfies).
MAX_DRAWS_PER_ROUTE = 200


def draw_routes(road, settings: DrawSettings = DrawSettings(), keep=None) -> list:
    """``settings.n_routes`` shortest-path routes through ``road`` (a :class:`~dp_hev.mission.osm.RoadGraph`),
    drawn reproducibly (see the module docstring); ``keep(route) -> bool``, if given, may refuse a route of the
    right length (the next draw is taken).

    Returns
    -------
    list of dp_hev.mission.osm.OsmRoute
        In draw order; no two with the same waypoints.

    Raises
    ------
    InputError
        The extract's main network has fewer than 3 nodes, or too few draws give a route of the wanted length.
    """
    import numpy as np   # (here: the command line's parser reads DrawSettings without NumPy)
    import networkx as nx

    from ..mission.osm import main_network, route_between

    s = settings
    if not (s.n_routes >= 1 and 0 < s.min_length_m < s.max_length_m and 0 <= s.via_share <= 1):
        raise InputError(f"draw settings {s}: allowed n_routes >= 1, 0 < min_length_m < max_length_m, "
                         f"via_share in [0, 1]")
    can_reach, reachable = main_network(road)
    core = np.array(sorted(can_reach & reachable), dtype=np.int64)
    if core.size < 3:
        raise InputError(f"{road.source}: its main road network has {core.size} nodes; allowed an extract with "
                         f"a connected road network")
    g = road.graph
    rng = np.random.default_rng(s.seed)
    routes, seen = [], set()
    for _ in range(MAX_DRAWS_PER_ROUTE * s.n_routes):
        if len(routes) == s.n_routes:
            break
        k = 3 if rng.random() < s.via_share else 2
        nodes = [int(n) for n in rng.choice(core, size=k, replace=False)]
        if tuple(nodes) in seen:
            continue
        seen.add(tuple(nodes))
        # a cheap length check on the graph first; only a kept pair is built into a route
        try:
            length = sum(nx.shortest_path_length(g, a, b, weight="length_m") for a, b in zip(nodes[:-1], nodes[1:]))
        except nx.NetworkXNoPath:
            continue
        if not (s.min_length_m <= length <= s.max_length_m):
            continue
        try:
            route = route_between(road, [(g.nodes[n]["lat"], g.nodes[n]["lon"]) for n in nodes])
        except InputError:
            continue          # e.g. a via point that folds the path back onto itself into fewer than 3 nodes
        if s.min_length_m <= route.length_m <= s.max_length_m and (keep is None or keep(route)):
            routes.append(route)
    if len(routes) < s.n_routes:
        raise InputError(f"{road.source}: {len(routes)} of {s.n_routes} routes of {s.min_length_m:g}-"
                         f"{s.max_length_m:g} m in {MAX_DRAWS_PER_ROUTE * s.n_routes} draws; allowed a length "
                         f"range the extract's roads can give")
    return routes


#: Smoothing lengths tried in turn for a drawn route (m): OSM centre lines turn at their nodes, so a junction's
#: corner is a kink; the least smoothing whose curvature stays within the model's limit everywhere is written. A
#: route still clipped at the last (a path that doubles back, e.g. through a via point on a dual carriageway) is
#: not kept.
SMOOTHING_M = (10.0, 15.0, 20.0)


def _smoothing(route, toml: Path, name: str = "draft", transmission: str = "ft") -> float | None:
    """The first of :data:`SMOOTHING_M` at which ``route``'s scenario (drafted at ``toml``, left there) loads with
    no clipped curvature, else None."""
    import warnings

    from ..mission.osm import write_route_scenario
    from ..mission.scenario import load_scenario
    for smoothing in SMOOTHING_M:
        write_route_scenario(route, toml, name=name, transmission=transmission, stops="signals", overwrite=True,
                             smoothing_m=smoothing)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            load_scenario(toml)
        if not any("curvature clipped" in str(w.message) for w in caught):
            return smoothing
    return None


def _average_speed(route_toml: Path, share: float) -> tuple[float, float]:
    """The average speed (km/h) to write for the drafted scenario ``route_toml``, ``share`` of its fastest."""
    import warnings

    from ..dp.grid import load_grid
    from ..mission.route import RouteWarning
    from ..mission.scenario import load_scenario
    from ..simulate.fastest import fastest_average_speed_km_per_h
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RouteWarning)
        fastest = fastest_average_speed_km_per_h(load_scenario(route_toml), load_grid("default"))
    return max(1.0, math.floor(2 * share * fastest) / 2), fastest


def _split(names: list[str], seed: int, test_share: float) -> tuple[list[str], list[str]]:
    """``(train, test)``: a seeded permutation, its first ``round(test_share * n)`` (at least 1) held out; each
    list in the order of ``names``."""
    import numpy as np
    n = len(names)
    n_test = min(n - 1, max(1, round(test_share * n)))
    held = set(np.random.default_rng(seed).permutation(n)[:n_test].tolist())
    return [m for i, m in enumerate(names) if i not in held], [m for i, m in enumerate(names) if i in held]


def _toml(value) -> str:
    return json.dumps(value, ensure_ascii=False)       # a JSON string or number is valid TOML


def write_route_suite(osm_file: str | Path, scenarios_dir: str | Path, suites_dir: str | Path, name: str,
                      settings: DrawSettings = DrawSettings(), cycles: tuple = (), say=print) -> dict:
    """Draw the routes of ``osm_file`` and write the scenarios and the suites NAME, NAME-train and NAME-test.

    Writes ``scenarios_dir/NAME/NAME-rNN.toml`` and ``.geojson`` (the routes, with the map's attribution), and
    ``suites_dir/NAME.toml``, ``NAME-train.toml``, ``NAME-test.toml``; a route case's ``source`` is its scenario's
    path relative to ``suites_dir``. Route files of an earlier draw that this one does not write are removed. ``dp-hev suite regenerate --suite suites_dir/NAME.toml`` then solves their
    baselines of record into ``suites_dir/NAME.zarr.zip``, and ``dp-hev score ... --suite suites_dir/NAME-test.toml``
    scores against them. Existing files of the same names are replaced (this regenerates the suite).

    Returns
    -------
    dict
        ``{"routes": [{name, length_m, average_speed_km_per_h, fastest_km_per_h, stops}], "train": [...],
        "test": [...]}``.
    """
    import numpy as np
    from ..mission.osm import ATTRIBUTION, read_road_graph, write_route_scenario
    from ..mission.scenario import load_scenario

    scenarios_dir, suites_dir = Path(scenarios_dir), Path(suites_dir)
    out = scenarios_dir / name
    out.mkdir(parents=True, exist_ok=True)
    road = read_road_graph(osm_file)
    smoothing_of = {}              # id(route) -> the smoothing its draft was accepted at (found once per route)

    def keep(route) -> bool:
        smoothing_of[id(route)] = _smoothing(route, Path(tmp) / "draft.toml", transmission=settings.transmission)
        return smoothing_of[id(route)] is not None
    with tempfile.TemporaryDirectory(prefix="dp_hev_draw_") as tmp:
        routes = draw_routes(road, settings, keep=keep)
    shares = np.random.default_rng([settings.seed, 1]).uniform(*settings.speed_share, size=len(routes))
    cases, facts = [], []
    width = len(str(len(routes)))
    for i, (route, share) in enumerate(zip(routes, shares), start=1):
        rname = f"{name}-r{i:0{width}d}"
        toml = out / f"{rname}.toml"
        # drafted at the default speed, then rewritten at the drawn share of the fastest the draft allows
        smoothing = smoothing_of[id(route)]
        write_route_scenario(route, toml, name=rname, transmission=settings.transmission, stops="signals",
                             overwrite=True, smoothing_m=smoothing)
        v_ave, fastest = _average_speed(toml, float(share))
        write_route_scenario(route, toml, name=rname, average_speed_km_per_h=v_ave,
                             transmission=settings.transmission, stops="signals", overwrite=True,
                             smoothing_m=smoothing)
        n_stops = len(load_scenario(toml).stops)
        facts.append({"name": rname, "length_m": round(route.length_m, 1), "average_speed_km_per_h": v_ave,
                      "fastest_km_per_h": round(fastest, 2), "stops": n_stops, "smoothing_m": smoothing})
        cases.append({"name": rname, "kind": "route", "source": Path(os.path.relpath(toml, suites_dir)).as_posix(),
                      "transmission": settings.transmission,
                      "description": f"{route.length_m / 1e3:.1f} km, {n_stops} stops, {v_ave:g} km/h "
                                     f"({share:.0%} of the fastest)"})
        say(f"{rname}: {route.length_m:.0f} m, {n_stops} stops, {v_ave:g} km/h of {fastest:.1f} km/h fastest, "
            f"smoothed over {smoothing:g} m")
    # a draw of fewer routes than the last leaves none of the last one's behind
    written = {f"{f['name']}{ext}" for f in facts for ext in (".toml", ".geojson")}
    for stale in out.glob(f"{name}-r*"):
        if stale.name not in written and stale.suffix in (".toml", ".geojson"):
            stale.unlink()
    for seg in cycles:
        cases.append({"name": seg.name, "kind": "cycle", "source": seg.cycle, "transmission": seg.transmission,
                      "from_s": seg.from_s, "until_s": seg.until_s, "description": seg.description})
    names = [c["name"] for c in cases]
    train, test = _split(names, settings.seed, settings.test_share)
    head = [f"# Drawn by dp_hev.closed_loop.draw.write_route_suite from {Path(osm_file).name} (scenarios/"
            f"make_{name}_suite.py regenerates it):",
            f"# {len(routes)} shortest-path routes between seeded random points of the map's main road network "
            f"({settings.min_length_m / 1e3:g}-{settings.max_length_m / 1e3:g} km,",
            f"# {settings.via_share:.0%} of the draws through one via point), the map's speed limits, a stop at "
            f"every traffic signal and stop sign,",
            f"# an average speed drawn in {settings.speed_share[0]:.0%}-{settings.speed_share[1]:.0%} of the "
            f"fastest each route allows; {len(cycles)} drive-cycle phases.",
            f"# The split: numpy.random.default_rng({settings.seed}).permutation({len(names)}), the first "
            f"{len(test)} held out (test), the rest train.",
            f"# Route data: {ATTRIBUTION}",
            f"# draw settings: {_toml(json.loads(json.dumps(settings.__dict__)))}"]
    lines = head + [f"name = {_toml(name)}",
                    f"description = {_toml(f'{len(routes)} OpenStreetMap routes of {Path(osm_file).name} and {len(cycles)} drive-cycle phases (train + test)')}",
                    f"attribution = {_toml(ATTRIBUTION)}", f"seed = {settings.seed}", ""]
    for c in cases:
        lines.append("[[cases]]")
        lines += [f"{k} = {_toml(v)}" for k, v in c.items()]
        lines.append("")
    write_text_atomically(suites_dir / f"{name}.toml", "\n".join(lines))
    for part, members, what in (("train", train, "to tune or train on"), ("test", test, "held out: to report on")):
        text = "\n".join(head[:1] + [f"# The {part} split of suite {name!r} ({what}); the split's seed is "
                                     f"{settings.seed} (see {name}.toml).",
                                     f"name = {_toml(f'{name}-{part}')}",
                                     f"description = {_toml(f'the {part} split of suite {name} ({len(members)} cases, {what})')}",
                                     f"extends = {_toml(name)}", f"seed = {settings.seed}",
                                     "only = ["] + [f"    {_toml(m)}," for m in members] + ["]", ""])
        write_text_atomically(suites_dir / f"{name}-{part}.toml", text)
    return {"routes": facts, "train": train, "test": test}
