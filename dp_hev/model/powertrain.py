"""Numba kernels for every block of the series-HEV powertrain (docs/model.md §1).

All functions are pure scalar functions of floats and a :class:`~dp_hev.model.parameters.KernelConstants`
bundle ``c``; they compile with ``cache=True`` and are called from the stage-table, Bellman and rollout
kernels. :mod:`dp_hev.model.powertrain_reference` holds their plain-NumPy twins (the test oracle).

Sign conventions: powers positive in the direction fuel/battery -> wheels; battery current positive
when discharging; motor torque positive when motoring.

The PMS motor runs with ``id = 0`` (docs/model.md §1) unless the parameter set enables field weakening
(docs/model.md §6, ``c.field_weakening``): then :func:`motor_d_current` gives the loss-minimal ``id <= 0`` of
every operating point and the current window, the power and the braking interval use it; wherever
``id = 0`` is feasible the results are those of the ``id = 0`` model.

With a motor map (``c.motor_model``, docs/model.md §8) :func:`dc_power_interval` and :func:`operating_current`
read the map instead of the d-q equations; their "current" outputs are then the motor's torques (N m), which
:func:`motor_torque` and :func:`motor_q_current` turn into the torque and the current (NaN) of either model.

The composed backward chain a DP needs is :func:`dc_power_interval` (wheel demand -> the interval of
DC-link powers that meet it, mechanical brake taking the rest) followed by :func:`split_fuel` (a battery
current -> generator power, fuel and feasibility). :func:`backward_chain` composes both for one point.
"""

from __future__ import annotations

import math

import numpy as np

from numba import njit

from ..base.numba_config import JIT, POWER_TOL_W

__all__ = [
    "dissipation_torque", "motor_d_current", "motor_current_feasible", "motor_current_window", "motor_electric_power", "motor_current_from_electric_power",
    "motor_power_of_current", "inverter_dc_power", "inverter_ac_power", "transmission_motor_power", "transmission_wheel_power",
    "battery_voc_rb", "battery_low_side_power", "battery_current", "battery_link_powers", "dcdc_link_power", "dcdc_low_side_power",
    "fuel_rate", "table_fuel_rate", "line_fuel_rate", "stage_wheel_demand", "dc_power_interval", "dc_power_interval_codes", "split_fuel", "split_fuel_currents", "battery_alone",
    "battery_alone_currents", "operating_current", "backward_chain",
    "motor_map_envelope", "motor_map_electric_power", "motor_map_excess", "motor_torque", "motor_q_current",
    "INFEASIBLE_MOTOR_CURRENT", "INFEASIBLE_MOTOR_VOLTAGE", "INFEASIBLE_MOTOR_MAP_TORQUE", "INFEASIBLE_MOTOR_MAP_SPEED",
]

#: Reason codes returned by :func:`dc_power_interval` (0 = feasible).
INFEASIBLE_MOTOR_CURRENT = 3
INFEASIBLE_MOTOR_VOLTAGE = 4
#: ... and with a motor map (docs/model.md §8): a torque beyond its envelope, a speed beyond its speeds.
INFEASIBLE_MOTOR_MAP_TORQUE = 7
INFEASIBLE_MOTOR_MAP_SPEED = 8


@njit(inline="always", **JIT)
def dissipation_torque(wm, c):
    """Iron, eddy-current, hysteresis and bearing losses as a torque, N m (paper eq. 10); ``wm`` in rad/s."""
    return (c.tdm_c2 * wm + c.tdm_c1) * wm + c.tdm_c0


@njit(**JIT)
def motor_d_current(wm, iq, c):
    """The loss-minimal feasible d-axis current for q-axis current ``iq`` at speed ``wm`` (docs/model.md §6).

    The voltage limit ``(Rm id - pm wm Lq iq)^2 + (Rm iq + pm wm (Ld id + lambda))^2 <= Vdc^2/3`` is a
    quadratic in ``id``; with the current circle ``id^2 + iq^2 <= imax^2`` and ``id <= 0`` the feasible
    ``id`` form an interval (the slice of a convex set). With ``Ld = Lq`` the torque does not depend on
    ``id``, so the copper loss is least at the end of that interval nearest zero: ``id = 0`` where the
    voltage limit holds (maximum torque per ampere), the smallest ``|id|`` that meets it above base speed
    (field weakening). Without field weakening only ``id = 0`` is admitted.

    Returns
    -------
    (id, ok) : d-axis current A (``<= 0``), and whether any feasible ``id`` exists.
    """
    x = c.pole_pairs * wm * c.lq_H * iq
    y = c.rm_ohm * iq + c.pole_pairs * wm * c.flux_Wb
    w = c.pole_pairs * wm * c.ld_H
    vmax2 = c.v_phase_max_V * c.v_phase_max_V
    c0 = x * x + y * y - vmax2
    if c0 <= 0.0:                       # id = 0 meets the voltage limit
        return 0.0, iq * iq <= c.imax_A * c.imax_A * (1.0 + 1e-12)
    if c.field_weakening == 0.0:
        return 0.0, False
    a = c.rm_ohm * c.rm_ohm + w * w
    b = 2.0 * (w * y - c.rm_ohm * x)
    disc = b * b - 4.0 * a * c0
    if disc < 0.0:
        return math.nan, False
    # larger root, written without cancellation (c0 > 0: both roots share the sign of -b)
    sq = math.sqrt(disc)
    if b > 0.0:
        r2 = 2.0 * c0 / (-b - sq)
    else:
        return math.nan, False          # both roots positive: only id > 0 would help
    id_ = r2
    room = c.imax_A * c.imax_A - iq * iq
    if room < 0.0 or id_ * id_ > room * (1.0 + 1e-12):
        return id_, False
    return id_, True


