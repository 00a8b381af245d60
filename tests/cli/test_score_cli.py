"""`dp-hev suite list` and `dp-hev score` on the whole standard suite against the shipped baselines of record (no
baseline is solved). The score command is run here for one reference controller; notebook 06 scores all four on the
same suite (its cell checks what this test checks), so their scoring is not run twice in the full suite."""

import json

import pytest

from tests.helpers import assert_one_line_error, run_cli, run_cli_in_process

CONTROLLERS = ["AdaptiveEcms"]       # SocThermostat, CvtRuleEcms, DpMpc: notebook 06


def test_suite_list():
    proc = run_cli("suite", "list", "--json")
    assert proc.returncode == 0, proc.stderr
    suites = json.loads(proc.stdout)
    assert [c["case"] for c in suites["standard"]] == ["straight-ft", "rural-ft", "rural-cvt", "monaco-cvt",
                                                       "wltc3b-cvt", "wltc3b-lowhigh-ft"]


@pytest.mark.parametrize("name", CONTROLLERS)
@pytest.mark.slow
def test_each_reference_controller_scores_the_whole_suite(tmp_path, name):
    proc = run_cli("score", f"dp_hev.controllers:{name}", "--out", str(tmp_path), "--json", "--quiet")
    assert proc.returncode == 0, proc.stderr
    res = json.loads(proc.stdout)
    rows = res["rows"]
    assert [r["case"] for r in rows] == ["straight-ft", "rural-ft", "rural-cvt", "monaco-cvt", "wltc3b-cvt",
                                         "wltc3b-lowhigh-ft"]
    assert res["grid"] == "record"
    agg = res["aggregate"]                                  # the single score (tests/closed_loop/test_aggregate_score.py)
    assert agg["cases"] == 6 and not agg["cases_failed"]
    assert agg["mean_soc_corrected_gap_pct"] <= agg["mean_soc_corrected_gap_upper_pct"]
    for r in rows:
        assert "error" not in r, r
        assert r["baseline_source"] == "record", r          # the shipped baseline, no solve
        # every controller is at least as costly as the optimum, up to the baseline's own error estimate
        assert r["soc_corrected_gap_pct"] > -(r["baseline_error_pct"] or 0.0) - 0.5, r
        assert 0.5 < r["soc_final"] < 0.8
    on_disk = json.loads((tmp_path / "results.json").read_text())
    assert on_disk["controller"] == f"dp_hev.controllers:{name}" and len(on_disk["rows"]) == 6
    assert (tmp_path / "gaps.png").stat().st_size > 0 and (tmp_path / "trajectories.zarr" / "zarr.json").exists()


def _controller_module(tmp_path, monkeypatch, name, text):
    (tmp_path / f"{name}.py").write_text(text)
    monkeypatch.setenv("PYTHONPATH", str(tmp_path))     # a subprocess finds it there,
    monkeypatch.syspath_prepend(str(tmp_path))         # the in-process CLI here


@pytest.mark.slow
def test_replaying_the_dp_scores_zero(tmp_path, monkeypatch):
    _controller_module(tmp_path, monkeypatch, "replay_ctl",
        "from dp_hev.controllers import Replay\n"
        "from dp_hev.closed_loop.suite import SUITES, baseline_of_record\n"
        "class DpReplay:\n"
        "    def reset(self, mission):\n"
        "        case = next(c for c in SUITES['standard'] if c.name == mission.name)\n"
        "        self.inner = Replay(baseline_of_record(case).trajectory)\n"
        "        self.inner.reset(mission)\n"
        "    def act(self, obs):\n"
        "        return self.inner.act(obs)\n")
    proc = run_cli("score", "replay_ctl:DpReplay", "--json", "--quiet")
    assert proc.returncode == 0, proc.stderr
    for r in json.loads(proc.stdout)["rows"]:
        assert abs(r["gap_pct"]) < 1e-4 and r["projections_total"] == 0 and not r["violations"], r
        assert abs(r["gap_pct"]) <= (r["baseline_error_pct"] or 0.0) + 1e-4


@pytest.mark.slow
def test_failing_controller_cases_are_reported_and_the_rest_run(tmp_path, monkeypatch):
    _controller_module(tmp_path, monkeypatch, "bad_ctl",
        "import math\n"
        "class Bad:\n"
        "    def reset(self, mission):\n"
        "        self.name = mission.name\n"
        "    def act(self, obs):\n"
        "        if self.name == 'rural-ft' and obs.stage == 7:\n"
        "            raise KeyError('lookup table')\n"
        "        if self.name == 'wltc3b-cvt' and obs.stage == 12:\n"
        "            return math.nan\n"
        "        if self.name == 'straight-ft' and obs.stage == 2:\n"
        "            return [1.0, 2.0]\n"
        "        return 0.0\n")
    proc = run_cli("score", "bad_ctl:Bad", "--json", "--quiet")
    assert proc.returncode == 1
    assert "Traceback" not in proc.stderr
    rows = {r["case"]: r for r in json.loads(proc.stdout)["rows"]}
    assert "raised KeyError at stage 7" in rows["rural-ft"]["error"]
    assert "stage 12" in rows["wltc3b-cvt"]["error"] and "= nan" in rows["wltc3b-cvt"]["error"]
    assert "stage 2 (1 m): action of shape (2,)" in rows["straight-ft"]["error"]   # the record's graded stages
    assert "error" not in rows["rural-cvt"] and "error" not in rows["monaco-cvt"]
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 3 and all(line.startswith("dp-hev: case ") for line in lines)


@pytest.mark.parametrize("args,fragment", [
    (["score", "no_such_module_xyz:Ctl"], "cannot import module 'no_such_module_xyz'"),
    (["score", "dp_hev.controllers:Nope"], "has no attribute 'Nope'"),
    (["score", "dp_hev.controllers"], "expected MODULE:ATTR"),
    (["score", "dp_hev.controllers:AdaptiveEcms", "--suite", "huge"], "--suite 'huge': allowed standard, city"),
    (["score", "dp_hev.controllers:AdaptiveEcms", "--cases", "rural-ft,moon"], "--cases moon: not in suite"),
])
def test_bad_score_arguments(args, fragment):
    assert_one_line_error(run_cli_in_process(*args), fragment)


def test_a_controller_module_in_the_working_directory_imports(tmp_path):
    """``dp-hev score mymod:ATTR`` finds ``mymod.py`` in the working directory, as ``python -m`` would: through the
    console script itself (whose sys.path starts with its own directory), so ``python -m dp_hev`` would not show it.
    ATTR is no controller, so the one-line error after a successful import ends the run before any baseline."""
    import subprocess
    import sys
    from pathlib import Path
    (tmp_path / "mymod.py").write_text("NOT_A_CONTROLLER = 42\n")
    script = Path(sys.executable).with_name("dp-hev")
    assert script.exists(), script
    proc = subprocess.run([str(script), "score", "mymod:NOT_A_CONTROLLER"], capture_output=True, text=True,
                          cwd=tmp_path, timeout=300)
    assert_one_line_error(proc, "expected a class, a factory or an object with reset() and act()")
