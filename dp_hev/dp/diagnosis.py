"""Why a mission (or a banded pass) has no feasible path: the first blocked distance and the binding constraint."""

from __future__ import annotations

import numpy as np

from .backward import stage_table
from .discretisation import Discretisation
from ..errors import InfeasibleMissionError, SolveFailedError
from ..mission.scenario import Scenario
from ..model.parameters import unpack_motor_map
from ..model.powertrain import dissipation_torque, motor_map_envelope, motor_map_excess, stage_wheel_demand
from .stage_tables import ACCEL_DIAMOND, MOTOR_MAP_SPEED, MOTOR_MAP_TORQUE, REASONS, SPEED_LIMIT

__all__ = ["diagnose_infeasibility", "grade_cause", "infeasibility_error", "BandInfeasible", "binding_summary",
           "peak_torque_N_m", "motor_map_point"]


def diagnose_infeasibility(disc: Discretisation, scenario: Scenario) -> InfeasibleMissionError:
    """Find the first distance where no feasible transition remains, and the binding constraint.

    Forward reachability of the (ratio, speed) nodes from ``v_min``, and backward reachability of
    ``v_min`` at the end, over the feasible transitions of each stage (SoC ignored). The first stage
    whose reachable states cannot continue is reported with the reason most of its blocked
    transitions fail on; if speeds can connect everywhere, the battery window is binding.
    """
    K = disc.n_stages
    # an impassable grade is the cause wherever the reachable sets empty (they may empty earlier: a
    # speed too high to brake for it in time)
    for k in range(K):
        cause = grade_cause(disc, k)
        if cause is not None:
            return InfeasibleMissionError(f"{scenario.name}: mission infeasible at {disc.edges_m[k]:.0f} m: {cause}")
    n_r, n_v = disc.ratios.size, disc.speeds_m_per_s.size
    tables = [stage_table(disc, k) for k in range(K)]

    def adjacency(k):
        code = tables[k].code
        if code.ndim == 2:
            return code == 0, code          # (v, v')
        # (N, v, v', N') -> flattened (N*v, N'*v')
        ok = np.transpose(code == 0, (0, 1, 3, 2)).reshape(n_r * n_v, n_r * n_v)
        return ok, np.transpose(code, (0, 1, 3, 2)).reshape(n_r * n_v, n_r * n_v)

    n = n_r * n_v if disc.ratio_mode == "state" else n_v
    at_v_min = np.arange(n) % n_v == 0          # node order (ratio, speed): speed index = i % n_v
    stops = disc.stop_mask
    start = np.zeros(n, bool)
    if disc.ratio_mode == "state":
        start[np.arange(n_r) * n_v] = True
    else:
        start[0] = True

    def report(k, code, rows, cols=None):
        blocked = code[rows] if cols is None else code[rows][:, cols]
        reasons = blocked[blocked != 0]
        # transitions that pass the kinematics (speed limit, diamond) and fail on the powertrain got furthest: their
        # reason binds (the speeds that fail kinematically are merely the ones no driver would choose)
        powertrain = reasons[(reasons != SPEED_LIMIT) & (reasons != ACCEL_DIAMOND)]
        if powertrain.size:
            reasons = powertrain
        worst = int(np.bincount(reasons).argmax()) if reasons.size else 0
        point = ""
        if worst in (MOTOR_MAP_TORQUE, MOTOR_MAP_SPEED):
            a, b = np.argwhere(blocked == worst)[0]
            i = np.flatnonzero(rows)[a]
            j = np.flatnonzero(cols)[b] if cols is not None else b
            point = "; " + motor_map_point(disc, k, i, j)
        return InfeasibleMissionError(
            f"{scenario.name}: mission infeasible: no feasible transition remains at distance {disc.edges_m[k]:.0f} m "
            f"(stage {k}, curvature {disc.curvature_per_m[k]:.4f} 1/m, limit {disc.speed_limit_m_per_s[k] * 3.6:.0f} km/h); "
            f"binding constraint: {REASONS.get(worst, 'no feasible transition')}{point}")

    # forward: the nodes reachable from v_min
    reach = [start]
    for k in range(K):
        ok, code = adjacency(k)
        nxt = ok[reach[k]].any(axis=0)
        if stops[k + 1]:
            nxt &= at_v_min
        if not nxt.any():
            return report(k, code, reach[k])
        reach.append(nxt)
    # backward: the nodes from which v_min at the end is reachable
    back = [None] * (K + 1)
    back[K] = start.copy()
    for k in range(K - 1, -1, -1):
        ok, _ = adjacency(k)
        back[k] = (ok & back[k + 1][None, :]).any(axis=1)
        if stops[k]:
            back[k] &= at_v_min
    # the last stage whose reachable nodes cannot continue to the goal is where the feasible set empties
    for k in range(K - 1, -1, -1):
        if not (reach[k] & back[k]).any():
            _, code = adjacency(k)
            return report(k, code, reach[k], back[k + 1])
    return InfeasibleMissionError(
        f"{scenario.name}: mission infeasible: speeds connect along the whole route but no battery current keeps "
        f"SoC within [{disc.socs[0]:g}, {disc.socs[-1]:g}] with the generator limit; binding constraint: "
        f"battery energy window / generator power")


