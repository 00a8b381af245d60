import importlib.util
import os
import tempfile

# Under pytest-xdist each worker's Numba kernels, and the processes it starts (CLI subprocesses, notebook kernels),
# run on the worker's share of the cores: one thread each for two workers on two cores. Set before any kernel runs
# (Numba reads it when it launches its threads, and refuses a change after). Measured on the 2-core dev VM: two
# workers with two OpenMP threads each spent 44 CPU-minutes on the suite against 35 in one process (threads spinning
# at the parallel loops' barriers while the other worker held the core; the coarse reproduction took 419 s instead
# of 175 s). tests/dp/test_determinism.py sets the thread counts it compares itself.
_WORKERS = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
if _WORKERS > 1:
    os.environ.setdefault("NUMBA_NUM_THREADS", str(max(1, len(os.sched_getaffinity(0)) // _WORKERS)))

import pytest

from dp_hev.model.parameters import load_parameters

# The dp_hev_baseline fixture (dp_hev's own pytest plugin) caches baselines here, not in the checkout.
os.environ.setdefault("DP_HEV_BASELINE_CACHE", tempfile.mkdtemp(prefix="dp_hev_baselines_"))
# Notebook 07 trains PPO for this many steps in the suite (the notebook's own default, 300 000, is the documented run)
os.environ.setdefault("DP_HEV_PPO_STEPS", "4096")

#: Notebooks that need an optional extra: where one of its modules does not import, the notebook is skipped with
#: the extra named (the README's test command installs ``test``, not ``rl``: PyTorch's wheel is ~1 GB installed).
NEEDS_EXTRA = {"notebooks/07_train_an_agent.ipynb": ("rl", ("stable_baselines3", "torch"))}


@pytest.fixture(scope="session")
def params():
    return load_parameters()


@pytest.fixture(scope="session")
def c_ft(params):
    return params.kernel_constants("ft")


@pytest.fixture(scope="session")
def c_hand(params):
    """FT kernel constants with round motor/wheel values (Rm = 0.05 ohm, rw = 0.30 m) that the
    hand-computed expectations in test_powertrain use, independent of the shipped calibration."""
    return params.replace(**{"motor.resistance_ohm": 0.05, "vehicle.wheel_radius_m": 0.30}).kernel_constants("ft")


@pytest.fixture(scope="session")
def c_cvt(params):
    return params.kernel_constants("cvt")


#: Test files (and notebooks) that share work through the process they run in, so pytest-xdist must run them on
#: one worker, in this order: the reproduce fixture hands its output directory to notebook 01
#: (``DP_HEV_REPRODUCE_DIR``), and the scored suite's coarse baselines are cached per process
#: (``DP_HEV_BASELINE_CACHE`` above) for every test and notebook that replays or scores them.
SHARED_WORK = {
    "reproduce": ("tests/studies/test_reproduce.py", "notebooks/01_paper_figures.ipynb"),
    "baselines": ("tests/cli/test_score_cli.py", "tests/closed_loop/test_episode.py", "tests/closed_loop/test_gym.py",
                  "tests/validate/test_controllers.py", "notebooks/04_validate_a_controller.ipynb",
                  "notebooks/06_benchmark_a_controller.ipynb"),
}
#: Run first (longest work first, so that two workers finish together rather than one waiting on a long tail):
#: the two groups above, then the longest single files.
LONG_FIRST = ("reproduce", "baselines", "tests/continuous/test_error_estimate.py", "tests/studies/test_front.py",
              "tests/studies/test_sweep.py")


def pytest_collection_modifyitems(config, items):
    """The notebooks (collected by nbmake from notebooks/) are their own tier: ``-m notebook`` runs them, and
    they are ``slow`` too, so the fast tier ``-m "not slow"`` leaves them out (notebook 01 alone runs the coarse
    reproduction).

    For pytest-xdist (``--dist loadgroup``: a file's tests stay on one worker, module fixtures are built once):
    the files of :data:`SHARED_WORK` share one group, and the long work is moved to the front. The order inside a
    file, and of the rest, stays the collection order."""
    group_of = {path: name for name, paths in SHARED_WORK.items() for path in paths}
    rank = {key: i for i, key in enumerate(LONG_FIRST)}
    xdist = config.pluginmanager.hasplugin("xdist")       # (its mark is unknown, so an error, without it)
    for item in items:
        if item.path.suffix == ".ipynb":
            item.add_marker(pytest.mark.notebook)
            item.add_marker(pytest.mark.slow)
        rel = item.path.relative_to(config.rootpath).as_posix()
        if rel in NEEDS_EXTRA:
            extra, modules = NEEDS_EXTRA[rel]
            missing = [m for m in modules if importlib.util.find_spec(m) is None]
            if missing:
                item.add_marker(pytest.mark.skip(reason=f"needs the {extra!r} extra ({', '.join(missing)} not "
                                                        f"installed): pip install -e \".[{extra}]\""))
        if rel in group_of and xdist:
            item.add_marker(pytest.mark.xdist_group(group_of[rel]))
        item.stash[_RANK] = (rank.get(group_of.get(rel, rel), len(rank)),
                             SHARED_WORK[group_of[rel]].index(rel) if rel in group_of else 0)
    items.sort(key=lambda item: item.stash[_RANK])       # stable: the collection order within equal ranks


_RANK = pytest.StashKey[tuple]()