@njit(**JIT)
def motor_current_feasible(wm, iq, c):
    """Whether q-axis current ``iq`` is within the current and voltage limits at ``wm`` (with the d-axis
    current of :func:`motor_d_current`)."""
    return motor_d_current(wm, iq, c)[1]


@njit(**JIT)
def _window_edge(wm, inside, outside, c):
    """Bisection for the edge of the feasible ``iq`` interval between a feasible and an infeasible current."""
    for _ in range(80):
        mid = 0.5 * (inside + outside)
        if motor_current_feasible(wm, mid, c):
            inside = mid
        else:
            outside = mid
        if abs(outside - inside) <= 1e-12 * c.imax_A:
            break
    return inside


@njit(inline="always", **JIT)
def motor_current_window(wm, c):
    """Feasible q-axis current interval at speed ``wm`` from the current and voltage limits.

    Returns
    -------
    (iq_lo, iq_hi, code) : (float, float, int)
        ``code`` is 0 when the interval is non-empty, else :data:`INFEASIBLE_MOTOR_VOLTAGE`.
        With ``id = 0`` the voltage limit ``(Rm iq + pm wm lambda)^2 + (pm wm Lq iq)^2 <= Vdc^2/3`` is a
        quadratic in iq. With field weakening the feasible set in ``(id, iq)`` is convex, so its ``iq``
        range is an interval; its ends are found by bisection from ``iq = 0``.
    """
    if c.field_weakening != 0.0:
        if not motor_current_feasible(wm, 0.0, c):
            return 0.0, 0.0, INFEASIBLE_MOTOR_VOLTAGE
        hi = c.imax_A if motor_current_feasible(wm, c.imax_A, c) else _window_edge(wm, 0.0, c.imax_A, c)
        lo = -c.imax_A if motor_current_feasible(wm, -c.imax_A, c) else _window_edge(wm, 0.0, -c.imax_A, c)
        return lo, hi, 0
    e = c.pole_pairs * wm * c.flux_Wb
    x = c.pole_pairs * wm * c.lq_H
    a = c.rm_ohm * c.rm_ohm + x * x
    b = 2.0 * c.rm_ohm * e
    cc = e * e - c.v_phase_max_V * c.v_phase_max_V
    disc = b * b - 4.0 * a * cc
    if disc < 0.0:
        return 0.0, 0.0, INFEASIBLE_MOTOR_VOLTAGE
    sq = math.sqrt(disc)
    r1 = (-b - sq) / (2.0 * a)
    r2 = (-b + sq) / (2.0 * a)
    lo = max(-c.imax_A, r1)
    hi = min(c.imax_A, r2)
    if lo > hi:
        return lo, hi, INFEASIBLE_MOTOR_VOLTAGE
    return lo, hi, 0


@njit(**JIT)
def motor_power_of_current(wm, iq, c):
    """Electrical power ``Pe = wm k iq + 1.5 Rm (iq^2 + id^2)`` (W) at q-axis current ``iq``, with the
    d-axis current of :func:`motor_d_current` (0 without field weakening)."""
    k = 1.5 * c.pole_pairs * c.flux_Wb
    id_ = 0.0
    if c.field_weakening != 0.0:
        id_ = motor_d_current(wm, iq, c)[0]
    return wm * k * iq + 1.5 * c.rm_ohm * (iq * iq + id_ * id_)


@njit(**JIT)
def motor_electric_power(wm, tm, c):
    """Electrical input power ``Pe`` (W) and current ``iqm`` (A) for shaft speed ``wm`` and torque ``tm``.

    ``iqm = (Tm - Tdm)/(1.5 pm lambda)``, ``Pe = wm (Tm - Tdm) + 1.5 Rm (iqm^2 + idm^2)`` (docs/model.md §1, both
    directions; ``idm`` from :func:`motor_d_current`, zero without field weakening).
    """
    k = 1.5 * c.pole_pairs * c.flux_Wb
    te = tm - dissipation_torque(wm, c)
    iq = te / k
    return motor_power_of_current(wm, iq, c), iq


@njit(**JIT)
def motor_current_from_electric_power(wm, pe, c):
    """Inverse of :func:`motor_electric_power` in the current (``id = 0``): the root of
    ``1.5 Rm iq^2 + wm k iq - Pe = 0`` on the branch through ``iq = 0`` (the physical one). Returns NaN
    where no real root exists."""
    k = 1.5 * c.pole_pairs * c.flux_Wb
    b = wm * k
    disc = b * b + 6.0 * c.rm_ohm * pe
    if disc < 0.0:
        if disc < -1e-9 * b * b:
            return math.nan
        disc = 0.0  # Pe at the minimum of the convex Pe(iq): rounding only
    # Written as 2 Pe / (b + sqrt(...)) to avoid cancellation near Pe = 0.
    return 2.0 * pe / (b + math.sqrt(disc))


@njit(**JIT)
def _current_for_power_between(wm, pe, i_a, i_b, c):
    """``iq`` in ``[i_a, i_b]`` (either order) with ``motor_power_of_current(iq) = pe``, by bisection; ``Pe``
    must be monotone between the two currents (one side of the minimum of the convex ``Pe(iq)``)."""
    f_a = motor_power_of_current(wm, i_a, c) - pe
    for _ in range(100):
        mid = 0.5 * (i_a + i_b)
        f_m = motor_power_of_current(wm, mid, c) - pe
        if (f_m > 0.0) == (f_a > 0.0):
            i_a, f_a = mid, f_m
        else:
            i_b = mid
        if abs(i_b - i_a) <= 1e-13 * c.imax_A:
            break
    return 0.5 * (i_a + i_b)