def grade_cause(disc: Discretisation, k: int) -> str | None:
    """Why stage ``k`` is impassable if its grade is the cause: the force to hold ``v_min`` there exceeds
    what the acceleration diamond (and, climbing, the motor at its current limit) allows; else None.

    In the distance domain every stage must be driven at ``v >= v_min``: a grade needing more than
    ``m ax_max`` of traction (or braking), or more than the motor's peak force through the highest ratio,
    cannot be passed at any speed, whatever the grid.
    """
    c = disc.constants
    sg = float(disc.sin_grade[k])
    if abs(sg) < 0.02:
        return None
    v = float(disc.speeds_m_per_s[0])
    f_hold = c.rolling_N + c.drag_N_s2_per_m2 * v * v + c.mass_kg * c.gravity_m_per_s2 * sg   # N, < 0: braking
    limits = {"acceleration diamond m ax_max": c.mass_kg * c.accel_long_max}
    if f_hold > 0:
        ratios = disc.search_ratios if disc.ratio_mode == "free" else disc.ratios
        n_top = float(np.nanmax(ratios))
        wm = n_top * v / c.wheel_radius_m
        t_peak = peak_torque_N_m(wm, c)
        limits[f"motor peak torque {t_peak:.0f} N m at ratio {n_top:.2f}"] = t_peak * n_top / c.wheel_radius_m * c.eta_t
    which = min(limits, key=limits.get)
    if abs(f_hold) <= limits[which]:
        return None
    tan = sg / np.sqrt(1.0 - sg * sg)
    a, b = disc.edges_m[k], disc.edges_m[k + 1]
    return (f"the road grade {tan:+.1%} over {a:.0f}-{b:.0f} m cannot be {'climbed' if f_hold > 0 else 'descended'}: "
            f"holding even v_min = {v:g} m/s there needs {abs(f_hold) / 1e3:.2f} kN of "
            f"{'traction' if f_hold > 0 else 'braking'}, at most {limits[which] / 1e3:.2f} kN is allowed ({which}); "
            f"if the elevation comes from a GPS receiver, smooth it more ([route] elevation_smoothing_m) or drop it")


