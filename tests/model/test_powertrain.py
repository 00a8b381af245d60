"""Each powertrain block against hand-computed values, the Numba kernels against their NumPy twins,
and energy conservation of the composed chain."""
import math

import numpy as np
import pytest
from hypothesis import example, given, settings, strategies as st

from dp_hev.model import powertrain as pt
from dp_hev.model import powertrain_reference as ref


def test_battery_quadratic(c_ft):
    # ib = (Voc - sqrt(Voc^2 - 4 Rb Pbl)) / (2 Rb), by hand for 10 kW
    assert pt.battery_current(10e3, 0.65, c_ft) == pytest.approx(34.13172950524798, rel=1e-12)
    assert pt.battery_low_side_power(34.13172950524798, 0.65, c_ft) == pytest.approx(10e3, rel=1e-12)
    assert pt.battery_current(-5e3, 0.65, c_ft) < 0
    assert math.isnan(pt.battery_current(300 ** 2 / (4 * 0.2056) * 1.01, 0.65, c_ft))


def test_dcdc_and_inverter_both_directions(c_ft):
    assert pt.dcdc_link_power(1000.0, c_ft) == pytest.approx(960.0)
    assert pt.dcdc_link_power(-1000.0, c_ft) == pytest.approx(-1000.0 / 0.96)
    assert pt.dcdc_low_side_power(960.0, c_ft) == pytest.approx(1000.0)
    assert pt.inverter_dc_power(960.0, c_ft) == pytest.approx(1000.0)
    assert pt.inverter_dc_power(-1000.0, c_ft) == pytest.approx(-960.0)
    assert pt.inverter_ac_power(1000.0, c_ft) == pytest.approx(960.0)
    assert pt.transmission_motor_power(970.0, c_ft) == pytest.approx(1000.0)
    assert pt.transmission_motor_power(-1000.0, c_ft) == pytest.approx(-970.0)
    assert pt.transmission_wheel_power(-970.0, c_ft) == pytest.approx(-1000.0)


def test_motor_efficiency_at_chosen_points(c_hand):
    c_ft = c_hand
    # wm = 200 rad/s: Tdm = -8e-5*200^2 + 0.022*200 - 2.86 = -1.66 N m
    assert pt.dissipation_torque(200.0, c_ft) == pytest.approx(-1.66)
    pe, iq = pt.motor_electric_power(200.0, 100.0, c_ft)
    assert iq == pytest.approx(101.66 / 1.2)
    assert pe == pytest.approx(20870.268520833335)
    assert 200 * 100 / pe == pytest.approx(0.9583010386299243)
    pe, iq = pt.motor_electric_power(200.0, -100.0, c_ft)      # generating
    assert pe / (200 * -100) == pytest.approx(0.958215740625)
    assert pt.motor_current_from_electric_power(200.0, 20870.268520833335, c_ft) == pytest.approx(101.66 / 1.2)


def test_motor_limit_boundaries(c_hand):
    c_ft = c_hand
    lo, hi, code = pt.motor_current_window(100.0, c_ft)
    assert code == 0 and lo == -200 and hi == 200          # current-limited at low speed
    w0 = 404.14518843273805 / (4 * 0.2)                     # back-EMF = Vdc/sqrt(3)
    _, hi, code = pt.motor_current_window(w0 * 0.999, c_ft)
    assert code == 0 and 0 < hi < 200
    _, hi, _ = pt.motor_current_window(w0 * 1.001, c_ft)
    assert hi < 0                                           # no motoring above the no-load speed (id = 0)
    # peak torque at 100 rad/s: 1.2 * 200 + Tdm(100)
    tmax = 1.2 * 200 + (-8e-5 * 100 ** 2 + 2.2e-2 * 100 - 2.86)
    ww = 100.0 / 5.44
    fw_ok = tmax * 0.999 * 5.44 * 0.97 / 0.30
    assert pt.backward_chain(ww, fw_ok, 5.44, 0.0, 0.65, c_ft)[3]
    assert not pt.backward_chain(ww, tmax * 1.001 * 5.44 * 0.97 / 0.30, 5.44, 0.0, 0.65, c_ft)[3]


def test_battery_current_limits_in_chain(c_hand):
    c_ft = c_hand
    # 33 kW at the wheels (~37 kW DC link): the battery may give 20 kW (73 A) but not 30 kW (113 A > 80 A)
    ww, ratio = 150 / 5.44, 5.44
    assert pt.backward_chain(ww, 4000.0, ratio, 20e3, 0.65, c_ft)[3]
    assert not pt.backward_chain(ww, 4000.0, ratio, 30e3, 0.65, c_ft)[3]
    # ... and it may not discharge more than the demand (nowhere to put it)
    assert not pt.backward_chain(ww, 500.0, ratio, 10e3, 0.65, c_ft)[3]


def _random_inputs(n, seed=1):
    rng = np.random.default_rng(seed)
    ww = rng.uniform(5, 90, n)
    fw = rng.uniform(-6000, 6000, n)
    ratio = rng.uniform(2.13, 12.7, n)
    pb = rng.uniform(-15e3, 25e3, n)
    return ww, fw, ratio, pb