@njit(**JIT)
def _min_power_current(wm, a, b, c):
    """The current of least ``Pe`` on ``[a, b]``. ``Pe(iq)`` is convex (with field weakening ``id(iq)^2``
    is the square of a convex non-negative function). Where ``id = 0`` at the ``id = 0`` model's
    minimum, that point is the minimum (``Pe`` with field weakening is never below the ``id = 0`` one);
    otherwise golden-section search."""
    k = 1.5 * c.pole_pairs * c.flux_Wb
    i0 = min(max(-wm * k / (3.0 * c.rm_ohm), a), b)
    if c.field_weakening == 0.0 or motor_d_current(wm, i0, c)[0] == 0.0:
        return i0
    g = 0.5 * (math.sqrt(5.0) - 1.0)
    lo, hi = a, b
    x1 = hi - g * (hi - lo)
    x2 = lo + g * (hi - lo)
    f1 = motor_power_of_current(wm, x1, c)
    f2 = motor_power_of_current(wm, x2, c)
    for _ in range(90):
        if f1 <= f2:
            hi, x2, f2 = x2, x1, f1
            x1 = hi - g * (hi - lo)
            f1 = motor_power_of_current(wm, x1, c)
        else:
            lo, x1, f1 = x1, x2, f2
            x2 = lo + g * (hi - lo)
            f2 = motor_power_of_current(wm, x2, c)
        if hi - lo <= 1e-10 * c.imax_A:
            break
    return 0.5 * (lo + hi)


@njit(inline="always", **JIT)
def inverter_dc_power(pe, c):
    """DC-link power for motor electrical power ``pe``: ``Pi = eta_i^sign(P) P`` inverted."""
    return pe / c.eta_i if pe > 0.0 else pe * c.eta_i


@njit(**JIT)
def inverter_ac_power(pdc, c):
    """Motor-side (AC) power for DC-link power ``pdc``: ``Pi = eta_i^sign(Pdc) Pdc``."""
    return pdc * c.eta_i if pdc > 0.0 else pdc / c.eta_i


@njit(inline="always", **JIT)
def transmission_motor_power(pt, c):
    """Motor shaft power ``Pm`` for wheel power ``pt``: ``Pt = eta_t^sign(Pm) Pm`` inverted."""
    return pt / c.eta_t if pt > 0.0 else pt * c.eta_t


@njit(inline="always", **JIT)
def transmission_wheel_power(pm, c):
    """Wheel power ``Pt = eta_t^sign(Pm) Pm``."""
    return pm * c.eta_t if pm > 0.0 else pm / c.eta_t


@njit(**JIT)
def battery_voc_rb(ib, soc, c):
    """Open-circuit voltage V and internal resistance ohm acting on current ``ib`` (A, > 0 discharging) at state of
    charge ``soc``: the constants, or the table's values (docs/model.md §9: linear in SoC between its points, the
    discharge resistance for ``ib > 0``, the charge resistance otherwise; the end values beyond the table, which
    only an SoC already outside the window can reach)."""
    if c.battery_model == 0.0:
        return c.voc_V, c.rb_ohm
    n = c.bat_n
    o = c.bat_off
    t = c.tables
    if soc <= t[o]:
        j, w = 0, 0.0
    elif soc >= t[o + n - 1]:
        j, w = n - 2, 1.0
    else:
        lo, hi = 0, n - 1            # bisection: t[o + lo] <= soc < t[o + hi]
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if t[o + mid] <= soc:
                lo = mid
            else:
                hi = mid
        j = lo
        w = (soc - t[o + j]) / (t[o + j + 1] - t[o + j])
    voc = (1.0 - w) * t[o + n + j] + w * t[o + n + j + 1]
    r0 = o + (2 * n if ib > 0.0 else 3 * n) + j
    return voc, (1.0 - w) * t[r0] + w * t[r0 + 1]


@njit(**JIT)
def battery_low_side_power(ib, soc, c):
    """Terminal (low-side) power ``Pbl = ib (Voc - Rb ib)`` at state of charge ``soc``, W."""
    if c.battery_model == 0.0:      # (no nested call on the constant battery's path: it is in the innermost loops)
        return ib * (c.voc_V - c.rb_ohm * ib)
    voc, rb = battery_voc_rb(ib, soc, c)
    return ib * (voc - rb * ib)


@njit(**JIT)
def battery_current(pbl, soc, c):
    """Battery current for low-side power ``pbl`` at state of charge ``soc``:
    ``ib = (Voc - sqrt(Voc^2 - 4 Rb Pbl)) / (2 Rb)`` (``ib`` has the sign of ``pbl``, which picks the resistance).

    Returns NaN beyond the maximum transferable power ``Voc^2/(4 Rb)``.
    """
    if c.battery_model == 0.0:
        voc, rb = c.voc_V, c.rb_ohm
    else:
        voc, rb = battery_voc_rb(pbl, soc, c)
    disc = voc * voc - 4.0 * rb * pbl
    if disc < 0.0:
        return math.nan
    # Rationalised form, exact near pbl = 0.
    return 2.0 * pbl / (voc + math.sqrt(disc))


@njit(**JIT)
def battery_link_powers(ib, soc, c):
    """DC-link power (W) of battery currents ``ib`` (n,) at states of charge ``soc`` (n,): through the DC/DC."""
    out = np.empty(ib.shape[0])
    for k in range(ib.shape[0]):
        out[k] = dcdc_link_power(battery_low_side_power(ib[k], soc[k], c), c)
    return out


@njit(inline="always", **JIT)
def dcdc_link_power(pbl, c):
    """DC-link side power of the DC/DC: ``eta_dc Pbl`` discharging, ``Pbl/eta_dc`` charging."""
    return pbl * c.eta_dc if pbl > 0.0 else pbl / c.eta_dc


@njit(**JIT)
def dcdc_low_side_power(pb, c):
    """Inverse of :func:`dcdc_link_power`."""
    return pb / c.eta_dc if pb > 0.0 else pb * c.eta_dc


