"""Helpers shared by the tests that drive the real CLI in a subprocess."""

import os
import subprocess
import sys


def run_cli(*args, cwd=None):
    """Run the real CLI in a subprocess; returns CompletedProcess (text)."""
    env = dict(os.environ)
    return subprocess.run([sys.executable, "-m", "dp_hev", *args], capture_output=True, text=True, cwd=cwd, env=env,
                          timeout=900)


def assert_one_line_error(proc, *fragments):
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    err = proc.stderr.strip()
    assert "Traceback" not in proc.stderr
    assert len(err.splitlines()) == 1, err
    assert err.startswith("dp-hev: error: ")
    for f in fragments:
        assert f in err, (f, err)
