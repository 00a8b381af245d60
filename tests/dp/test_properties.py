"""Property-based tests over random valid missions (hypothesis): every solve either succeeds with a
trajectory that satisfies every constraint and closes the energy balance, and spends no more fuel
than a feasible reference controller on the same speed profile, or fails with the infeasibility
message."""
import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings, strategies as st

from dp_hev.errors import InfeasibleMissionError, InputError
from dp_hev.dp.grid import load_grid
from dp_hev.mission.scenario import load_scenario
from dp_hev.dp.solver import solve

from tests.dp.test_solver import check_trajectory


def _engine_only_fuel_kg(sol):
    """Reference controller: the generator supplies every positive demand, the battery is never used
    (regeneration goes to the brake), on the DP's own speed profile. Always feasible, SoC stays put."""
    tr, c = sol.trajectory, sol.disc.constants
    pg = np.maximum(tr.dc_link_power.values, 0.0)
    # the DP's DC-link power is the demand it met; without the battery the lowest feasible value is
    # max(p_lo, 0) and p_lo <= dc_link_power, so this is an upper bound of the reference's need
    return float(np.sum(tr.stage_time.values * (c.idle_fuel_kg_per_s + pg / c.eta_r / c.fuel_J_per_kg_eff)))


def _mission(tmp_path, length, v_ave, limit, radius, arc_frac):
    route = "straight_length_m = %.1f" % length
    if radius:
        arc = arc_frac * length
        n1 = (length - arc) / 2
        s = np.arange(0.0, length + 1e-9, 2.0)
        x, y = [], []
        for si in s:
            if si <= n1:
                x.append(si), y.append(0.0)
            elif si <= n1 + arc:
                phi = (si - n1) / radius
                x.append(n1 + radius * np.sin(phi)), y.append(radius * (1 - np.cos(phi)))
            else:
                phi = arc / radius
                d = si - n1 - arc
                x.append(n1 + radius * np.sin(phi) + d * np.cos(phi)), y.append(radius * (1 - np.cos(phi)) + d * np.sin(phi))
        (tmp_path / "r.csv").write_text("x_m,y_m\n" + "".join(f"{a:.4f},{b:.4f}\n" for a, b in zip(x, y)))
        route = 'file = "r.csv"'
    p = tmp_path / "m.toml"
    p.write_text(f'name = "random"\ntransmission = "ft"\naverage_speed_km_per_h = {v_ave:.2f}\n[route]\n{route}\n'
                 f'[speed_limit]\nkm_per_h = {limit:.2f}\n')
    return load_scenario(p)


# 15 a run (CI time, ~2 s each); hypothesis draws new ones every run, so the runs together cover more
@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(length=st.floats(300, 1500), v_ave=st.floats(15, 75), extra=st.floats(3, 60),
       radius=st.one_of(st.none(), st.floats(25, 400)), arc_frac=st.floats(0.05, 0.5),
       transmission=st.sampled_from(["ft", "cvt"]))
@pytest.mark.slow
def test_random_missions(tmp_path, length, v_ave, extra, radius, arc_frac, transmission):
    sc = _mission(tmp_path, length, v_ave, min(v_ave + extra, 130.0), radius, arc_frac)
    sc = sc.with_transmission(transmission)
    from dp_hev.dp.solver import SolverSettings
    try:
        # the constraints and the engine-only bound are the properties here (the estimate: test_error_estimate)
        sol = solve(sc, load_grid("coarse"), SolverSettings(ratio_mode="fixed" if transmission == "ft" else "free",
                                                            error_estimate=False))
    except InfeasibleMissionError as err:
        event("infeasible")
        assert "infeasible" in str(err) or "trip time" in str(err)
        return
    except InputError as err:  # a grid too coarse for this mission must say so
        event("grid too coarse")
        assert "refine the grid" in str(err)
        return
    jump = sol.summary.get("trip_time_jump_s")
    if jump is not None:
        # the trip time jumps across the tolerance band between two multipliers: the faster side is returned, early
        event("trip time jumps: faster side")
        slow, fast = jump
        assert fast < sc.trip_time_s < slow and float(sol.trajectory.time[-1]) == pytest.approx(fast)
        check_trajectory(sol, time_tol=(sc.trip_time_s - fast) / sc.trip_time_s + 1e-9)
    else:
        event("solved")
        check_trajectory(sol)
    assert sol.summary["fuel_g"] * 1e-3 <= _engine_only_fuel_kg(sol) * 1.005
