"""Helpers shared by the tests that drive the CLI: in a subprocess (the real process: exit status, pipes,
start-up) or in-process (the same ``main``, without a new interpreter's ~3-5 s start-up)."""

import contextlib
import io
import os
import subprocess
import sys
import warnings

from dp_hev.base.progress import PROGRESS_LINE


def run_cli_subprocess(*args, cwd=None, env=None):
    """Run the real CLI in a subprocess; returns CompletedProcess (text). For what only a real process shows: its
    exit status and streams as the shell sees them (a C library's output, a redirected stderr's progress lines,
    signals, a closed pipe). ``env``: the process's environment (default this one's)."""
    env = dict(os.environ) if env is None else env
    return subprocess.run([sys.executable, "-m", "dp_hev", *args], capture_output=True, text=True, cwd=cwd, env=env,
                          timeout=900)


def run_cli(*args, cwd=None):
    """Run the CLI the cheap way, in this process (:func:`run_cli_in_process`): the tests of what a command does."""
    return run_cli_in_process(*args, cwd=cwd)


def run_cli_in_process(*args, cwd=None):
    """Run ``dp_hev.cli.main(args)`` in this process; returns a CompletedProcess (text) as :func:`run_cli` does.

    What differs from a subprocess, and why the tests that use it do not depend on it: stdout and stderr are
    Python's streams (a C library's direct writes, e.g. IPOPT's banner, are not captured); argparse's exit
    is caught as the status; warnings take the CLI's own handler (pytest's ``filterwarnings = error`` would
    otherwise turn the one-line input warnings into exceptions). An exception other than ``SystemExit``
    propagates, so a traceback fails the test as it would show in the real process."""
    from dp_hev import cli
    out, err = io.StringIO(), io.StringIO()
    with contextlib.ExitStack() as stack:
        if cwd is not None:
            stack.enter_context(contextlib.chdir(cwd))
        stack.enter_context(warnings.catch_warnings())
        warnings.simplefilter("default")
        stack.enter_context(contextlib.redirect_stdout(out))
        stack.enter_context(contextlib.redirect_stderr(err))
        try:
            rc = cli.main([str(a) for a in args])
        except SystemExit as exc:        # argparse: --help, or a bad option
            rc = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    return subprocess.CompletedProcess(["dp-hev", *map(str, args)], rc, out.getvalue(), err.getvalue())


def assert_one_line_error(proc, *fragments, varies=False):
    """``proc`` failed with exit status 2 and one line ``dp-hev: error: ...`` containing ``fragments``, no traceback;
    docs/errors.md lists the case with this message (``varies``: the message depends on the machine's speed, e.g.
    how many levels a time limit let a solve reach; the page then holds one run's, and only the case is checked)."""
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
    from tests.error_page import check_documented
    check_documented(proc, err, varies)       # docs/errors.md lists every case with its message (tests/error_page.py)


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


def rural_segment(tmp_path, points=281):
    """The first 2.8 km of the rural route (its first ``points`` GPX points, 10 m apart: straights, clothoids, arcs
    down to a 34 m radius), at the rural scenario's 65 km/h and 80 km/h limit (the file says CVT; load it with
    ``transmission=``): a curvy real road for the tests that do not need the whole route (two fifths of it)."""
    import re
    from dp_hev.base.resources import data_dir
    src = (data_dir("scenarios") / "routes" / "rural-6.8km.gpx").read_text()
    pts = re.findall(r"    <trkpt .*?</trkpt>\n", src)
    head, tail = src[:src.index(pts[0])], src[src.index(pts[-1]) + len(pts[-1]):]
    (tmp_path / "segment.gpx").write_text(head + "".join(pts[:points]) + tail)
    (tmp_path / "rural-segment.toml").write_text(
        'name = "rural-2.8km-segment"\nparameters = "series-hev"\ntransmission = "cvt"\naverage_speed_km_per_h = 65.0\n'
        '[route]\nfile = "segment.gpx"\nsmoothing_m = 5.0\n[speed_limit]\nkm_per_h = 80.0\n')
    return tmp_path / "rural-segment.toml"
