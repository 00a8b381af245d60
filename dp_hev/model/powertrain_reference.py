"""Plain-NumPy twins of :mod:`dp_hev.model.powertrain` (the test oracle).

Same formulas, written independently as vectorised array code; every function broadcasts over its
array arguments. ``c`` is a :class:`~dp_hev.model.parameters.KernelConstants`.
"""

from __future__ import annotations

import numpy as np

from ..base.numba_config import POWER_TOL_W

__all__ = [
    "dissipation_torque", "motor_d_current", "motor_power_of_current", "motor_current_window", "motor_electric_power", "motor_current_from_electric_power",
    "inverter_dc_power", "inverter_ac_power", "transmission_motor_power", "transmission_wheel_power",
    "battery_voc_rb", "battery_low_side_power", "battery_current", "dcdc_link_power", "dcdc_low_side_power", "fuel_rate",
    "stage_wheel_demand", "dc_power_interval", "split_fuel", "battery_alone", "backward_chain",
    "motor_map_envelope", "motor_map_electric_power",
]


def dissipation_torque(wm, c):
    wm = np.asarray(wm, float)
    return c.tdm_c2 * wm ** 2 + c.tdm_c1 * wm + c.tdm_c0


def motor_d_current(wm, iq, c):
    """(id, ok): the d-axis current nearest zero that meets the voltage ellipse, and the current circle."""
    wm, iq = np.broadcast_arrays(np.asarray(wm, float), np.asarray(iq, float))
    x = c.pole_pairs * wm * c.lq_H * iq
    y = c.rm_ohm * iq + c.pole_pairs * wm * c.flux_Wb
    w = c.pole_pairs * wm * c.ld_H
    A = c.rm_ohm ** 2 + w ** 2
    B = 2 * (w * y - c.rm_ohm * x)
    C = x ** 2 + y ** 2 - c.v_phase_max_V ** 2
    disc = B ** 2 - 4 * A * C
    r2 = (-B + np.sqrt(np.maximum(disc, 0.0))) / (2 * A)
    no_fw = C <= 0
    i_d = np.where(no_fw, 0.0, np.where(disc >= 0, r2, np.nan))
    circle = np.where(no_fw, iq ** 2 <= c.imax_A ** 2 * (1 + 1e-12),
                      i_d ** 2 <= (c.imax_A ** 2 - iq ** 2) * (1 + 1e-12))
    with np.errstate(invalid="ignore"):
        ok = np.where(no_fw, circle, (c.field_weakening != 0) & (disc >= 0) & (r2 < 0) & circle
                      & (iq ** 2 <= c.imax_A ** 2))
    return np.where(no_fw | (c.field_weakening != 0), i_d, 0.0), ok


def motor_power_of_current(wm, iq, c):
    k = 1.5 * c.pole_pairs * c.flux_Wb
    i_d = motor_d_current(wm, iq, c)[0] if c.field_weakening != 0 else 0.0
    return np.asarray(wm, float) * k * iq + 1.5 * c.rm_ohm * (np.asarray(iq, float) ** 2 + i_d ** 2)


def _bisect_edge(wm, inside, outside, c):
    """Vectorised bisection between feasible ``inside`` and infeasible ``outside`` currents."""
    inside, outside = np.array(inside, float), np.array(outside, float)
    for _ in range(80):
        mid = 0.5 * (inside + outside)
        ok = motor_d_current(wm, mid, c)[1]
        inside = np.where(ok, mid, inside)
        outside = np.where(ok, outside, mid)
    return inside


def _feasible(wm, iq, c):
    return motor_d_current(wm, iq, c)[1]


def motor_current_window(wm, c):
    wm = np.asarray(wm, float)
    if c.field_weakening != 0:
        zero = _feasible(wm, np.zeros_like(wm), c)
        top, bottom = np.full_like(wm, c.imax_A), np.full_like(wm, -c.imax_A)
        hi = np.where(_feasible(wm, top, c), top, _bisect_edge(wm, np.zeros_like(wm), top, c))
        lo = np.where(_feasible(wm, bottom, c), bottom, _bisect_edge(wm, np.zeros_like(wm), bottom, c))
        return np.where(zero, lo, 0.0), np.where(zero, hi, 0.0), np.where(zero, 0, 4)
    e = c.pole_pairs * wm * c.flux_Wb
    x = c.pole_pairs * wm * c.lq_H
    a = c.rm_ohm ** 2 + x ** 2
    b = 2 * c.rm_ohm * e
    cc = e ** 2 - c.v_phase_max_V ** 2
    disc = b ** 2 - 4 * a * cc
    sq = np.sqrt(np.maximum(disc, 0.0))
    lo = np.maximum(-c.imax_A, (-b - sq) / (2 * a))
    hi = np.minimum(c.imax_A, (-b + sq) / (2 * a))
    code = np.where((disc < 0) | (lo > hi), 4, 0)
    return np.where(disc < 0, 0.0, lo), np.where(disc < 0, 0.0, hi), code


