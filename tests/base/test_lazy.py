"""``import dp_hev`` and the command line's parser load none of the numerical stack; what they defer still works."""

import subprocess
import sys
import textwrap

import pytest

import dp_hev
from dp_hev.base.lazy import after_import, lazy_module

HEAVY = ("xarray", "numba", "zarr", "scipy", "pandas", "casadi", "dask", "distributed", "matplotlib", "osmium",
         "networkx", "gymnasium")


def _python(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, timeout=120)


def test_import_and_parser_load_nothing_heavy_and_xarray_brings_the_accessor():
    proc = _python(f"""
        import sys
        import dp_hev, dp_hev.cli
        dp_hev.cli.build_parser().parse_args(["solve", "straight-1km", "--quiet"])
        loaded = sorted(m for m in {HEAVY!r} if m in sys.modules)
        assert not loaded, loaded
        assert "numpy" not in sys.modules
        import xarray as xr
        assert hasattr(xr.Dataset, "hev"), "the accessor is registered once xarray is imported"
        from dp_hev.evaluate import evaluate            # the 0.2.0 import path
        assert dp_hev.evaluate is evaluate and callable(evaluate)
        print("ok")
    """)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr


def test_accessor_registered_when_xarray_came_first():
    proc = _python("import xarray as xr, dp_hev; assert hasattr(xr.Dataset, 'hev'); print('ok')")
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr


def test_every_public_name_resolves():
    for name in dp_hev.__all__:
        assert getattr(dp_hev, name) is not None, name
    assert set(dp_hev.__all__) <= set(dir(dp_hev))
    with pytest.raises(AttributeError, match="no attribute 'no_such_name'"):
        dp_hev.no_such_name


def test_after_import_runs_after_the_module_code(tmp_path, monkeypatch):
    (tmp_path / "dp_hev_probe_after.py").write_text("VALUE = 41\nVALUE += 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    seen = []
    after_import("dp_hev_probe_after", lambda: seen.append(sys.modules["dp_hev_probe_after"].VALUE))
    assert seen == []
    import dp_hev_probe_after  # noqa: F401
    assert seen == [42]
    after_import("dp_hev_probe_after", lambda: seen.append("now"))     # already imported: at once
    assert seen == [42, "now"]
    with pytest.raises(ValueError, match="top-level"):
        after_import("dp_hev_probe_after.sub", lambda: None)


def test_lazy_module_runs_on_first_attribute(tmp_path, monkeypatch):
    (tmp_path / "dp_hev_probe_lazy.py").write_text("import sys\nsys.dp_hev_probe_ran = True\nX = 3\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    mod = lazy_module("dp_hev_probe_lazy", alias="dp_hev_probe_alias")
    assert not hasattr(sys, "dp_hev_probe_ran")
    assert sys.modules["dp_hev_probe_alias"] is mod
    assert mod.X == 3 and sys.dp_hev_probe_ran
    del sys.dp_hev_probe_ran