@njit(**JIT)
def fuel_rate(pg, c):
    """Fuel mass rate of the running engine at generator output ``pg`` (W), kg/s (docs/model.md §1, §7).

    The linear model: ``qf0 + Pg/(QHV alpha_f)``. A table or map model: the operating line
    (its fuel rates over its generator powers, packed in ``c.tables``), linear between its points; ``pg`` is within
    ``[0, pg_max_W]`` wherever the callers ask (they check the limit first).
    """
    if c.fuel_model == 0.0:
        return c.idle_fuel_kg_per_s + pg / c.fuel_J_per_kg_eff
    return line_fuel_rate(pg, c)


@njit(**JIT)
def line_fuel_rate(pg, c):
    """:func:`table_fuel_rate` of the operating line packed in ``c.tables`` (powers, then fuel rates)."""
    n = c.fuel_n
    return table_fuel_rate(pg, c.tables[:n], c.tables[n:2 * n])


@njit(**JIT)
def table_fuel_rate(pg, p, q):
    """Linear interpolation of the operating line ``q`` (n,) over the powers ``p`` (n,) at ``pg``; the end
    values beyond the ends (callers keep ``pg`` inside)."""
    n = p.shape[0]
    if pg <= p[0]:
        return q[0]
    if pg >= p[n - 1]:
        return q[n - 1]
    lo, hi = 0, n - 1
    while hi - lo > 1:                 # bisection: the segment p[lo] <= pg < p[hi]
        mid = (lo + hi) // 2
        if p[mid] <= pg:
            lo = mid
        else:
            hi = mid
    t = (pg - p[lo]) / (p[hi] - p[lo])
    return q[lo] + t * (q[hi] - q[lo])


@njit(**JIT)
def stage_wheel_demand(v0, v1, ds, sin_grade, c):
    """Wheel power and duration of a distance stage with constant acceleration.

    ``a = (v1^2 - v0^2)/(2 ds)``, ``dt = 2 ds/(v0 + v1)``. The distance-averaged force uses the exact
    integral of ``v^2`` (linear in s), so ``Pw dt`` is the stage's exact mechanical energy.

    Returns
    -------
    (pw, dt, accel) : wheel power W, stage time s, acceleration m/s^2
    """
    dt = 2.0 * ds / (v0 + v1)
    accel = (v1 * v1 - v0 * v0) / (2.0 * ds)
    force = (c.mass_kg * accel + c.rolling_N + c.drag_N_s2_per_m2 * 0.5 * (v0 * v0 + v1 * v1)
             + c.mass_kg * c.gravity_m_per_s2 * sin_grade)
    return force * ds / dt, dt, accel


@njit(inline="always", **JIT)
def dc_power_interval(wm, pw, c):
    """The interval of DC-link powers that meet wheel power ``pw`` at motor speed ``wm``.

    Motoring (or when the motor's own zero-current drag already exceeds the demanded deceleration) there
    is one operating point and ``p_lo == p_hi``. When braking harder than that, the mechanical brake may
    take any part of the demand: ``p_lo`` is the most regeneration the motor's current and voltage limits
    allow, ``p_hi`` the least (zero current, all braking mechanical). Fuel is minimised by the smallest
    DC-link power the battery can absorb; :func:`split_fuel` uses the interval.

    Returns
    -------
    (p_lo, p_hi, iq_lo, iq_hi, code) : DC-link power bounds (W), the motor currents at them (A), reason
    code (0 feasible, :data:`INFEASIBLE_MOTOR_CURRENT`, :data:`INFEASIBLE_MOTOR_VOLTAGE`).
    """
    if c.motor_model != 0.0:
        return _dc_power_interval_map(wm, pw, c)
    k = 1.5 * c.pole_pairs * c.flux_Wb
    tdm = dissipation_torque(wm, c)
    # Current needed to meet the demand exactly with no brake.
    pm = transmission_motor_power(pw, c)
    iq_req = (pm / wm - tdm) / k
    pt_zero = transmission_wheel_power(wm * tdm, c)   # wheel power with zero current (motor drag only)
    if c.field_weakening != 0.0:
        return _dc_power_interval_fw(wm, pw, iq_req, pt_zero, c)
    ilo, ihi, code = motor_current_window(wm, c)
    if code != 0:
        return math.nan, math.nan, math.nan, math.nan, code
    if pw >= pt_zero:
        if iq_req > ihi:
            if iq_req > c.imax_A:
                return math.nan, math.nan, math.nan, math.nan, INFEASIBLE_MOTOR_CURRENT
            return math.nan, math.nan, math.nan, math.nan, INFEASIBLE_MOTOR_VOLTAGE
        if iq_req < ilo:
            # Cannot regenerate that little: would need the brake with positive current, never allowed.
            return math.nan, math.nan, math.nan, math.nan, INFEASIBLE_MOTOR_VOLTAGE
        pe = wm * k * iq_req + 1.5 * c.rm_ohm * iq_req * iq_req
        pdc = inverter_dc_power(pe, c)
        return pdc, pdc, iq_req, iq_req, 0
    # Braking: currents in [max(ilo, iq_req), min(ihi, 0)] are feasible with the brake taking the rest.
    a = max(ilo, iq_req)
    b = min(ihi, 0.0)
    if a > b:
        return math.nan, math.nan, math.nan, math.nan, INFEASIBLE_MOTOR_VOLTAGE
    # Pe(iq) = wm k iq + 1.5 Rm iq^2 is convex with its minimum at -wm k/(3 Rm).
    i_min = min(max(-wm * k / (3.0 * c.rm_ohm), a), b)
    pe_lo = wm * k * i_min + 1.5 * c.rm_ohm * i_min * i_min
    pe_a = wm * k * a + 1.5 * c.rm_ohm * a * a
    pe_b = wm * k * b + 1.5 * c.rm_ohm * b * b
    if pe_a >= pe_b:
        pe_hi, i_hi = pe_a, a
    else:
        pe_hi, i_hi = pe_b, b
    return inverter_dc_power(pe_lo, c), inverter_dc_power(pe_hi, c), i_min, i_hi, 0


