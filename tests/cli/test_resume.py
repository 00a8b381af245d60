"""A solve killed with SIGKILL mid-backward-pass leaves no complete-looking store and resumes bit-identically."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import zarr

from dp_hev.dp.checkpoint import checkpoint_path
from dp_hev.runs.store import open_run
from dp_hev.errors import StoreError

from tests.helpers import assert_one_line_error, run_cli, run_cli_subprocess

# checkpoints cover plain-DP grids (one long solve); the banded default is a chain of short levels. The grid: the coarse
# one at SoC 0.001, long enough to be killed mid-pass (the legacy grid took three times as long)
GRID = Path(__file__).parents[1] / "data" / "resume-test-grid.toml"
ARGS = ["solve", "rural-6.8km", "--transmission", "ft", "--grid", str(GRID), "--quiet"]


def _read(store):
    g = zarr.open_group(store, mode="r")
    return (np.asarray(g["value_function"][...]),
            {k: np.asarray(g["trajectory"][k][...]) for k in ("time", "speed", "soc", "fuel_mass")})


def _wait_mid_pass(p, ck, timeout_s=300):
    """Wait until the solve ``p`` is in the middle of its second (or later) backward pass, per its checkpoint."""
    deadline = time.time() + timeout_s
    while time.time() < deadline:
        try:
            state = json.loads((ck / "progress.json").read_text())
        except (OSError, ValueError):
            state = {}
        cur = state.get("current") or {}
        if state.get("iterations") and cur.get("completed_stage") is not None and 50 < cur["completed_stage"] < 300:
            return
        if p.poll() is not None:
            pytest.fail("the solve finished before it could be stopped mid-pass")
        time.sleep(0.01)
    pytest.fail("never reached the middle of a pass")


@pytest.mark.slow
def test_sigkill_then_resume_is_bit_identical(tmp_path):
    clean = tmp_path / "clean.zarr"
    proc = run_cli(*ARGS, "--out", str(clean))
    assert proc.returncode == 0, proc.stderr

    out = tmp_path / "killed.zarr"
    ck = checkpoint_path(out)
    # flush the checkpoint often so that the kill lands in the middle of a pass
    env = {**os.environ, "DP_HEV_CHECKPOINT_INTERVAL_S": "0.05"}
    p = subprocess.Popen([sys.executable, "-m", "dp_hev", *ARGS, "--out", str(out)],
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    try:
        _wait_mid_pass(p, ck)   # replay (finished passes) and resume (a partial pass) are both exercised
        # a second writer while it runs is told who writes the store (not that a solve was interrupted)
        assert_one_line_error(run_cli(*ARGS, "--out", str(out), "--resume"), "is writing this store",
                              f"pid {p.pid}")
        os.kill(p.pid, signal.SIGKILL)
    finally:
        p.wait()
    assert not out.exists()                                        # nothing that looks complete
    with pytest.raises(StoreError):
        open_run(out)
    # without --resume the checkpoint is not clobbered silently
    assert_one_line_error(run_cli(*ARGS, "--out", str(out)), "--resume")
    proc = run_cli_subprocess(*ARGS, "--out", str(out), "--resume")      # a new process, as after a real crash
    assert proc.returncode == 0, proc.stderr
    assert "resuming" in proc.stderr
    assert not ck.exists()
    v_clean, t_clean = _read(clean)
    v_res, t_res = _read(out)
    assert v_clean.tobytes() == v_res.tobytes()
    for k in t_clean:
        assert t_clean[k].tobytes() == t_res[k].tobytes(), k


@pytest.mark.slow
def test_ctrl_c_leaves_a_resumable_checkpoint_and_no_store(tmp_path):
    out = tmp_path / "int.zarr"
    ck = checkpoint_path(out)
    env = {**os.environ, "DP_HEV_CHECKPOINT_INTERVAL_S": "0.05"}
    # The child must see SIGINT as a terminal would deliver it: a test runner started in the background of a
    # non-interactive shell inherits SIGINT ignored, and so would the child (then Python installs no handler).
    p = subprocess.Popen([sys.executable, "-m", "dp_hev", *ARGS, "--out", str(out)],
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    _wait_mid_pass(p, ck)       # steady state: compiled, solving
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130
    assert "Traceback" not in err and "--resume" in err
    assert not out.exists() and ck.exists()