def test_kernels_match_numpy_twins(c_cvt):
    c = c_cvt
    ww, fw, ratio, pb = _random_inputs(4000)
    wm = ww * ratio
    tm = fw * c.wheel_radius_m / ratio
    scal = np.vectorize
    np.testing.assert_allclose(scal(lambda w: pt.dissipation_torque(w, c))(wm), ref.dissipation_torque(wm, c))
    a = np.array([pt.motor_current_window(w, c) for w in wm])
    b = np.array(ref.motor_current_window(wm, c)).T
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-9)
    a = np.array([pt.motor_electric_power(w, t, c) for w, t in zip(wm, tm)])
    np.testing.assert_allclose(a, np.array(ref.motor_electric_power(wm, tm, c)).T, rtol=1e-12)
    for f in ("inverter_dc_power", "inverter_ac_power", "transmission_motor_power", "transmission_wheel_power",
              "dcdc_link_power", "dcdc_low_side_power", "fuel_rate"):
        np.testing.assert_allclose(scal(lambda v: getattr(pt, f)(v, c))(pb), getattr(ref, f)(pb, c), rtol=1e-12, atol=1e-9)
    for f in ("battery_low_side_power", "battery_current"):
        x = pb if f != "battery_low_side_power" else pb / 300
        np.testing.assert_allclose(scal(lambda v: getattr(pt, f)(v, 0.65, c))(x), getattr(ref, f)(x, 0.65, c),
                                   rtol=1e-12, atol=1e-9)
    pe = pb
    np.testing.assert_allclose(scal(lambda w, p: pt.motor_current_from_electric_power(w, p, c))(wm, pe),
                               ref.motor_current_from_electric_power(wm, pe, c), rtol=1e-9)
    a = np.array([pt.dc_power_interval(w, f * w / r * c.wheel_radius_m, c) for w, f, r in zip(wm, fw, ratio)])
    b = np.array(ref.dc_power_interval(wm, fw * wm / ratio * c.wheel_radius_m, c)).T
    np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-9)
    a = np.array([pt.backward_chain(*x, 0.65, c) for x in zip(ww, fw, ratio, pb)], dtype=float)
    b = np.array(ref.backward_chain(ww, fw, ratio, pb, 0.65, c), dtype=float).T
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9)
    assert 0.2 < a[:, 3].mean() < 0.95                      # both feasible and infeasible points were tested


def test_stage_wheel_demand_is_exact_energy(c_ft):
    v0, v1, ds = 5.0, 12.0, 10.0
    pw, dt, a = pt.stage_wheel_demand(v0, v1, ds, 0.0, c_ft)
    assert dt == pytest.approx(2 * ds / (v0 + v1))
    # integral of F ds with v^2 linear in s
    s = np.linspace(0, ds, 20001)
    v2 = v0 ** 2 + 2 * a * s
    energy = np.trapezoid(1500 * a + 70 + 0.47 * v2, s)
    assert pw * dt == pytest.approx(energy, rel=1e-9)


@settings(max_examples=300, deadline=None)
@given(ww=st.floats(5, 90), fw=st.floats(-6000, 6000), ratio=st.floats(2.13, 12.7), pb=st.floats(-15e3, 25e3))
@example(ww=5.0, fw=-4344.0, ratio=5.0, pb=-4916.931845284782)   # regeneration at the minimum of Pe(iq)
def test_chain_conserves_energy(c_cvt, ww, fw, ratio, pb):
    """input (generator + battery terminal power) = output (wheel demand) + losses, each loss >= 0."""
    c = c_cvt
    pg, _, ph, ok = pt.backward_chain(ww, fw, ratio, pb, 0.65, c)
    if not ok:
        return
    pbl = pt.dcdc_low_side_power(pb, c)
    pr = pg * c.eta_r
    pdc = pr + pb
    pe = pt.inverter_ac_power(pdc, c)
    wm = ww * ratio
    lo, hi, iq_lo, iq_hi, _ = pt.dc_power_interval(wm, fw * ww * c.wheel_radius_m, c)
    iq = pt.operating_current(wm, pdc, lo, hi, iq_lo, iq_hi, pr > 0.0, c)
    # its electrical power must be the inverter's output (whichever way the current was found)
    assert pt.motor_electric_power(wm, 1.2 * iq + pt.dissipation_torque(wm, c), c)[0] == pytest.approx(pe, rel=1e-6, abs=1e-3)
    pm = wm * (1.2 * iq + pt.dissipation_torque(wm, c))
    ptr = pt.transmission_wheel_power(pm, c)
    losses = [pg - pr, pbl - pb, pdc - pe, pe - pm, pm - ptr, -ph]
    assert min(losses) >= -1e-6 * (1 + abs(pg) + abs(pb))
    pw = fw * ww * c.wheel_radius_m
    assert pg + pbl == pytest.approx(pw + sum(losses), rel=1e-9, abs=1e-6)
    assert ph <= 0.0