@njit(**JIT)
def dc_power_interval_codes(ww, ratios, pw, c):
    """The reason code of :func:`dc_power_interval` (0 feasible) at motor speeds ``ratios * ww`` for wheel speed
    ``ww`` (rad/s) and wheel power ``pw`` (W); ``ratios`` (n,)."""
    out = np.empty(ratios.shape[0], np.int64)
    for m in range(ratios.shape[0]):
        out[m] = dc_power_interval(ratios[m] * ww, pw, c)[4]
    return out


@njit(**JIT)
def _dc_power_interval_fw(wm, pw, iq_req, pt_zero, c):
    """:func:`dc_power_interval` with field weakening (docs/model.md §6). Same interval logic; feasibility is
    checked at the currents that matter (one or two d-axis solves on the common path) and the window
    edge is bisected only when regeneration is limited by it."""
    if pw >= pt_zero:
        ok = motor_current_feasible(wm, iq_req, c)
        if not ok:
            if abs(iq_req) > c.imax_A:
                return math.nan, math.nan, math.nan, math.nan, INFEASIBLE_MOTOR_CURRENT
            return math.nan, math.nan, math.nan, math.nan, INFEASIBLE_MOTOR_VOLTAGE
        pdc = inverter_dc_power(motor_power_of_current(wm, iq_req, c), c)
        return pdc, pdc, iq_req, iq_req, 0
    if not motor_current_feasible(wm, 0.0, c):
        return math.nan, math.nan, math.nan, math.nan, INFEASIBLE_MOTOR_VOLTAGE
    b = 0.0
    a = iq_req
    if not motor_current_feasible(wm, a, c):
        # the feasible currents are an interval containing 0: regeneration is limited at its lower edge
        far = max(iq_req, -c.imax_A)
        a = far if motor_current_feasible(wm, far, c) else _window_edge(wm, 0.0, far, c)
    i_min = _min_power_current(wm, a, b, c)
    pe_lo = motor_power_of_current(wm, i_min, c)
    pe_a = motor_power_of_current(wm, a, c)
    pe_b = motor_power_of_current(wm, b, c)
    if pe_a >= pe_b:
        pe_hi, i_hi = pe_a, a
    else:
        pe_hi, i_hi = pe_b, b
    return inverter_dc_power(pe_lo, c), inverter_dc_power(pe_hi, c), i_min, i_hi, 0


@njit(**JIT)
def split_fuel(ib, soc, p_lo, p_hi, dt, c):
    """Fuel of one stage for battery current ``ib`` at state of charge ``soc`` (the stage's start) given the DC-link interval ``[p_lo, p_hi]``.

    The battery delivers ``Pb`` to the DC link; the generator covers ``Pr = max(0, p_lo - Pb)`` (no
    generation is spent on the brake). Feasible iff ``Pb <= p_hi`` (the battery can absorb what is not
    braked), ``0 <= Pg <= Pg_max`` and ``ib`` within the C-rate limits.

    Returns
    -------
    (fuel_kg, pg_W, ok)
    """
    voc, rb = battery_voc_rb(ib, soc, c)
    nf = c.fuel_n
    return _split_at(ib, p_lo, p_hi + POWER_TOL_W, dt, voc, rb, rb, c.ib_min_A, c.ib_max_A, c.eta_dc, c.eta_r,
                     c.pg_max_W, c.fuel_model == 0.0, c.idle_fuel_kg_per_s, c.fuel_J_per_kg_eff, c.tables[:nf],
                     c.tables[nf:2 * nf])


@njit(inline="always")
def _split_at(ib, p_lo, p_top, dt, voc, r_dis, r_chg, ib_min, ib_max, eta_dc, eta_r, pg_max, linear, q0, F, fp, fq):
    """:func:`split_fuel` with the constants and the battery at the stage's SoC as scalars (``p_top`` = ``p_hi`` +
    the power tolerance): its one body, inlined (Numba IR) into it and into :func:`split_fuel_currents`' loop."""
    if ib < ib_min or ib > ib_max:
        return math.inf, math.nan, False
    pbl = ib * (voc - (r_dis if ib > 0.0 else r_chg) * ib)
    pb = pbl * eta_dc if pbl > 0.0 else pbl / eta_dc
    if pb > p_top:
        return math.inf, math.nan, False
    pr = p_lo - pb
    if pr < 0.0:
        pr = 0.0
    pg = pr / eta_r
    if pg > pg_max:
        return math.inf, math.nan, False
    return dt * (q0 + pg / F if linear else table_fuel_rate(pg, fp, fq)), pg, True


@njit(**JIT)
def split_fuel_currents(ib, soc, p_lo, p_hi, dt, c):
    """:func:`split_fuel` for each battery current of ``ib`` (n,), one stage: ``(fuel_kg, pg_W, ok)``, each (n,).

    What the closed-loop controllers (ECMS over a current grid) and the cycle DP's rollout evaluate per step. The
    constants are read once (the battery at ``soc`` too) and each current goes through :func:`split_fuel`'s own body
    (``_split_at``, inlined), so the values are its values bit for bit (tested); calling it per current passed the
    constants (which hold an array) down four nested calls, ~55 ns a current in reference counts, ~10x the work.
    """
    n = ib.shape[0]
    fuel = np.empty(n)
    pg = np.empty(n)
    ok = np.empty(n, np.bool_)
    voc, r_dis = battery_voc_rb(1.0, soc, c)
    r_chg = battery_voc_rb(-1.0, soc, c)[1]
    ib_min, ib_max, eta_dc, eta_r, pg_max = c.ib_min_A, c.ib_max_A, c.eta_dc, c.eta_r, c.pg_max_W
    linear = c.fuel_model == 0.0
    q0, F = c.idle_fuel_kg_per_s, c.fuel_J_per_kg_eff
    nf = c.fuel_n
    fp, fq = c.tables[:nf], c.tables[nf:2 * nf]
    top = p_hi + POWER_TOL_W
    for i in range(n):
        fuel[i], pg[i], ok[i] = _split_at(ib[i], p_lo, top, dt, voc, r_dis, r_chg, ib_min, ib_max, eta_dc, eta_r,
                                          pg_max, linear, q0, F, fp, fq)
    return fuel, pg, ok