def motor_map_point(disc: Discretisation, k: int, i: int, j: int) -> str:
    """The motor-map operating point a blocked transition ``i -> j`` of stage ``k`` asks for, and what the map allows
    there (node indices as in :func:`diagnose_infeasibility`: ``ratio * n_speed + speed``)."""
    c = disc.constants
    n_v = disc.speeds_m_per_s.size
    v0, v1 = float(disc.speeds_m_per_s[i % n_v]), float(disc.speeds_m_per_s[j % n_v])
    if disc.ratio_mode == "state":
        ratios = [0.5 * float(disc.ratios[i // n_v] + disc.ratios[j // n_v])]
    elif disc.ratio_mode == "free":
        ratios = [float(r) for r in disc.search_ratios]
    else:
        ratios = [float(disc.ratios[0])]
    ds = float(disc.stage_length_m[k])
    pw, dt, _ = stage_wheel_demand(max(v0, 1e-9), max(v1, 1e-9), ds, float(disc.sin_grade[k]), c)
    ww = 0.5 * (v0 + v1) / c.wheel_radius_m
    def outside(r):                    # how far a ratio's point lies outside the map: a speed outside its range first
        w_over, t_over = motor_map_excess(r * ww, pw, c)[:2]
        return (1, w_over) if w_over > 0 else (0, t_over)

    n = min(ratios, key=outside)
    wm = n * ww
    w_over, _, t, t_min, t_max, _ = motor_map_excess(wm, pw, c)
    where = f"{v0 * 3.6:.1f} -> {v1 * 3.6:.1f} km/h at ratio {n:.2f}"
    if w_over > 0:
        w_map = unpack_motor_map(c)[0]
        return (f"the motor map [motor.map] covers speeds {float(w_map[0]):g}-{float(w_map[-1]):g} rad/s, the stage "
                f"needs {wm:.1f} rad/s ({where})")
    return (f"the motor map [motor.map] allows {t_min:.1f} to {t_max:.1f} N m at {wm:.1f} rad/s, the stage needs "
            f"{t:.1f} N m ({where})")


def peak_torque_N_m(wm: float, c) -> float:
    """The motor's largest torque at speed ``wm`` (N m): at the current limit (d-q), or the map's envelope."""
    if c.motor_model != 0.0:
        t_max = motor_map_envelope(wm, c)[1]
        return float(t_max) if np.isfinite(t_max) else 0.0
    return 1.5 * c.pole_pairs * c.flux_Wb * c.imax_A + float(dissipation_torque(wm, c))


def infeasibility_error(disc: Discretisation, scenario: Scenario) -> Exception:
    """The error of a pass that found no feasible path: the mission's diagnosis, or the band's."""
    if disc.band is None:
        return diagnose_infeasibility(disc, scenario)
    return BandInfeasible(f"{scenario.name}: the banded pass ({disc.n_speed_window} speed x {disc.n_ratio_window} "
                          f"ratio nodes per boundary) found no feasible path inside its band although the level "
                          f"before it did; use a wider band (grid band_half_width_steps, band_ratio_half_width_steps) "
                          f"or band_levels = 0")


class BandInfeasible(SolveFailedError):
    """A banded pass found no feasible path inside its band (:mod:`dp_hev.dp.refinement` widens it)."""


def binding_summary(disc: Discretisation, path: dict) -> str:
    """Which limits bind along a (fastest) rolled-out profile, as shares of the route's distance."""
    c = disc.constants
    v = path["v"]
    v0, v1 = v[:-1], v[1:]
    at_limit = np.maximum(v0, v1) >= 0.99 * disc.speed_limit_m_per_s
    a = (v1 ** 2 - v0 ** 2) / (2 * disc.stage_length_m)
    use = np.zeros_like(a)
    for vv in (v0, v1):
        fv = a + (c.rolling_N + c.drag_N_s2_per_m2 * vv ** 2) / c.mass_kg + c.gravity_m_per_s2 * disc.sin_grade
        use = np.maximum(use, np.abs(fv) / c.accel_long_max + vv ** 2 * disc.curvature_per_m / c.accel_lat_max)
    on_diamond = (use >= 0.9) & ~at_limit
    text = (f"speed limit binds over {at_limit.mean():.0%} of the route, the acceleration diamond over "
            f"{on_diamond.mean():.0%}, the motor and power limits elsewhere")
    if disc.stop_edges.size:
        text += f"; {disc.stop_edges.size} intermediate stops at v_min"
    k = int(np.argmax(disc.curvature_per_m))
    if disc.curvature_per_m[k] > 0.01:
        # the tightest curve caps the speed at sqrt(ay_max / Theta) even without longitudinal acceleration
        text += (f"; the tightest curve (radius {1 / disc.curvature_per_m[k]:.0f} m at {disc.edges_m[k]:.0f} m) "
                 f"allows at most {np.sqrt(c.accel_lat_max / disc.curvature_per_m[k]) * 3.6:.0f} km/h")
    steep = np.abs(disc.sin_grade) > 0.08
    if steep.any():
        k = int(np.argmax(np.abs(disc.sin_grade)))
        text += (f"; grades above 8 % over {disc.stage_length_m[steep].sum():.0f} m (steepest {disc.sin_grade[k]:+.1%} at "
                 f"{disc.edges_m[k]:.0f}-{disc.edges_m[k + 1]:.0f} m)")
    return text
