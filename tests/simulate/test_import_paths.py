"""The simulation room's modules keep their 0.3 import paths (the same objects)."""

import importlib

import pytest


@pytest.mark.parametrize("old, new, name", [
    ("dp_hev.closed_loop.protocol", "dp_hev.simulate.protocol", "Action"),
    ("dp_hev.closed_loop.stepper", "dp_hev.simulate.stepper", "RouteStepper"),
    ("dp_hev.continuous.resimulate", "dp_hev.simulate.resimulate", "resimulate"),
    ("dp_hev.dp.stage_demand", "dp_hev.simulate.stage_demand", "stage_demand"),
])
def test_0_3_paths_give_the_same_objects(old, new, name):
    assert getattr(importlib.import_module(old), name) is getattr(importlib.import_module(new), name)


def test_the_stage_demand_from_dp_as_0_3_wrote_it():
    from dp_hev.dp.stage_demand import StageDemand
    from dp_hev.simulate.stage_demand import StageDemand as moved
    assert StageDemand is moved