@njit(**JIT)
def battery_alone(ib, soc, p_lo, p_hi, c):
    """Whether battery current ``ib`` (at state of charge ``soc``) alone meets a DC-link interval ``[p_lo, p_hi]`` (the engine stopped: no
    generation), within the C-rate limits."""
    voc, rb = battery_voc_rb(ib, soc, c)
    return _alone_at(ib, p_lo, p_hi, voc, rb, rb, c.ib_min_A, c.ib_max_A, c.eta_dc)


@njit(inline="always")
def _alone_at(ib, p_lo, p_hi, voc, r_dis, r_chg, ib_min, ib_max, eta_dc):
    """:func:`battery_alone` with the battery at the stage's SoC as scalars: its one body (as :func:`_split_at`)."""
    if ib < ib_min or ib > ib_max:
        return False
    pbl = ib * (voc - (r_dis if ib > 0.0 else r_chg) * ib)
    pb = pbl * eta_dc if pbl > 0.0 else pbl / eta_dc
    return pb <= p_hi + POWER_TOL_W and p_lo - pb <= POWER_TOL_W


@njit(**JIT)
def battery_alone_currents(ib, soc, p_lo, p_hi, c):
    """:func:`battery_alone` for each battery current of ``ib`` (n,): bool (n,); the constants read once, as in
    :func:`split_fuel_currents`."""
    n = ib.shape[0]
    ok = np.empty(n, np.bool_)
    voc, r_dis = battery_voc_rb(1.0, soc, c)
    r_chg = battery_voc_rb(-1.0, soc, c)[1]
    ib_min, ib_max, eta_dc = c.ib_min_A, c.ib_max_A, c.eta_dc
    for i in range(n):
        ok[i] = _alone_at(ib[i], p_lo, p_hi, voc, r_dis, r_chg, ib_min, ib_max, eta_dc)
    return ok


@njit(**JIT)
def operating_current(wm, pdc, p_lo, p_hi, iq_lo, iq_hi, at_lo, c):
    """Motor current at DC-link power ``pdc`` inside ``[p_lo, p_hi]`` of :func:`dc_power_interval`.

    At an end of the interval the current is the one :func:`dc_power_interval` found; only inside it
    is ``Pe(iq)`` inverted. The ends matter: the most regeneration often sits at the minimum of the
    convex ``Pe(iq)``, where inverting it would lose half the digits.
    """
    if at_lo or abs(pdc - p_lo) <= 1e-12 * abs(p_lo):
        return iq_lo
    if abs(pdc - p_hi) <= 1e-12 * abs(p_hi) + POWER_TOL_W:
        return iq_hi
    if c.motor_model != 0.0:
        return _map_torque_at_power(wm, inverter_ac_power(pdc, c), iq_lo, iq_hi, c)
    pe = inverter_ac_power(pdc, c)
    iq = motor_current_from_electric_power(wm, pe, c)
    if c.field_weakening != 0.0 and not (motor_d_current(wm, iq, c)[0] == 0.0 and iq_lo <= iq <= 0.0):
        # field weakening: Pe(iq) is convex with its minimum at iq_lo; take the branch towards iq = 0 (the
        # id = 0 model's choice, least regenerative torque) when it reaches pe, else the one towards iq_hi
        far = 0.0 if pe <= motor_power_of_current(wm, 0.0, c) else iq_hi
        iq = _current_for_power_between(wm, pe, iq_lo, far, c)
    return iq


@njit(**JIT)
def backward_chain(ww, fw, ratio, pb, soc, c):
    """The composed backward chain for one operating point.

    Parameters
    ----------
    ww : float
        Wheel speed, rad/s.
    fw : float
        Wheel force demand (inertia + resistances + grade), N.
    ratio : float
        Transmission ratio ``N = wm/ww``.
    pb : float
        Battery power delivered to the DC link, W.
    soc : float
        State of charge (the battery's voltage and resistance, docs/model.md §9).

    Returns
    -------
    (pg, fuel_rate, ph, feasible) : generator power W, fuel rate kg/s, brake power W (<= 0), flag.
    """
    v = ww * c.wheel_radius_m
    wm = ratio * ww
    pw = fw * v
    ib = battery_current(dcdc_low_side_power(pb, c), soc, c)
    if not (c.ib_min_A <= ib <= c.ib_max_A):
        return math.nan, math.nan, math.nan, False
    p_lo, p_hi, iq_lo, iq_hi, code = dc_power_interval(wm, pw, c)
    if code != 0 or pb > p_hi + POWER_TOL_W:
        return math.nan, math.nan, math.nan, False
    pr = max(0.0, p_lo - pb)
    pg = pr / c.eta_r
    if pg > c.pg_max_W:
        return math.nan, math.nan, math.nan, False
    x = operating_current(wm, pr + pb, p_lo, p_hi, iq_lo, iq_hi, pr > 0.0, c)
    pt = transmission_wheel_power(wm * motor_torque(wm, x, c), c)
    ph = min(0.0, pw - pt)
    return pg, fuel_rate(pg, c), ph, True


# --- the traction motor as a map (docs/model.md §8) -------------------------------------------------------------