def motor_electric_power(wm, tm, c):
    k = 1.5 * c.pole_pairs * c.flux_Wb
    iq = (np.asarray(tm, float) - dissipation_torque(wm, c)) / k
    return motor_power_of_current(wm, iq, c), iq


def motor_current_from_electric_power(wm, pe, c):
    k = 1.5 * c.pole_pairs * c.flux_Wb
    a, b = 1.5 * c.rm_ohm, np.asarray(wm, float) * k
    disc = b ** 2 + 4 * a * np.asarray(pe, float)
    disc = np.where((disc < 0) & (disc >= -1e-9 * b ** 2), 0.0, disc)
    with np.errstate(invalid="ignore"):
        return np.where(disc < 0, np.nan, (-b + np.sqrt(np.where(disc < 0, 0, disc))) / (2 * a))


def inverter_dc_power(pe, c):
    pe = np.asarray(pe, float)
    return np.where(pe > 0, pe / c.eta_i, pe * c.eta_i)


def inverter_ac_power(pdc, c):
    pdc = np.asarray(pdc, float)
    return np.where(pdc > 0, pdc * c.eta_i, pdc / c.eta_i)


def transmission_motor_power(pt, c):
    pt = np.asarray(pt, float)
    return np.where(pt > 0, pt / c.eta_t, pt * c.eta_t)


def transmission_wheel_power(pm, c):
    pm = np.asarray(pm, float)
    return np.where(pm > 0, pm * c.eta_t, pm / c.eta_t)


def battery_voc_rb(ib, soc, c):
    """Voltage and the resistance acting on ``ib`` at ``soc`` (arrays): ``np.interp`` over the table's points."""
    ib, soc = np.broadcast_arrays(np.asarray(ib, float), np.asarray(soc, float))
    if c.battery_model == 0.0:
        return np.full(ib.shape, c.voc_V), np.full(ib.shape, c.rb_ohm)
    n, o = c.bat_n, c.bat_off
    s = c.tables[o:o + n]
    voc = np.interp(soc, s, c.tables[o + n:o + 2 * n])
    r = np.where(ib > 0, np.interp(soc, s, c.tables[o + 2 * n:o + 3 * n]), np.interp(soc, s, c.tables[o + 3 * n:o + 4 * n]))
    return voc, r


def battery_low_side_power(ib, soc, c):
    ib = np.asarray(ib, float)
    voc, rb = battery_voc_rb(ib, soc, c)
    return ib * voc - rb * ib ** 2


def battery_current(pbl, soc, c):
    pbl = np.asarray(pbl, float)
    voc, rb = battery_voc_rb(pbl, soc, c)
    disc = voc ** 2 - 4 * rb * pbl
    with np.errstate(invalid="ignore"):
        return np.where(disc < 0, np.nan, (voc - np.sqrt(np.where(disc < 0, 0, disc))) / (2 * rb))


def dcdc_link_power(pbl, c):
    pbl = np.asarray(pbl, float)
    return np.where(pbl > 0, c.eta_dc * pbl, pbl / c.eta_dc)


def dcdc_low_side_power(pb, c):
    pb = np.asarray(pb, float)
    return np.where(pb > 0, pb / c.eta_dc, pb * c.eta_dc)


def fuel_rate(pg, c):
    if c.fuel_model == 0.0:
        return c.idle_fuel_kg_per_s + np.asarray(pg, float) / c.fuel_J_per_kg_eff
    return np.interp(np.asarray(pg, float), c.fuel_pg_W, c.fuel_q_kg_per_s)


def stage_wheel_demand(v0, v1, ds, sin_grade, c):
    v0, v1 = np.asarray(v0, float), np.asarray(v1, float)
    accel = (v1 ** 2 - v0 ** 2) / (2 * ds)
    dt = ds / ((v0 + v1) / 2)
    energy = (c.mass_kg * (v1 ** 2 - v0 ** 2) / 2 + c.rolling_N * ds
              + c.drag_N_s2_per_m2 * ds * (v0 ** 2 + v1 ** 2) / 2 + c.mass_kg * c.gravity_m_per_s2 * sin_grade * ds)
    return energy / dt, dt, accel


