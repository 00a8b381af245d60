"""dp-hev plot: a route store and a drive-cycle store each give a figure; several overlay; the axis is checked."""

import shutil
from pathlib import Path

import pytest

from tests.helpers import assert_one_line_error, run_cli

DATA = Path(__file__).parent.parent / "data"


@pytest.fixture()
def stores(tmp_path):
    out = {}
    for kind in ("route", "cycle"):
        out[kind] = tmp_path / f"{kind}.zarr"
        shutil.copytree(DATA / f"store-0.2.0-{kind}.zarr", out[kind])
    return out


def _is_png(path):
    return path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("kind", ["route", "cycle"])
def test_plot_writes_the_figure_of_a_route_and_of_a_cycle(stores, kind):
    proc = run_cli("plot", stores[kind])
    assert proc.returncode == 0, proc.stderr
    png = stores[kind].with_suffix(".png")
    assert _is_png(png) and png.stat().st_size > 20_000     # six panels and the motor map, not an empty canvas


def test_plot_overlays_stores_on_time_and_checks_its_arguments(stores, tmp_path):
    out = tmp_path / "both.png"
    proc = run_cli("plot", stores["route"], stores["cycle"], "--out", out, "--label", "route", "--label", "wltc")
    assert proc.returncode == 0 and _is_png(out), proc.stderr
    assert_one_line_error(run_cli("plot", stores["route"], stores["cycle"], "--x", "distance", "--out",
                                  tmp_path / "x.png"), "has no distance axis; allowed --x time")
    assert_one_line_error(run_cli("plot", stores["route"], "--out", out), "exists; use --overwrite")
    assert_one_line_error(run_cli("plot", stores["route"], "--out", tmp_path / "f.txt"), "allowed a .png, .pdf or .svg")
    assert_one_line_error(run_cli("plot", stores["route"], "--label", "a", "--label", "b", "--out", tmp_path / "l.png"),
                          "--label given 2 times for 1 stores")
    assert_one_line_error(run_cli("plot", tmp_path / "nope.zarr"), "store not found")
    assert not list(tmp_path.glob(".*tmp*"))
