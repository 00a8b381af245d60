"""Compile the Numba kernels the test suite uses into the on-disk cache, once, before pytest-xdist starts its workers.

A fresh clone has no cache: every kernel compiles on first use (a straight FT solve alone spends 30 s of its 35 s
compiling on the 2-core dev VM). Two workers starting on a cold cache compile the same kernels at the same time, and
every CLI subprocess and notebook kernel started meanwhile compiles them again. ``tests/conftest.py`` runs this
script in a subprocess from the xdist controller; with a warm cache it takes a few seconds. Small missions, each
path once: FT, CVT free, CVT rate-limited (lattice and repair), a drive cycle FT and CVT, a rollout from a store,
a closed-loop episode.
"""

import tempfile
from pathlib import Path

DATA = Path(__file__).resolve().parent / "data"


def main() -> None:
    import dataclasses

    from dp_hev import SolverSettings, load_grid, load_scenario, rollout_store, solve, write_run
    from dp_hev.dp.cycle_solver import solve_cycle
    from dp_hev.mission.drive_cycle import load_cycle
    from dp_hev.model.parameters import load_parameters
    coarse = load_grid("coarse")
    small = DATA / "legacy-straight-300m.toml"
    with tempfile.TemporaryDirectory(prefix="dp_hev_warm_") as tmp:
        sol = solve(load_scenario(small), coarse)
        rollout_store(write_run(Path(tmp) / "ft.zarr", sol), write=False)
        cvt = load_scenario(small, transmission="cvt")
        solve(cvt, coarse, SolverSettings(ratio_mode="free"))
        solve(cvt, dataclasses.replace(coarse, name="lattice", rate_limit_method="lattice"),
              SolverSettings(ratio_mode="state"))
        solve(cvt, dataclasses.replace(coarse, name="repair", rate_limit_method="repair", band_levels=2,
                                       speed_step_m_per_s=0.25, ratio_step=0.5), SolverSettings(ratio_mode="state"))
        cyc = load_cycle("wltc3b").until(60.0)
        for tr in ("ft", "cvt"):
            solve_cycle(cyc, load_parameters("series-hev"), tr, coarse)
        from dp_hev.closed_loop.episode import run_episode
        from dp_hev.simulate.stepper import RouteStepper
        from dp_hev.controllers import AdaptiveEcms
        run_episode(AdaptiveEcms(), RouteStepper(load_scenario(small), coarse, sol.trajectory.speed.values, 10))


if __name__ == "__main__":
    main()
