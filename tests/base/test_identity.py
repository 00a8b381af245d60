"""One run identity: the same problem gets the same key everywhere, any change of what the result depends on a
new one, and the sweep's run ids stay those of 0.3 (a 0.3 sweep store resumes with its runs reused)."""

import dataclasses
import hashlib
import json

import numpy as np

import dp_hev
from dp_hev.base.identity import content_key, cycle_key, run_key
from dp_hev.dp.settings import SolverSettings
from dp_hev.mission.drive_cycle import load_cycle


def test_run_key_changes_with_everything_the_result_depends_on():
    sc = dp_hev.load_scenario("straight-1km")
    grid = dp_hev.load_grid("coarse")
    s = SolverSettings(ratio_mode="fixed")
    key = run_key(sc, grid, s)
    assert key == run_key(dp_hev.load_scenario("straight-1km"), dp_hev.load_grid("coarse"), SolverSettings("fixed"))
    assert len(key) == 20 and len(run_key(sc, grid, s, length=None)) == 64
    route = dataclasses.replace(sc.route, curvature_per_m=sc.route.curvature_per_m + np.r_[1e-9, np.zeros(
        sc.route.curvature_per_m.size - 1)])
    changed = [
        run_key(dataclasses.replace(sc, route=route), grid, s),                      # one route sample
        run_key(dataclasses.replace(sc, parameters=sc.parameters.replace(**{"vehicle.mass_kg": 1501.0})), grid, s),
        run_key(sc, dataclasses.replace(grid, soc_step=0.002), s),
        run_key(sc, grid, dataclasses.replace(s, time_tolerance=0.001)),
        run_key(sc, grid, s, [3, 4]),
    ]
    assert len({key, *changed}) == len(changed) + 1


def test_cycle_key_sees_the_trace():
    cyc = load_cycle("wltc3b")
    p = dp_hev.load_parameters()
    g = dp_hev.load_grid("coarse")
    assert cycle_key(cyc, p, "ft", g) != cycle_key(cyc.until(600.0), p, "ft", g)
    assert cycle_key(cyc, p, "ft", g) != cycle_key(cyc, p, "cvt", g)


def test_sweep_run_ids_are_those_of_0_3():
    from dp_hev.studies.sweep import _run_id
    grid = dp_hev.load_grid("coarse").to_dict()
    settings = {"transmission.ft_ratio": 5.0, "average_speed_km_per_h": 50.0}
    blob = json.dumps({"scenario": "straight-1km", "grid": grid, "settings": settings, "version": dp_hev.__version__},
                      sort_keys=True, default=str)
    assert _run_id("straight-1km", grid, settings) == hashlib.sha256(blob.encode()).hexdigest()[:16]


def test_content_key_reads_arrays_by_dtype_shape_and_bytes():
    a = np.arange(6.0)
    assert content_key(a) != content_key(a.reshape(2, 3)) != content_key(a.astype(np.float32))
    assert content_key({"b": 1, "a": 2}) == content_key({"a": 2, "b": 1})