@njit(**JIT)
def motor_torque(wm, x, c):
    """Shaft torque (N m) of the operating variable ``x`` of :func:`dc_power_interval` / :func:`operating_current`:
    the q-axis current of the d-q model (``1.5 pm lambda iq + Tdm``), the torque itself with a motor map."""
    if c.motor_model != 0.0:
        return x
    return (1.5 * c.pole_pairs * c.flux_Wb) * x + dissipation_torque(wm, c)


@njit(**JIT)
def motor_q_current(x, c):
    """The q-axis current (A) of the operating variable ``x``: ``x`` for the d-q model, NaN for a map (a map has
    no current)."""
    if c.motor_model != 0.0:
        return math.nan
    return x


# The map travels packed in ``c.tables`` from ``c.mmap_off``: speeds | torques | loss (row per speed) | t_min | t_max
# (:class:`dp_hev.model.parameters.KernelConstants`: every array in the constants costs each kernel call that passes
# them a reference-count update, so one array holds all tables). These accessors are inlined.

@njit(inline="always")
def _mw(c, i):
    return c.tables[c.mmap_off + i]


@njit(inline="always")
def _mt(c, j):
    return c.tables[c.mmap_off + c.mmap_nw + j]


@njit(inline="always")
def _ml(c, i, j):
    return c.tables[c.mmap_off + c.mmap_nw + c.mmap_nt + i * c.mmap_nt + j]


@njit(inline="always")
def _menv(c, side, i):
    """Envelope at speed node ``i``: ``side`` 0 the generating (t_min), 1 the motoring (t_max)."""
    return c.tables[c.mmap_off + c.mmap_nw + c.mmap_nt + c.mmap_nw * c.mmap_nt + side * c.mmap_nw + i]


@njit(**JIT)
def _axis_cell(data, off, n, x, step):
    """Index ``i`` with ``axis[i] <= x <= axis[i + 1]`` of the axis ``data[off:off + n]`` (the last cell for
    ``x = axis[-1]``), -1 outside. ``step > 0``: the axis is evenly spaced by ``step`` (checked on load), the cell
    is computed, not searched."""
    if not (x >= data[off] and x <= data[off + n - 1]):
        return -1
    if step > 0.0:
        i = int((x - data[off]) / step)
        if i > n - 2:
            i = n - 2
        # rounding of the division: step to the cell that holds x
        while i > 0 and data[off + i] > x:
            i -= 1
        while i < n - 2 and data[off + i + 1] < x:
            i += 1
        return i
    lo = 0
    hi = n - 1
    while hi - lo > 1:
        mid = (lo + hi) >> 1
        if data[off + mid] <= x:
            lo = mid
        else:
            hi = mid
    return lo


@njit(**JIT)
def motor_map_envelope(wm, c):
    """The map's torque envelope at speed ``wm``, linear between its speeds.

    Returns
    -------
    (t_min, t_max, i, s) : N m, N m, the speed cell (-1 outside the map's speeds) and the position in it.
    """
    i = _axis_cell(c.tables, c.mmap_off, c.mmap_nw, wm, c.mmap_w_step)
    if i < 0:
        return math.nan, math.nan, -1, math.nan
    s = (wm - _mw(c, i)) / (_mw(c, i + 1) - _mw(c, i))
    t_min = (1.0 - s) * _menv(c, 0, i) + s * _menv(c, 0, i + 1)
    t_max = (1.0 - s) * _menv(c, 1, i) + s * _menv(c, 1, i + 1)
    return t_min, t_max, i, s


@njit(**JIT)
def _map_node_loss(i, s, j, c):
    """The loss at torque node ``j``, interpolated to the speed ``(i, s)`` (W)."""
    return (1.0 - s) * _ml(c, i, j) + s * _ml(c, i + 1, j)


@njit(**JIT)
def _map_power(wm, i, s, tm, c):
    """Electrical power ``w T + L(w, T)`` at a speed in cell ``(i, s)`` (W); bilinear, NaN outside the torques."""
    j = _axis_cell(c.tables, c.mmap_off + c.mmap_nw, c.mmap_nt, tm, c.mmap_t_step)
    if j < 0:
        return math.nan
    return _map_power_in(wm, i, s, tm, j, c)


@njit(**JIT)
def _map_power_in(wm, i, s, tm, j, c):
    """:func:`_map_power` with the torque's cell ``j`` known."""
    ty = (tm - _mt(c, j)) / (_mt(c, j + 1) - _mt(c, j))
    return wm * tm + (1.0 - ty) * _map_node_loss(i, s, j, c) + ty * _map_node_loss(i, s, j + 1, c)


@njit(**JIT)
def _map_slope(wm, i, s, j, c):
    """``dPe/dT`` on the map's torque piece ``[T_j, T_j+1]`` at the speed ``(i, s)``, W per N m."""
    dt = _mt(c, j + 1) - _mt(c, j)
    return wm + (_map_node_loss(i, s, j + 1, c) - _map_node_loss(i, s, j, c)) / dt


@njit(**JIT)
def motor_map_electric_power(wm, tm, c):
    """Electrical power (W) of the motor map at speed ``wm`` (rad/s) and torque ``tm`` (N m); NaN outside the
    map's speeds or beyond its envelope."""
    t_min, t_max, i, s = motor_map_envelope(wm, c)
    if i < 0 or tm > t_max or tm < t_min:
        return math.nan
    return _map_power(wm, i, s, tm, c)


