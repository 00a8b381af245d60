"""The continuous optimum of the same OCP: direct transcription (CasADi Opti + IPOPT) in distance.

The transcription uses the DP's stage model on the DP's stage edges (docs/model.md §3): within a stage the
speed changes with constant acceleration, so the stage time ``2 ds/(v + v')`` and the exact mechanical
energy follow from the boundary speeds, exactly as in the DP. This is trapezoidal collocation of
``dt/ds = 1/v`` and ``dv/ds = a/v`` with the acceleration constant per stage; what differs from the DP
is only that states and controls are continuous. The gap between the two is therefore the DP's
quantisation error, and it must vanish under grid refinement.

Formulations
------------
``relaxed`` (what the DP solves)
    Nodes: speed ``v``, SoC (and the CVT ratio in ``state`` mode). Stages: generator power ``Pg``,
    battery current ``ib``, brake power ``Ph <= 0``, motor q-current ``iq`` (and the ratio in ``free``
    mode). Constraints: wheel balance ``Pt + Ph = Pw``, DC-link balance ``Pi(Pr + Pb) = Pe(iq)``,
    motor current and voltage limits, battery C-rates, ``0 <= Pg <= Pg_max``, the acceleration diamond
    at the DP's curvature points of every stage, speed limit and ``v_min``, SoC window,
    ``|dN/dt| <= 1/s`` (state mode), ``v(0) = v(L) = v_min``, trip time, charge sustaining.
``paper`` (docs/model.md §2's smoothed form)
    Adds node forces ``Fg, Fb, Fh`` with ``Pg = Fg v``, ``Pb = Fb v``, ``Ph = Fh v`` (stage means),
    ``|dF/dt| <= m j_max`` and ``F = 0`` at both ends.

Smoothing: the sign-dependent efficiencies ``eta^sign(x) x`` of the transmission, the DC/DC and the
inverter are written ``x (eta + 1/eta)/2 + (eta - 1/eta)/2 sqrt(x^2 + eps^2)`` with ``eps`` =
:attr:`ContinuousSettings.smoothing_W` (error at most ``eps (1/eta - eta)/2``, ~4 W for 100 W). Its
effect is measured, not assumed: the NLP's speeds, ratios and battery currents are re-simulated
through the exact model (:func:`dp_hev.simulate.resimulate.resimulate`), which reports fuel and every constraint
violation; the reported fuel is the re-simulated one.

Diagnostics: ``DP_HEV_IPOPT_PRINT_LEVEL`` (0-12) shows IPOPT's log; ``DP_HEV_IPOPT_OPTIONS`` (a JSON
object) passes extra IPOPT options. The summary's ``continuation`` lists each smoothing step's status,
iterations and NLP fuel.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field

import numpy as np
import xarray as xr

from ..dp.discretisation import Discretisation
from ..errors import InputError
from ..simulate.resimulate import largest_violation, resimulate
from ..mission.scenario import Scenario

__all__ = ["FORMULATIONS", "ContinuousSettings", "ContinuousSolution", "solve_continuous"]

FORMULATIONS = ("relaxed", "paper")


@dataclass(frozen=True)
class ContinuousSettings:
    """Settings of the continuous solve.

    Attributes
    ----------
    formulation : {"relaxed", "paper"}
    smoothing_W : width of the smooth ``|x|`` in the sign-dependent efficiencies, W
    max_iter : IPOPT iteration limit
    tol : IPOPT convergence tolerance (on the scaled problem)
    """
    formulation: str = "relaxed"
    smoothing_W: float = 100.0
    max_iter: int = 3000
    tol: float = 1e-8

    def __post_init__(self):
        if self.formulation not in FORMULATIONS:
            raise InputError(f"formulation {self.formulation!r}: allowed {', '.join(FORMULATIONS)}")
        if not (0 < self.smoothing_W <= 1e4):
            raise InputError(f"smoothing_W = {self.smoothing_W!r}: allowed in (0, 1e4]")


@dataclass
class ContinuousSolution:
    """Result of :func:`solve_continuous`.

    Attributes
    ----------
    trajectory : xarray.Dataset
        The exact-model re-simulation of the NLP solution (same variables as the DP trajectory).
    summary : dict
        Re-simulated fuel/economy/trip time/SoC plus ``nlp_fuel_g`` (the smoothed model's optimum),
        ``ipopt_status``, ``ipopt_iterations``, ``wall_time_s``, ``max_violation`` and the formulation.
    violations : dict
        Per-constraint violations of the re-simulation (:func:`dp_hev.simulate.resimulate.resimulate`).
    """
    trajectory: xr.Dataset
    summary: dict
    violations: dict
    nlp: dict = field(default_factory=dict)


#: the sampling step of the B-spline the NLP takes for a table or map operating line, W
FUEL_LINE_SPLINE_STEP_W = 50.0
#: how far (relative) that spline may be from the kernels' line; a larger gap is an error
FUEL_LINE_SPLINE_RTOL = 1e-3


def fuel_line_spline(c):
    """A CasADi B-spline of the operating line ``c.fuel_q_kg_per_s`` over ``c.fuel_pg_W`` (kg/s of W), sampled
    every :data:`FUEL_LINE_SPLINE_STEP_W` of the linear interpolation the kernels use; smooth for IPOPT.

    Raises
    ------
    InputError
        If the spline is more than :data:`FUEL_LINE_SPLINE_RTOL` off the line between the samples (a line with a
        step the spline cannot follow).
    """
    import casadi as ca
    p_line, q_line = np.asarray(c.fuel_pg_W), np.asarray(c.fuel_q_kg_per_s)
    n = max(int(np.ceil(p_line[-1] / FUEL_LINE_SPLINE_STEP_W)), 8) + 1
    p = np.linspace(0.0, p_line[-1], n)
    spline = ca.interpolant("fuel_line", "bspline", [p], np.interp(p, p_line, q_line))
    probe = np.linspace(0.0, p_line[-1], 4 * n)
    gap = np.abs(np.asarray(spline(probe.reshape(1, -1))).ravel() - np.interp(probe, p_line, q_line))
    worst = float(np.max(gap / np.maximum(np.interp(probe, p_line, q_line), 1e-12)))
    if worst > FUEL_LINE_SPLINE_RTOL:
        raise InputError(f"the operating line has a step the continuous reference's smooth fuel line cannot follow "
                         f"({worst:.2g} relative off, allowed {FUEL_LINE_SPLINE_RTOL:g}); smooth the fuel table")
    return spline


def _print_level() -> int:
    """IPOPT's print level from ``DP_HEV_IPOPT_PRINT_LEVEL`` (0-12, default 0: silent)."""
    text = os.environ.get("DP_HEV_IPOPT_PRINT_LEVEL", "0")
    if not text.isdigit() or int(text) > 12:
        raise InputError(f"DP_HEV_IPOPT_PRINT_LEVEL = {text!r}: allowed an integer 0-12")
    return int(text)


def _ipopt_options() -> dict:
    """Extra IPOPT options from ``DP_HEV_IPOPT_OPTIONS`` (a JSON object), for experiments; empty by default."""
    import json
    try:
        opts = json.loads(os.environ.get("DP_HEV_IPOPT_OPTIONS", "{}"))
    except json.JSONDecodeError as err:
        raise InputError(f"DP_HEV_IPOPT_OPTIONS: not a JSON object ({err.msg})") from None
    if not isinstance(opts, dict):
        raise InputError("DP_HEV_IPOPT_OPTIONS: expected a JSON object of IPOPT options")
    return opts


def check_nlp_model(p) -> None:
    """The NLP transcribes the paper's model (``id = 0``, engine always running); refuse the extensions."""
    if p.motor.model == "map":
        # the NLP's motor is the d-q model in its current (smooth, exact); a map's piecewise-bilinear loss and
        # linear envelope would need smoothed interpolants that no longer bracket the DP's exact map
        raise InputError(f"parameter set {p.name!r}: the continuous optimum models the d-q motor only; a motor map "
                         f"([motor] model = \"map\") is solved by the DP alone (its error estimate still applies); "
                         f"allowed a set with [motor] model = \"dq\"")
    if p.battery.model == "table":
        # likewise a battery table: its piecewise-linear voltage and resistances over SoC
        raise InputError(f"parameter set {p.name!r}: the continuous optimum models the constant-voltage battery only; "
                         f"a battery table ([battery] model = \"table\") is solved by the DP alone (its error estimate "
                         f"still applies); allowed a set with [battery] model = \"constant\"")
    ext = [name for name, on in (("motor.field_weakening", p.motor.field_weakening),
                                 ("primary_source.start_stop", p.primary_source.start_stop)) if on]
    if ext:
        raise InputError(f"parameter set {p.name!r}: the continuous optimum models the paper's powertrain only "
                         f"(id = 0, engine always running); allowed a set with {' and '.join(ext)} = false")


def _smooth_eff(x, eta, eps):
    """``eta^sign(x) x`` smoothed: ``x (eta + 1/eta)/2 + (eta - 1/eta)/2 sqrt(x^2 + eps^2)``."""
    import casadi as ca
    return 0.5 * (eta + 1.0 / eta) * x + 0.5 * (eta - 1.0 / eta) * ca.sqrt(x * x + eps * eps)


def solve_continuous(scenario: Scenario, disc: Discretisation, warm: xr.Dataset,
                     settings: ContinuousSettings = ContinuousSettings(), trip_time_s: float | None = None,
                     soc_final: float | None = None, fix_speed: bool = False, progress=None) -> ContinuousSolution:
    """Solve the OCP by direct transcription on ``disc``'s stages, warm-started from ``warm``.

    Parameters
    ----------
    scenario : Scenario
    disc : Discretisation
        Stage edges, geometry and ratio mode (``fixed``, ``free`` or ``state``) of the DP run.
    warm : xarray.Dataset
        A trajectory on the same stages (a DP rollout): ``speed``, ``soc`` on ``distance``; ``ratio``,
        ``generator_power``, ``battery_current``, ``brake_power``, ``motor_current`` on ``segment``.
    trip_time_s, soc_final : float, optional
        Trip time and final SoC to impose (default: the scenario's ``T`` and ``SoC(0)``). Comparing
        against a DP run, pass the DP trajectory's values to compare the same problem.
    fix_speed : bool
        Hold the speed profile at ``warm``'s (then the trip time is ``warm``'s too): the pure power-split
        problem of a prescribed speed profile.
    progress : callable, optional
        :func:`dp_hev.base.progress.progress_bar` (or any tqdm-like factory): reports each smoothing step.

    Raises
    ------
    InputError
        ``warm`` is not on ``disc``'s stages.
    """
    import casadi as ca

    t0 = time.perf_counter()
    p = scenario.parameters
    c = disc.constants
    K = disc.n_stages
    ds_np = disc.stage_length_m
    ds = ca.DM(ds_np)
    check_nlp_model(p)
    if warm.sizes.get("segment") != K:
        raise InputError(f"warm start has {warm.sizes.get('segment')} stages, the discretisation {K}")
    T = float(trip_time_s if trip_time_s is not None else scenario.trip_time_s)
    dwell = float(disc.stop_dwell_s.sum())      # trip time = driving time + dwell at the stops
    soc_end = float(soc_final if soc_final is not None else p.mission.soc_initial)
    mode = disc.ratio_mode
    kq = 1.5 * c.pole_pairs * c.flux_Wb
    b, mi, tr = p.battery, p.mission, p.transmission

    opti = ca.Opti()
    eps = opti.parameter()
    # Scaled decision variables: powers in kW, currents in units of 100 A.
    v = ca.DM(warm.speed.values) if fix_speed else opti.variable(K + 1)
    soc = opti.variable(K + 1)
    pg = opti.variable(K) if settings.formulation == "relaxed" else None
    ib = opti.variable(K)
    ph = opti.variable(K) if settings.formulation == "relaxed" else None
    iq = opti.variable(K)
    if mode == "fixed":
        ratio = ca.DM(np.full(K, tr.ft_ratio))
    elif mode == "free":
        ratio = opti.variable(K)
        opti.subject_to(opti.bounded(tr.cvt_ratio_min, ratio, tr.cvt_ratio_max))
    else:
        rn = opti.variable(K + 1)
        opti.subject_to(opti.bounded(tr.cvt_ratio_min, rn, tr.cvt_ratio_max))
        ratio = 0.5 * (rn[:-1] + rn[1:])

    v0, v1 = v[:-1], v[1:]
    vbar = 0.5 * (v0 + v1)
    dt = ds / vbar
    acc = (v1 * v1 - v0 * v0) / (2 * ds)
    sg = ca.DM(disc.sin_grade)
    base = c.mass_kg * acc + c.rolling_N + c.mass_kg * c.gravity_m_per_s2 * sg
    pw = (base + c.drag_N_s2_per_m2 * 0.5 * (v0 * v0 + v1 * v1)) * vbar   # W, exact stage energy / dt
    wm = ratio * vbar / c.wheel_radius_m
    iq_A = 100.0 * iq
    ib_A = 100.0 * ib
    tdm = (c.tdm_c2 * wm + c.tdm_c1) * wm + c.tdm_c0
    tm = kq * iq_A + tdm
    pe = wm * kq * iq_A + 1.5 * c.rm_ohm * iq_A * iq_A
    pt = _smooth_eff(wm * tm, c.eta_t, eps)
    pbl = ib_A * (c.voc_V - c.rb_ohm * ib_A)
    pb = _smooth_eff(pbl, c.eta_dc, eps)

    if settings.formulation == "relaxed":
        pg_W, ph_W = 1e3 * pg, 1e3 * ph
        opti.subject_to(opti.bounded(0.0, pg, c.pg_max_W / 1e3))
        opti.subject_to(ph <= 0)
    else:
        # Forces in kN at the nodes, zero at both ends, rates bounded by m * j_max.
        fg, fb, fh = opti.variable(K + 1), opti.variable(K + 1), opti.variable(K + 1)
        for f in (fg, fb, fh):
            opti.subject_to(f[0] == 0)
            opti.subject_to(f[K] == 0)
            opti.subject_to(f[1:] - f[:-1] <= c.mass_kg * mi.jerk_max_m_per_s3 * dt / 1e3)
            opti.subject_to(f[:-1] - f[1:] <= c.mass_kg * mi.jerk_max_m_per_s3 * dt / 1e3)
        opti.subject_to(fg >= 0)
        opti.subject_to(fh <= 0)
        pg_W = 1e3 * 0.5 * (fg[:-1] + fg[1:]) * vbar
        ph_W = 1e3 * 0.5 * (fh[:-1] + fh[1:]) * vbar
        opti.subject_to(pg_W <= c.pg_max_W)
        opti.subject_to((pb - 1e3 * 0.5 * (fb[:-1] + fb[1:]) * vbar) / 1e3 == 0)

    pdc = c.eta_r * pg_W + pb
    opti.subject_to((pt + ph_W - pw) / 1e3 == 0)                     # wheel balance, kW
    opti.subject_to((_smooth_eff(pdc, c.eta_i, eps) - pe) / 1e3 == 0)  # DC link -> motor, kW
    opti.subject_to(opti.bounded(-c.imax_A / 100, iq, c.imax_A / 100))
    vq = c.rm_ohm * iq_A + c.pole_pairs * wm * c.flux_Wb
    vd = c.pole_pairs * wm * c.lq_H * iq_A
    opti.subject_to((vq * vq + vd * vd) / c.v_phase_max_V ** 2 <= 1.0)
    opti.subject_to(opti.bounded(-b.charge_current_max_A / 100, ib, b.discharge_current_max_A / 100))
    if not fix_speed:  # (a prescribed profile is checked by the re-simulation instead)
        # Acceleration diamond at the stage's curvature points (v^2 linear in distance within a stage), each
        # with the largest curvature next to it, as in the DP (dp_hev.dp.stage_tables.stage_kinematics)
        pts = disc.curvature_points_per_m
        n = pts.shape[1] - 1
        for i in range(n + 1):
            u = v1 * v1 if i == n else v0 * v0 + (v1 * v1 - v0 * v0) * (i / n)
            lat = u * ca.DM(pts[:, i]) / c.accel_lat_max
            fv = (base + c.drag_N_s2_per_m2 * u) / (c.mass_kg * c.accel_long_max)
            opti.subject_to(fv + lat <= 1.0)
            opti.subject_to(-fv + lat <= 1.0)
        vlim = disc.speed_limit_m_per_s
        vlim_node = np.minimum(np.concatenate([[np.inf], vlim]), np.concatenate([vlim, [np.inf]]))
        opti.subject_to(opti.bounded(mi.speed_min_m_per_s, v, ca.DM(vlim_node)))
        opti.subject_to(v[0] == mi.speed_min_m_per_s)
        opti.subject_to(v[K] == mi.speed_min_m_per_s)
        for e in disc.stop_edges:       # intermediate stops (their dwell is outside the driving time)
            opti.subject_to(v[int(e)] == mi.speed_min_m_per_s)
    opti.subject_to(soc[1:] == soc[:-1] - ib_A * dt / c.capacity_C)
    opti.subject_to(opti.bounded(b.soc_min, soc, b.soc_max))
    opti.subject_to(soc[0] == mi.soc_initial)
    opti.subject_to(soc[K] == soc_end)
    if fix_speed:
        T = float(np.sum(2 * ds_np / (warm.speed.values[:-1] + warm.speed.values[1:]))) + dwell
    else:
        opti.subject_to(ca.sum1(dt) / (T - dwell) == 1.0)
    if mode == "state":
        opti.subject_to(rn[1:] - rn[:-1] <= c.ratio_rate_max_per_s * dt)
        opti.subject_to(rn[:-1] - rn[1:] <= c.ratio_rate_max_per_s * dt)
    # Fuel in grams (the idle part qf0 T is a constant under the trip-time constraint but kept).
    if c.fuel_model == 0.0:
        rate = c.idle_fuel_kg_per_s + pg_W / c.fuel_J_per_kg_eff
    else:
        # a table or map model (docs/model.md §7): the DP's own operating line. Linear between its points its
        # derivative jumps at every point and IPOPT crawls (measured: minutes per mesh instead of seconds), so
        # the NLP takes a cubic B-spline through the line sampled every FUEL_LINE_SPLINE_STEP_W: it rounds each
        # kink over one sample, within FUEL_LINE_SPLINE_RTOL of the line (checked here)
        rate = fuel_line_spline(c).map(K)(ca.transpose(pg_W)).T
    fuel_g = 1e3 * (ca.sum1(rate * dt) + c.idle_fuel_kg_per_s * dwell)
    opti.minimize(fuel_g)

    # Warm start from the trajectory.
    if not fix_speed:
        opti.set_initial(v, warm.speed.values)
    opti.set_initial(soc, warm.soc.values)
    opti.set_initial(ib, warm.battery_current.values / 100)
    opti.set_initial(iq, np.nan_to_num(warm.motor_current.values) / 100)
    if settings.formulation == "relaxed":
        opti.set_initial(pg, warm.generator_power.values / 1e3)
        opti.set_initial(ph, np.minimum(warm.brake_power.values, 0) / 1e3)
    else:
        vb = 0.5 * (warm.speed.values[:-1] + warm.speed.values[1:])
        for f, pw_warm in ((fg, warm.generator_power.values), (fb, warm.battery_power.values),
                           (fh, np.minimum(warm.brake_power.values, 0))):
            seg = pw_warm / vb / 1e3
            node = np.concatenate([[0.0], 0.5 * (seg[:-1] + seg[1:]), [0.0]])
            opti.set_initial(f, node)
    if mode == "free":
        opti.set_initial(ratio, warm.ratio.values)
    elif mode == "state":
        r = warm.ratio_node.values if "ratio_node" in warm else np.concatenate([warm.ratio.values, warm.ratio.values[-1:]])
        opti.set_initial(rn, r)

    base_opts = {"print_level": _print_level(), "max_iter": settings.max_iter,
                 "tol": settings.tol, "sb": "yes"}
    # A small barrier parameter from the start: the DP warm start is close to the optimum.
    opti.solver("ipopt", {"print_time": False}, {**base_opts, "mu_init": 1e-3, **_ipopt_options()})

    # Smoothing continuation: a wide smoothing first (robust from the DP's kinks), then narrower ones,
    # each warm-started from the previous optimum (primal and dual).
    schedule = [w for w in (1000.0, 300.0, 100.0, 30.0, 10.0, 3.0, 1.0) if w > settings.smoothing_W] + [settings.smoothing_W]
    iterations, sol, continuation = 0, None, []
    bar = progress(total=len(schedule), desc=f"{scenario.name} continuous {settings.formulation}",
                   unit="smoothing step") if progress else None
    for i, w in enumerate(schedule):
        opti.set_value(eps, w)
        if i > 0:
            opti.set_initial(sol.value_variables())
            opti.set_initial(opti.lam_g, sol.value(opti.lam_g))
            opti.solver("ipopt", {"print_time": False},
                        {**base_opts, "warm_start_init_point": "yes", "mu_init": 1e-6, "warm_start_bound_push": 1e-9,
                         "warm_start_mult_bound_push": 1e-9, "warm_start_slack_bound_push": 1e-9, **_ipopt_options()})
        try:
            sol = opti.solve()
        except RuntimeError:  # not converged: report the last iterate and its status, never a silent success
            sol = opti.debug
        stats = opti.stats()
        iterations += int(stats.get("iter_count", 0))
        status = stats.get("return_status", "unknown")
        continuation.append({"smoothing_W": w, "status": status, "iterations": int(stats.get("iter_count", 0)),
                             "nlp_fuel_g": float(sol.value(fuel_g))})
        if bar is not None:
            bar.set_postfix_str(f"eps {w:g} W: {status}, {iterations} IPOPT iterations")
            bar.update(1)
        if status not in ("Solve_Succeeded", "Solved_To_Acceptable_Level"):
            break
    if bar is not None:
        bar.close()

    def val(x):
        return np.asarray(sol.value(x), float).reshape(-1)

    v_s, ib_s = val(v), 100 * val(ib)
    ratio_s = np.full(K, tr.ft_ratio) if mode == "fixed" else val(ratio)
    nlp = {"fuel_g": float(sol.value(fuel_g)), "generator_power_W": val(pg_W), "brake_power_W": val(ph_W),
           "motor_current_A": 100 * val(iq), "soc": val(soc), "ratio": ratio_s, "ib_A": ib_s}
    wall = time.perf_counter() - t0
    traj, summary, viol = resimulate(scenario, disc, v_s, ratio_s, ib_s, attrs={
        "title": f"continuous optimum ({settings.formulation}), exact-model re-simulation",
        "formulation": settings.formulation, "ipopt_status": status, "smoothing_W": settings.smoothing_W})
    summary = dict(summary)
    summary.update({
        "formulation": settings.formulation, "ratio_mode": mode, "nlp_fuel_g": nlp["fuel_g"],
        "ipopt_status": status, "ipopt_iterations": iterations, "continuation": continuation, "wall_time_s": wall,
        "imposed_trip_time_s": T, "imposed_soc_final": soc_end,
        "max_violation": largest_violation(viol),
        "all_constraints_ok": all(x["ok"] for x in viol.values()),
    })
    return ContinuousSolution(traj, summary, viol, nlp)
