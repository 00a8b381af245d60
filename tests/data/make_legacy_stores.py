"""Write the 0.2.0 run-store fixtures (``store-0.2.0-route.zarr``, ``store-0.2.0-cycle.zarr``).

Run once with dp_hev 0.2.0 (commit 5688383) from the repository root::

    .venv/bin/python tests/data/make_legacy_stores.py

They are kept as written then: ``tests/runs/test_legacy_store.py`` checks that every later release
still opens them, rolls them out from the stored value functions and gets the stored result.
Only public 0.2.0 API is used here, plus the cycle solver at its 0.2.0 path (recorded below).
"""

from pathlib import Path

import dp_hev

HERE = Path(__file__).parent


def main() -> None:
    grid = dp_hev.load_grid("coarse")
    sc = dp_hev.load_scenario(HERE / "legacy-straight-300m.toml")
    sol = dp_hev.solve(sc, grid)
    dp_hev.write_run(HERE / "store-0.2.0-route.zarr", sol, overwrite=True)

    from dp_hev.cycle_solver import solve_cycle   # 0.2.0 path
    from dp_hev.drive_cycle import load_cycle
    from dp_hev.store import write_cycle_run
    cyc = load_cycle("nedc")
    csol = solve_cycle(cyc.until(120.0), dp_hev.load_parameters("series-hev"), "cvt", grid)
    write_cycle_run(HERE / "store-0.2.0-cycle.zarr", csol, overwrite=True)
    print(sol.summary["fuel_g"], csol.summary["fuel_g"])


if __name__ == "__main__":
    main()
