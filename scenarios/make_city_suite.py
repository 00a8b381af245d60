"""Build the shipped ``city`` suites (``city``, ``city-train``, ``city-test``): 48 routes of the Monaco extract and
the drive cycles' phases (run once; the files are shipped).

Routes: :func:`dp_hev.closed_loop.draw.write_route_suite` with its default :class:`~dp_hev.closed_loop.draw.DrawSettings`
(seed 20261224, 1-6 km, half of the draws through a via point, a stop at every signal and stop sign, an average speed
of 60-85 % of the fastest each route allows, FT), from ``tests/data/osm/monaco-2020.osm.pbf`` (the whole of Monaco,
2020; map data (c) OpenStreetMap contributors, ODbL 1.0). Drive-cycle phases: WLTC class 3b low, medium, high (FT
and CVT) and extra-high (CVT: the FT's top speed is below it), class 3a's medium and high (its low and extra-high
are 3b's), NEDC's first ECE-15 (FT and CVT) and its EUDC (CVT, for the same reason); each phase starts and ends at
a standstill. The split into train and test is seeded (25 % held out).

Then ``dp-hev suite regenerate --suite city`` solves every case's baseline of record.

Usage: ``python scenarios/make_city_suite.py`` from the repository root.
"""

from pathlib import Path

from dp_hev.closed_loop.draw import CycleSegment, DrawSettings, write_route_suite

ROOT = Path(__file__).resolve().parent
OSM = ROOT.parent / "tests" / "data" / "osm" / "monaco-2020.osm.pbf"

#: (name, start s, end s, transmissions) of each cycle's phases; every boundary is a standstill
PHASES = {
    # class 3a's low and extra-high phases are class 3b's, sample for sample: only its medium and high phases
    "wltc3a": [("medium", 589, 1022, "ft cvt"), ("high", 1022, 1477, "ft cvt")],
    "wltc3b": [("low", 0, 589, "ft cvt"), ("medium", 589, 1022, "ft cvt"), ("high", 1022, 1477, "ft cvt"),
               ("extrahigh", 1477, 1800, "cvt")],
    "nedc": [("ece", 0, 195, "ft cvt"), ("eudc", 780, 1179, "cvt")],
}


def cycle_segments() -> tuple:
    return tuple(CycleSegment(f"{cycle}-{phase}-{tr}", cycle, float(a), float(b), tr,
                              f"{cycle.upper()} {phase} phase ({a}-{b} s), {tr.upper()}")
                 for cycle, phases in PHASES.items() for phase, a, b, trs in phases for tr in trs.split())


def main() -> None:
    facts = write_route_suite(OSM, ROOT, ROOT / "suites", "city", DrawSettings(), cycle_segments())
    print(f"city: {len(facts['routes'])} routes, train {len(facts['train'])} cases, test {len(facts['test'])} cases")


if __name__ == "__main__":
    main()