def _golden_min(f, a, b, n=120):
    """Vectorised golden-section minimum of a convex ``f`` on ``[a, b]``."""
    g = (np.sqrt(5) - 1) / 2
    a, b = np.array(a, float), np.array(b, float)
    for _ in range(n):
        x1, x2 = b - g * (b - a), a + g * (b - a)
        left = f(x1) <= f(x2)
        a, b = np.where(left, a, x1), np.where(left, x2, b)
    return 0.5 * (a + b)


def _dc_power_interval_fw(wm, pw, c):
    k = 1.5 * c.pole_pairs * c.flux_Wb
    tdm = dissipation_torque(wm, c)
    iq_req = (transmission_motor_power(pw, c) / wm - tdm) / k
    pe = lambda i: motor_power_of_current(wm, i, c)  # noqa: E731
    braking = pw < transmission_wheel_power(wm * tdm, c)
    ok_req = _feasible(wm, iq_req, c)
    code_m = np.where(ok_req, 0, np.where(np.abs(iq_req) > c.imax_A, 3, 4))
    zero = np.zeros_like(wm)
    far = np.maximum(iq_req, -c.imax_A)
    a = np.where(ok_req, iq_req, np.where(_feasible(wm, far, c), far, _bisect_edge(wm, zero, far, c)))
    i_min = _golden_min(pe, a, zero)
    pa, pb_ = pe(a), pe(zero)
    code_b = np.where(_feasible(wm, zero, c), 0, 4)
    code = np.where(braking, code_b, code_m)
    p_m = inverter_dc_power(pe(iq_req), c)
    p_lo = np.where(braking, inverter_dc_power(pe(i_min), c), p_m)
    p_hi = np.where(braking, inverter_dc_power(np.maximum(pa, pb_), c), p_m)
    iql = np.where(braking, i_min, iq_req)
    iqh = np.where(braking, np.where(pa >= pb_, a, zero), iq_req)
    bad = code != 0
    return (np.where(bad, np.nan, p_lo), np.where(bad, np.nan, p_hi), np.where(bad, np.nan, iql),
            np.where(bad, np.nan, iqh), code)


def motor_map_envelope(wm, c):
    """(t_min, t_max) of the motor map at ``wm``, NaN outside its speeds (``np.interp`` of the envelope)."""
    from .parameters import unpack_motor_map
    w, _, _, tmin, tmax = unpack_motor_map(c)
    wm = np.asarray(wm, float)
    inside = (wm >= w[0]) & (wm <= w[-1])
    return (np.where(inside, np.interp(wm, w, tmin), np.nan), np.where(inside, np.interp(wm, w, tmax), np.nan))


def motor_map_electric_power(wm, tm, c):
    """``w T + L(w, T)`` with the loss bilinear (:func:`dp_hev.model.map_tables.bilinear`); NaN beyond the
    envelope or outside the map."""
    from .map_tables import bilinear
    wm, tm = np.broadcast_arrays(np.asarray(wm, float), np.asarray(tm, float))
    t_min, t_max = motor_map_envelope(wm, c)
    with np.errstate(invalid="ignore"):
        inside = (tm >= t_min) & (tm <= t_max)
    from .parameters import unpack_motor_map
    w, t, loss, _, _ = unpack_motor_map(c)
    pe = wm * tm + bilinear(w, t, loss, wm, tm)
    return np.where(inside, pe, np.nan)