@njit(**JIT)
def _dc_power_interval_map(wm, pw, c):
    """:func:`dc_power_interval` of a motor map: the "currents" returned are the torques at the ends.

    Motoring (the demanded torque ``>= 0``) one point, within the motoring envelope. Braking, the motor may
    take any torque from ``max(t_min, t_req)`` up to zero, the brake the rest; ``Pe(T)`` is linear between the
    map's torque nodes at a fixed speed, so its least and largest values over that interval lie at its ends or
    at the nodes inside it: with a convex loss (``c.mmap_convex``) the least is the node where the slope turns
    (bisection over the pieces) and the largest an end; otherwise every node inside is evaluated. Exact either way.
    """
    t_min, t_max, i, s = motor_map_envelope(wm, c)
    if i < 0:
        return math.nan, math.nan, math.nan, math.nan, INFEASIBLE_MOTOR_MAP_SPEED
    t_req = transmission_motor_power(pw, c) / wm
    if t_req >= 0.0:
        if t_req > t_max:
            return math.nan, math.nan, math.nan, math.nan, INFEASIBLE_MOTOR_MAP_TORQUE
        pdc = inverter_dc_power(_map_power(wm, i, s, t_req, c), c)
        return pdc, pdc, t_req, t_req, 0
    a = max(t_min, t_req)
    ja = _axis_cell(c.tables, c.mmap_off + c.mmap_nw, c.mmap_nt, a, c.mmap_t_step)
    j0 = c.mmap_j0                       # the cell of zero torque, fixed per map
    pe_lo = _map_power_in(wm, i, s, 0.0, j0, c)
    t_lo = 0.0
    pe_hi = pe_lo
    t_hi = 0.0
    pe_a = _map_power_in(wm, i, s, a, ja, c)
    if pe_a < pe_lo:
        pe_lo, t_lo = pe_a, a
    if pe_a > pe_hi:
        pe_hi, t_hi = pe_a, a
    if c.mmap_convex != 0.0:
        # every row's loss convex in T up to zero (checked on load): Pe's slopes do not fall, so its least value
        # is where the slope turns >= 0, found by bisection over the pieces; its largest is at an end (above)
        lo = ja
        hi = j0 + 1
        while lo < hi:
            mid = (lo + hi) >> 1
            if _map_slope(wm, i, s, mid, c) >= 0.0:
                hi = mid
            else:
                lo = mid + 1
        if ja < lo <= j0:
            tj = _mt(c, lo)
            if a < tj < 0.0:
                pj = wm * tj + _map_node_loss(i, s, lo, c)
                if pj < pe_lo:
                    pe_lo, t_lo = pj, tj
        return inverter_dc_power(pe_lo, c), inverter_dc_power(pe_hi, c), t_lo, t_hi, 0
    # the torque nodes strictly inside (a, 0): from the one above a's cell up to 0's cell
    for j in range(ja + 1, j0 + 1):
        tj = _mt(c, j)
        if tj <= a or tj >= 0.0:
            continue
        pj = wm * tj + _map_node_loss(i, s, j, c)
        if pj < pe_lo:
            pe_lo, t_lo = pj, tj
        if pj > pe_hi:
            pe_hi, t_hi = pj, tj
    return inverter_dc_power(pe_lo, c), inverter_dc_power(pe_hi, c), t_lo, t_hi, 0


@njit(**JIT)
def motor_map_excess(wm, pw, c):
    """How far the demand ``pw`` (W at the wheel) at motor speed ``wm`` lies outside the motor map.

    Returns
    -------
    (w_over, t_over, t_req, t_min, t_max, w_near) : the speed beyond the map's speeds (rad/s, <= 0 inside), the
    torque beyond the envelope at the nearest map speed ``w_near`` (N m, 0 inside), the demanded torque and that
    envelope (N m).
    """
    w_first = _mw(c, 0)
    w_last = _mw(c, c.mmap_nw - 1)
    w_near = min(max(wm, w_first), w_last)
    t_min, t_max, _, _ = motor_map_envelope(w_near, c)
    t_req = transmission_motor_power(pw, c) / wm
    return (max(wm - w_last, w_first - wm), max(t_req - t_max, t_min - t_req, 0.0), t_req, t_min, t_max, w_near)


@njit(**JIT)
def _map_torque_between(wm, i, s, pe, t_from, t_to, c):
    """The first torque from ``t_from`` towards ``t_to`` where the map's ``Pe(T) = pe`` (piecewise linear between
    torque nodes: solved exactly per piece); NaN if ``pe`` is not reached."""
    step = 1.0 if t_to > t_from else -1.0
    t_prev = t_from
    p_prev = _map_power(wm, i, s, t_from, c)
    n = c.mmap_nt
    for m in range(n + 1):
        if m < n:
            j = m if step > 0 else n - 1 - m
            tj = _mt(c, j)
            if (tj - t_prev) * step <= 0.0 or (tj - t_to) * step >= 0.0:
                continue
            p_j = wm * tj + _map_node_loss(i, s, j, c)
        else:
            tj = t_to
            p_j = _map_power(wm, i, s, t_to, c)
        if (p_prev - pe) * (p_j - pe) <= 0.0 and p_j != p_prev:
            return t_prev + (pe - p_prev) / (p_j - p_prev) * (tj - t_prev)
        if p_j == pe:
            return tj
        t_prev, p_prev = tj, p_j
    return math.nan


@njit(**JIT)
def _map_torque_at_power(wm, pe, t_lo, t_hi, c):
    """The braking torque at electrical power ``pe`` inside the interval of :func:`_dc_power_interval_map`: the
    least regenerative one (searched from zero torque down to the most-regeneration torque ``t_lo``, then on
    to ``t_hi`` where the largest power lies beyond it), as the d-q model takes the current nearest zero."""
    _, _, i, s = motor_map_envelope(wm, c)
    if i < 0:
        return math.nan
    tm = _map_torque_between(wm, i, s, pe, 0.0, t_lo, c)
    if tm != tm and t_hi < t_lo:
        tm = _map_torque_between(wm, i, s, pe, t_lo, t_hi, c)
    if tm != tm:                    # rounding at an end: the nearer end's torque
        tm = t_lo if abs(pe - _map_power(wm, i, s, t_lo, c)) <= abs(pe - _map_power(wm, i, s, t_hi, c)) else t_hi
    return tm
