"""Helpers shared by the tests that drive the real CLI in a subprocess."""

import os
import subprocess
import sys

from dp_hev.base.progress import PROGRESS_LINE


def run_cli(*args, cwd=None):
    """Run the real CLI in a subprocess; returns CompletedProcess (text)."""
    env = dict(os.environ)
    return subprocess.run([sys.executable, "-m", "dp_hev", *args], capture_output=True, text=True, cwd=cwd, env=env,
                          timeout=900)


def assert_one_line_error(proc, *fragments):
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr
    # a long command may have printed timestamped progress lines (or a warning about its input, one line each)
    # before it failed; the error is one line
    lines = [line for line in proc.stderr.strip().splitlines()
             if not PROGRESS_LINE.match(line) and not line.startswith("dp-hev: warning: ")]
    err = "\n".join(lines)
    assert len(lines) == 1, proc.stderr
    assert proc.stderr.strip().splitlines()[-1] == err, proc.stderr
    assert err.startswith("dp-hev: error: ")
    for f in fragments:
        assert f in err, (f, err)


def coarse_grid_file(tmp_path, name, replace=(), extra=""):
    """A grid file ``tmp_path/NAME.toml``: the shipped coarse grid renamed, with ``replace`` pairs of text
    substituted and ``extra`` TOML lines appended."""
    from dp_hev.base.resources import data_dir
    text = (data_dir("grids") / "coarse.toml").read_text().replace('name = "coarse"', f'name = "{name}"')
    for old, new in replace:
        text = text.replace(old, new)
    path = tmp_path / f"{name}.toml"
    path.write_text(text + extra)
    return path