def _dc_power_interval_map(wm, pw, c):
    """The motor map's interval: one point motoring; braking the least and largest ``Pe`` over torques
    ``[max(t_min, t_req), 0]``, taken over the interval's ends and every map torque inside it (``Pe`` is linear
    between them), all evaluated at once."""
    from .parameters import unpack_motor_map
    t_min, t_max = motor_map_envelope(wm, c)
    with np.errstate(invalid="ignore", divide="ignore"):
        t_req = transmission_motor_power(pw, c) / wm
        a = np.maximum(t_min, t_req)
        cand = np.concatenate([a[..., None], np.zeros(a.shape + (1,)),
                               np.clip(unpack_motor_map(c)[1], a[..., None], 0.0)], axis=-1)
        pe = motor_map_electric_power(wm[..., None], cand, c)
        lo_i = np.nanargmin(np.where(np.isnan(pe), np.inf, pe), axis=-1)
        hi_i = np.nanargmax(np.where(np.isnan(pe), -np.inf, pe), axis=-1)
        take = lambda x, i: np.take_along_axis(x, i[..., None], axis=-1)[..., 0]  # noqa: E731
        braking = t_req < 0
        p_m = motor_map_electric_power(wm, t_req, c)
        p_lo = np.where(braking, take(pe, lo_i), p_m)
        p_hi = np.where(braking, take(pe, hi_i), p_m)
        t_lo = np.where(braking, take(cand, lo_i), t_req)
        t_hi = np.where(braking, take(cand, hi_i), t_req)
        code = np.where(np.isnan(t_max), 8, np.where(~braking & (t_req > t_max), 7, 0))
    bad = code != 0
    return (np.where(bad, np.nan, inverter_dc_power(p_lo, c)), np.where(bad, np.nan, inverter_dc_power(p_hi, c)),
            np.where(bad, np.nan, t_lo), np.where(bad, np.nan, t_hi), code)


def dc_power_interval(wm, pw, c):
    wm, pw = np.broadcast_arrays(np.asarray(wm, float), np.asarray(pw, float))
    if c.motor_model != 0:
        return _dc_power_interval_map(wm, pw, c)
    if c.field_weakening != 0:
        with np.errstate(invalid="ignore"):
            return _dc_power_interval_fw(wm, pw, c)
    k = 1.5 * c.pole_pairs * c.flux_Wb
    tdm = dissipation_torque(wm, c)
    ilo, ihi, vcode = motor_current_window(wm, c)
    iq_req = (transmission_motor_power(pw, c) / wm - tdm) / k
    pe = lambda i: wm * k * i + 1.5 * c.rm_ohm * i ** 2  # noqa: E731
    braking = pw < transmission_wheel_power(wm * tdm, c)
    # motoring / light deceleration: one point
    code_m = np.where(iq_req > ihi, np.where(iq_req > c.imax_A, 3, 4), np.where(iq_req < ilo, 4, 0))
    p_m = inverter_dc_power(pe(iq_req), c)
    # braking: interval
    a = np.maximum(ilo, iq_req)
    b = np.minimum(ihi, 0.0)
    i_min = np.clip(-wm * k / (3 * c.rm_ohm), a, b)
    pa, pb_ = pe(a), pe(b)
    i_hi = np.where(pa >= pb_, a, b)
    code_b = np.where(a > b, 4, 0)
    code = np.where(vcode != 0, vcode, np.where(braking, code_b, code_m))
    p_lo = np.where(braking, inverter_dc_power(pe(i_min), c), p_m)
    p_hi = np.where(braking, inverter_dc_power(np.maximum(pa, pb_), c), p_m)
    iql = np.where(braking, i_min, iq_req)
    iqh = np.where(braking, i_hi, iq_req)
    bad = code != 0
    return (np.where(bad, np.nan, p_lo), np.where(bad, np.nan, p_hi), np.where(bad, np.nan, iql),
            np.where(bad, np.nan, iqh), code)


def _current_for_power(wm, pe, a, b, c):
    """Vectorised bisection for ``Pe(iq) = pe`` between ``a`` (the minimum of ``Pe``) and ``b``."""
    a, b = np.array(a, float), np.array(b, float)
    with np.errstate(invalid="ignore"):
        for _ in range(100):
            mid = 0.5 * (a + b)
            below = motor_power_of_current(wm, mid, c) < pe     # Pe rises from a towards b
            a, b = np.where(below, mid, a), np.where(below, b, mid)
    return 0.5 * (a + b)


def split_fuel(ib, soc, p_lo, p_hi, dt, c):
    ib, soc, p_lo, p_hi, dt = np.broadcast_arrays(*(np.asarray(x, float) for x in (ib, soc, p_lo, p_hi, dt)))
    pb = dcdc_link_power(battery_low_side_power(ib, soc, c), c)
    pg = np.maximum(p_lo - pb, 0.0) / c.eta_r
    ok = (ib >= c.ib_min_A) & (ib <= c.ib_max_A) & (pb <= p_hi + POWER_TOL_W) & (pg <= c.pg_max_W)
    return np.where(ok, dt * fuel_rate(pg, c), np.inf), np.where(ok, pg, np.nan), ok


