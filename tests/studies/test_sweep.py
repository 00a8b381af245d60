"""Batch sweeps on a real dask.distributed cluster: the product of settings in one shared store, reuse
of completed runs, recorded failures, resumption after a kill, and opening the results with xarray."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import dp_hev
from dp_hev.errors import InputError
from dp_hev.studies.sweep import parse_set, run_store, sweep_runs

from tests.helpers import assert_one_line_error, run_cli, run_cli_in_process

RATIOS = "transmission.ft_ratio=4.5,5.44,6.5"
SPEEDS = "average_speed_km_per_h=45:50:5"


def test_parse_set():
    a = parse_set("transmission.ft_ratio=4.5,5.0")
    assert a.key == "transmission.ft_ratio" and a.values == (4.5, 5.0)
    assert parse_set("average_speed_km_per_h=40:60:10").values == (40.0, 50.0, 60.0)
    assert parse_set("transmission=ft,cvt").values == ("ft", "cvt")
    for bad, frag in [("transmission.ft_ratio", "KEY=V1"), ("vehicle.mass=1500", "unknown key"),
                      ("transmission.ft_ratio=4:3:1", "STOP >= START"), ("transmission=manual", "allowed ft, cvt"),
                      ("transmission.ft_ratio=a,b", "must be numbers"), ("transmission.ft_ratio=5,5", "repeated")]:
        with pytest.raises(InputError, match=frag):
            parse_set(bad)
    from dp_hev.dp.grid import load_grid
    with pytest.raises(InputError, match="both set the trip time"):
        sweep_runs("straight-1km", [parse_set("average_speed_km_per_h=40,50"), parse_set("trip_time_s=80,90")],
                   load_grid("coarse"))


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "s.zarr"
    proc = run_cli("sweep", "straight-1km", "--set", RATIOS, "--set", SPEEDS, "--grid", "coarse", "--workers", "2",
                   "--out", str(out), "--json")
    assert proc.returncode == 0, proc.stderr
    return out, json.loads(proc.stdout)


@pytest.mark.slow
def test_sweep_of_ratios_and_speeds(swept):
    out, res = swept
    assert res["runs_total"] == 6 and res["runs_solved_now"] == 6 and res["runs_failed"] == 0
    ds = dp_hev.open_sweep(out)
    assert dict(ds.sizes) == {"transmission.ft_ratio": 3, "average_speed_km_per_h": 2}
    assert ds.fuel_g.attrs["units"] == "g"
    assert np.isfinite(ds.fuel_g.values).all() and (ds.status.values == 0).all()
    # faster is costlier on the straight, and each run is a complete run store
    assert (ds.fuel_g.sel(average_speed_km_per_h=50.0) > ds.fuel_g.sel(average_speed_km_per_h=45.0)).all()
    path = run_store(ds, {"transmission.ft_ratio": 5.44, "average_speed_km_per_h": 50.0})
    run = dp_hev.open_run(path)
    traj = run["trajectory"].to_dataset(inherit=False)
    assert traj.speed.dims == ("distance",)
    assert dp_hev.open_trajectory(path).hev.fuel_g == pytest.approx(traj.hev.fuel_g)
    assert traj.hev.fuel_g == pytest.approx(float(ds.fuel_g.sel({"transmission.ft_ratio": 5.44,
                                                                 "average_speed_km_per_h": 50.0})))
    assert run.attrs["parameters"]["transmission"]["ft_ratio"] == 5.44
    # the accessor's optimum over a swept key
    best = ds.hev.optimum("transmission.ft_ratio")
    assert set(best.values) <= {4.5, 5.44, 6.5}


@pytest.mark.slow
def test_rerun_performs_no_new_solves(swept):
    out, _ = swept
    proc = run_cli("sweep", "straight-1km", "--set", RATIOS, "--set", SPEEDS, "--grid", "coarse", "--out", str(out),
                   "--json")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["runs_solved_now"] == 0


@pytest.mark.slow
def test_infeasible_setting_is_recorded_and_the_others_complete(tmp_path):
    out = tmp_path / "f.zarr"
    proc = run_cli("sweep", "straight-1km", "--set", "average_speed_km_per_h=50,79.5", "--grid", "coarse",
                   "--workers", "1", "--out", str(out), "--json")
    assert proc.returncode == 0, proc.stderr
    res = json.loads(proc.stdout)
    assert res["runs_failed"] == 1
    (msg,) = res["errors"].values()
    assert "79.5 km/h" in msg
    ds = dp_hev.open_sweep(out)
    assert ds.status.sel(average_speed_km_per_h=79.5) == 1 and np.isnan(ds.fuel_g.sel(average_speed_km_per_h=79.5))
    assert ds.status.sel(average_speed_km_per_h=50.0) == 0


@pytest.mark.slow
def test_killed_sweep_completes_only_the_missing_runs(tmp_path):
    out = tmp_path / "k.zarr"
    args = [sys.executable, "-m", "dp_hev", "sweep", "straight-1km", "--set", "transmission.ft_ratio=4:6.5:0.5",
            "--grid", "coarse", "--workers", "1", "--out", str(out), "--quiet"]
    proc = subprocess.Popen(args, cwd=tmp_path, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    runs = out / "runs"
    deadline = time.time() + 300
    done = []
    while time.time() < deadline and proc.poll() is None:
        done = [p for p in runs.iterdir() if p.is_dir() and not p.name.startswith(".")] if runs.exists() else []
        if len(done) >= 2:
            break
        time.sleep(0.2)
    assert proc.poll() is None, "the sweep finished before it could be killed"
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    time.sleep(1.0)
    n_before = len([p for p in runs.iterdir() if p.is_dir() and not p.name.startswith(".")])
    assert 2 <= n_before < 6
    proc = run_cli("sweep", "straight-1km", "--set", "transmission.ft_ratio=4:6.5:0.5", "--grid", "coarse",
                   "--workers", "1", "--out", str(out), "--json")
    assert proc.returncode == 0, proc.stderr
    res = json.loads(proc.stdout)
    assert res["runs_total"] == 6 and res["runs_failed"] == 0
    assert res["runs_solved_now"] == 6 - n_before


@pytest.mark.slow
def test_sweep_through_a_running_scheduler(tmp_path):
    from distributed import LocalCluster
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        out = tmp_path / "c.zarr"
        proc = run_cli("sweep", "straight-1km", "--set", "transmission.ft_ratio=5,6", "--grid", "coarse",
                       "--scheduler", cluster.scheduler_address, "--out", str(out), "--json")
        assert proc.returncode == 0, proc.stderr
        assert json.loads(proc.stdout)["runs_solved_now"] == 2
    assert dict(dp_hev.open_sweep(out).sizes) == {"transmission.ft_ratio": 2}


@pytest.mark.slow
def test_a_worker_killed_mid_sweep_has_its_task_run_elsewhere(tmp_path):
    """A Dask worker process SIGKILLed while it holds a run: the scheduler gives the run to another worker (the
    nanny restarts the dead one) and the sweep finishes every run."""
    import threading
    from distributed import Client, LocalCluster
    small = str(Path(__file__).resolve().parents[1] / "data" / "legacy-straight-300m.toml")
    out = tmp_path / "w.zarr"
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        result = {}
        sweep = threading.Thread(target=lambda: result.update(proc=run_cli(
            "sweep", small, "--set", "transmission.ft_ratio=4.5,5,5.5,6", "--grid", "coarse", "--scheduler",
            cluster.scheduler_address, "--out", str(out), "--json", "--quiet")))
        sweep.start()
        killed, deadline = None, time.time() + 120
        while killed is None and time.time() < deadline and sweep.is_alive():
            busy = [w for w, tasks in client.processing().items() if any(str(t).startswith("dp_hev-") for t in tasks)]
            if busy:
                pid = client.run(os.getpid, workers=[busy[0]])[busy[0]]
                os.kill(pid, signal.SIGKILL)
                killed = busy[0]
            time.sleep(0.02)
        sweep.join(300)
    assert killed is not None, "no worker held a run"
    proc = result["proc"]
    assert proc.returncode == 0, proc.stderr
    res = json.loads(proc.stdout)
    assert res["runs_total"] == 4 and res["runs_solved_now"] == 4 and res["runs_failed"] == 0
    assert np.isfinite(dp_hev.open_sweep(out).fuel_g.values).all()


@pytest.mark.parametrize("args,frags", [
    (["--set", "vehicle.mass=1"], ["unknown key"]),
    (["--set", "transmission.ft_ratio=5", "--workers", "0"], ["--workers 0", "1-256"]),
    (["--set", "transmission.ft_ratio=5", "--workers", "2", "--scheduler", "tcp://x:1"], ["give one"]),
    (["--set", "transmission.ft_ratio=5", "--scheduler", "tcp://127.0.0.1:1"], ["cannot connect"]),
])
def test_sweep_bad_input(tmp_path, monkeypatch, args, frags):
    monkeypatch.setenv("DP_HEV_SCHEDULER_TIMEOUT_S", "2")      # the unreachable scheduler: fail in 2 s, not 20
    proc = run_cli_in_process("sweep", "straight-1km", "--grid", "coarse", "--out", str(tmp_path / "o.zarr"), *args)
    assert_one_line_error(proc, *frags)


SMALL = (os.path.join(os.path.dirname(__file__), "..", "data", "legacy-straight-300m.toml"))


def _routes(tmp_path):
    """Four scenario files: two that solve (36 and 40 km/h), one whose average speed the road's 60 km/h limit
    cannot give, one with a misspelt key."""
    src = Path(SMALL).read_text()
    d = tmp_path / "routes"
    d.mkdir()
    (d / "a-36.toml").write_text(src.replace('name = "legacy-straight-300m"', 'name = "a-36"'))
    (d / "b-40.toml").write_text(src.replace('name = "legacy-straight-300m"', 'name = "b-40"')
                                 .replace("average_speed_km_per_h = 36.0", "average_speed_km_per_h = 40.0"))
    (d / "c-too-fast.toml").write_text(src.replace("average_speed_km_per_h = 36.0", "average_speed_km_per_h = 70.0"))
    (d / "d-misspelt.toml").write_text(src.replace("straight_length_m", "straight_lenght_m"))
    return d


@pytest.mark.slow
def test_many_scenarios_at_once_each_failure_recorded_with_its_reason(tmp_path):
    d = _routes(tmp_path)
    out = tmp_path / "many.zarr"
    proc = run_cli("sweep", "--scenarios", str(d), "--grid", "coarse", "--workers", "1", "--out", str(out), "--json")
    assert proc.returncode == 0, proc.stderr
    res = json.loads(proc.stdout)
    assert res["runs_total"] == 4 and res["runs_solved_now"] == 4 and res["runs_failed"] == 2
    failed = {f["point"]: f["error"] for f in res["failures"]}
    assert set(failed) == {f"scenario={d / 'c-too-fast.toml'}", f"scenario={d / 'd-misspelt.toml'}"}
    assert "70" in failed[f"scenario={d / 'c-too-fast.toml'}"]
    assert "straight_lenght_m" in failed[f"scenario={d / 'd-misspelt.toml'}"]
    assert all("\n" not in msg for msg in failed.values())           # one line each
    ds = dp_hev.open_sweep(out)
    assert list(ds.scenario.values) == [str(d / n) for n in ("a-36.toml", "b-40.toml", "c-too-fast.toml",
                                                             "d-misspelt.toml")]
    ok = ds.fuel_g.sel(scenario=[str(d / "a-36.toml"), str(d / "b-40.toml")]).values
    assert np.isfinite(ok).all() and ok[1] > ok[0]                   # the faster trip costs more
    assert ds.status.values.tolist() == [0, 0, 1, 1]
    traj = dp_hev.open_trajectory(run_store(ds, {"scenario": str(d / "b-40.toml")}))
    assert traj.hev.fuel_g == pytest.approx(float(ok[1]))
    # the text form: a table with a status column, then each failure with its scenario and reason
    proc = run_cli("sweep", "--scenarios", str(d / "*.toml"), "--grid", "coarse", "--workers", "1", "--out",
                   str(tmp_path / "glob.zarr"), "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert "4 runs (4 solved now, 2 failed)" in proc.stdout and "failed" in proc.stdout.splitlines()[4]
    assert f"  failed scenario={d / 'd-misspelt.toml'}: " in proc.stdout
    # the same spec again: nothing solved, the recorded failures kept
    again = json.loads(run_cli("sweep", "--scenarios", str(d), "--grid", "coarse", "--workers", "1", "--out",
                               str(out), "--json").stdout)
    assert again["runs_solved_now"] == 0 and again["runs_failed"] == 2


def test_scenario_axis_forms(tmp_path):
    d = _routes(tmp_path)
    from dp_hev.studies.sweep import scenario_axis
    assert scenario_axis(str(d)).values == tuple(sorted(str(p) for p in d.glob("*.toml")))
    assert scenario_axis(str(d / "[ab]-*.toml")).values == (str(d / "a-36.toml"), str(d / "b-40.toml"))
    assert scenario_axis("straight-1km, rural-6.8km").values == ("straight-1km", "rural-6.8km")
    assert parse_set("scenario=straight-1km,rural-6.8km").values == ("straight-1km", "rural-6.8km")
    runs = sweep_runs("straight-1km,rural-6.8km", [scenario_axis("straight-1km,rural-6.8km"),
                                                   parse_set("transmission=ft,cvt")], dp_hev.load_grid("coarse"))
    assert len({r["id"] for r in runs}) == 4
    for spec, frag in [(str(tmp_path / "nothing-*.toml"), "no file matches"), (str(tmp_path / "routes" / ".."), "no scenario .toml"),
                       ("a,a", "repeated")]:
        with pytest.raises(InputError, match=frag):
            scenario_axis(spec)


@pytest.mark.parametrize("args,frags", [
    (["straight-1km", "--scenarios", "a,b"], ["give one SCENARIO or --scenarios"]),
    ([], ["give one SCENARIO or --scenarios"]),
    (["straight-1km"], ["nothing to sweep"]),
    (["--scenarios", "straight-1km,rural-6.8km", "--set", "scenario=straight-1km"], ["give the scenarios once"]),
])
def test_sweep_scenarios_bad_input(tmp_path, args, frags):
    proc = run_cli_in_process("sweep", *args, "--grid", "coarse", "--out", str(tmp_path / "o.zarr"))
    assert_one_line_error(proc, *frags)
    assert not (tmp_path / "o.zarr").exists()


def test_run_costs_weigh_each_run_by_its_route_and_ratio_mode():
    """The sweep's time left weighs a run by its route's length and ratio mode (issue #29, item 4): a --scenarios sweep
    whose short routes finish first would otherwise promise far too little."""
    from dp_hev.mission.scenario import load_scenario
    from dp_hev.runs.cost import run_cost
    from dp_hev.studies.sweep import run_costs
    rural = load_scenario("rural-6.8km").length_m
    runs = [{"settings": {}}, {"settings": {"scenario": "rural-6.8km", "transmission": "ft"}},
            {"settings": {"scenario": "rural-6.8km", "transmission": "cvt", "ratio_mode": "free"}},
            {"settings": {"scenario": "rural-6.8km", "transmission": "cvt"}},
            {"settings": {"scenario": "no-such-scenario"}}, {"settings": {"scenario": "rural-6.8km"}}]
    costs = run_costs("straight-1km", runs)
    assert costs == [run_cost(1000.0, "fixed"), run_cost(rural, "fixed"), run_cost(rural, "free"),
                     run_cost(rural, "state"), run_cost(0.0, "fixed"),
                     run_cost(rural, "fixed" if load_scenario("rural-6.8km").transmission == "ft" else "state")]
    assert costs[3] > costs[2] > costs[1] > costs[0] > costs[4]