def battery_alone(ib, soc, p_lo, p_hi, c):
    """Whether battery current ``ib`` alone meets a DC-link interval ``[p_lo, p_hi]`` (the engine stopped:
    no generation), within the C-rate limits."""
    ib, soc, p_lo, p_hi = np.broadcast_arrays(*(np.asarray(x, float) for x in (ib, soc, p_lo, p_hi)))
    pb = dcdc_link_power(battery_low_side_power(ib, soc, c), c)
    return (ib >= c.ib_min_A) & (ib <= c.ib_max_A) & (pb <= p_hi + POWER_TOL_W) & (p_lo - pb <= POWER_TOL_W)


def _map_torque_brute(wm, pe, t_lo, t_hi, c, n=20001):
    """The braking torque of a motor map at electrical power ``pe``: of ``n`` torques from 0 down to the interval's
    far end, the first at which ``Pe`` crosses ``pe`` (the least regenerative), by brute force."""
    wm, pe, t_lo, t_hi = np.broadcast_arrays(*(np.asarray(x, float) for x in (wm, pe, t_lo, t_hi)))
    far = np.fmin(t_lo, t_hi)
    out = np.full(wm.shape, np.nan)
    for idx in np.ndindex(wm.shape):
        if not np.isfinite(far[idx]) or not np.isfinite(pe[idx]):
            continue
        t = np.linspace(0.0, min(far[idx], 0.0), n)
        p = motor_map_electric_power(np.full(n, wm[idx]), t, c)
        cross = np.flatnonzero((p[:-1] - pe[idx]) * (p[1:] - pe[idx]) <= 0)
        if cross.size:
            k = cross[0]
            out[idx] = t[k] + (pe[idx] - p[k]) / (p[k + 1] - p[k]) * (t[k + 1] - t[k]) if p[k + 1] != p[k] else t[k]
    return out


def backward_chain(ww, fw, ratio, pb, soc, c):
    ww, fw, ratio, pb, soc = np.broadcast_arrays(*(np.asarray(x, float) for x in (ww, fw, ratio, pb, soc)))
    wm = ratio * ww
    pw = fw * ww * c.wheel_radius_m
    ib = battery_current(dcdc_low_side_power(pb, c), soc, c)
    p_lo, p_hi, iq_lo, iq_hi, code = dc_power_interval(wm, pw, c)
    pr = np.maximum(p_lo - pb, 0.0)
    pg = pr / c.eta_r
    with np.errstate(invalid="ignore"):
        ok = (code == 0) & (pb <= p_hi + POWER_TOL_W) & (pg <= c.pg_max_W) & (ib >= c.ib_min_A) & (ib <= c.ib_max_A)
    pdc = pr + pb
    if c.motor_model != 0:
        at_lo = (pr > 0) | (np.abs(pdc - p_lo) <= 1e-12 * np.abs(p_lo))
        at_hi = np.abs(pdc - p_hi) <= 1e-12 * np.abs(p_hi) + POWER_TOL_W
        tm = np.where(at_lo, iq_lo, np.where(at_hi, iq_hi, _map_torque_brute(wm, inverter_ac_power(pdc, c), iq_lo,
                                                                            iq_hi, c)))
        ph = np.minimum(0.0, pw - transmission_wheel_power(wm * tm, c))
        nan = np.nan
        return np.where(ok, pg, nan), np.where(ok, fuel_rate(pg, c), nan), np.where(ok, ph, nan), ok
    inner = motor_current_from_electric_power(wm, inverter_ac_power(pdc, c), c)
    if c.field_weakening != 0:
        pe = inverter_ac_power(pdc, c)
        far = np.where(pe <= motor_power_of_current(wm, np.zeros_like(wm), c), 0.0, iq_hi)
        inner = _current_for_power(wm, pe, iq_lo, far, c)
    iq = np.where((pr > 0) | (np.abs(pdc - p_lo) <= 1e-12 * np.abs(p_lo)), iq_lo,
                  np.where(np.abs(pdc - p_hi) <= 1e-12 * np.abs(p_hi) + POWER_TOL_W, iq_hi, inner))
    tm = 1.5 * c.pole_pairs * c.flux_Wb * iq + dissipation_torque(wm, c)
    ph = np.minimum(0.0, pw - transmission_wheel_power(wm * tm, c))
    nan = np.nan
    return np.where(ok, pg, nan), np.where(ok, fuel_rate(pg, c), nan), np.where(ok, ph, nan), ok
