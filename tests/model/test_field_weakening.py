"""Field weakening (docs/model.md §6, the series-hev-epower set): the d-axis current kernel against its NumPy
twin, against a brute-force search over id, the current circle and voltage ellipse, and continuity with
the paper's id = 0 model wherever that one is feasible."""
import numpy as np
import pytest

from dp_hev import load_parameters
from dp_hev.errors import InputError
from dp_hev.model import powertrain as pt
from dp_hev.model import powertrain_reference as ref


@pytest.fixture(scope="module")
def c_fw():
    return load_parameters("series-hev-epower").kernel_constants("ft")


@pytest.fixture(scope="module")
def c_id0():
    return load_parameters("series-hev").kernel_constants("ft")


def _points(n, seed=3):
    rng = np.random.default_rng(seed)
    return rng.uniform(5.0, 1100.0, n), rng.uniform(-200.0, 200.0, n), rng.uniform(-70e3, 70e3, n)


def _voltage(c, wm, iq, i_d):
    vd = c.rm_ohm * i_d - c.pole_pairs * wm * c.lq_H * iq
    vq = c.rm_ohm * iq + c.pole_pairs * wm * (c.ld_H * i_d + c.flux_Wb)
    return np.hypot(vd, vq)


def test_d_current_kernel_matches_twin(c_fw):
    wm, iq, _ = _points(3000)
    a = np.array([pt.motor_d_current(w, q, c_fw) for w, q in zip(wm, iq)], dtype=float)
    i_d, ok = ref.motor_d_current(wm, iq, c_fw)
    np.testing.assert_array_equal(a[:, 1].astype(bool), ok)
    np.testing.assert_allclose(a[ok, 0], i_d[ok], rtol=1e-9, atol=1e-9)
    assert 0.2 < ok.mean() < 0.9 and (a[ok, 0] < 0).sum() > 300       # both regimes and real weakening


def test_d_current_is_the_least_loss_feasible_one(c_fw):
    """Brute force: of 40001 d-currents in [-imax, 0], none feasible is nearer zero than the kernel's
    (with Ld = Lq the torque does not depend on id, so the copper loss is least there)."""
    wm, iq, _ = _points(300, seed=5)
    grid = np.linspace(-c_fw.imax_A, 0.0, 40001)
    step = grid[1] - grid[0]
    for w, q in zip(wm, iq):
        i_d, ok = pt.motor_d_current(w, q, c_fw)
        feas = (_voltage(c_fw, w, q, grid) <= c_fw.v_phase_max_V) & (grid ** 2 + q ** 2 <= c_fw.imax_A ** 2)
        assert ok == feas.any() or abs(np.abs(grid[feas]).min(initial=np.inf) - abs(i_d)) < 2 * step
        if ok:
            assert _voltage(c_fw, w, q, i_d) <= c_fw.v_phase_max_V * (1 + 1e-9)
            assert i_d ** 2 + q ** 2 <= c_fw.imax_A ** 2 * (1 + 1e-9)
            assert abs(i_d) <= np.abs(grid[feas]).min() + 1e-9


def test_window_and_interval_match_twin(c_fw):
    wm, _, pw = _points(2000, seed=7)
    a = np.array([pt.motor_current_window(w, c_fw) for w in wm])
    b = np.array(ref.motor_current_window(wm, c_fw)).T
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-7)
    a = np.array([pt.dc_power_interval(w, p, c_fw) for w, p in zip(wm, pw)])
    b = np.array(ref.dc_power_interval(wm, pw, c_fw)).T
    np.testing.assert_array_equal(a[:, 4], b[:, 4])
    ok = a[:, 4] == 0
    # powers to 1 mW: the braking minimum sits where Pe(iq) is flat, found by golden section in both
    np.testing.assert_allclose(a[ok, :2], b[ok, :2], rtol=1e-9, atol=1e-3)
    np.testing.assert_allclose(a[ok, 2:4], b[ok, 2:4], rtol=1e-6, atol=1e-5)
    assert 0.3 < ok.mean() < 0.95


def test_chain_matches_twin_with_field_weakening(c_fw):
    rng = np.random.default_rng(11)
    n = 2000
    ww, fw = rng.uniform(1, 110, n), rng.uniform(-6e3, 6e3, n)
    ratio, pb = rng.uniform(2.1, 12.7, n), rng.uniform(-15e3, 25e3, n)
    a = np.array([pt.backward_chain(*x, 0.65, c_fw) for x in zip(ww, fw, ratio, pb)], dtype=float)
    b = np.array(ref.backward_chain(ww, fw, ratio, pb, 0.65, c_fw), dtype=float).T
    np.testing.assert_allclose(a, b, rtol=1e-7, atol=1e-3)
    assert 0.1 < a[:, 3].mean() < 0.95


def test_id0_model_is_the_special_case(c_fw, c_id0):
    """Wherever id = 0 meets the limits, field weakening changes nothing: same d-current (0), same power,
    same DC-link interval (unless regeneration was limited by the id = 0 window, which weakening widens)."""
    wm, iq, pw = _points(4000, seed=13)
    for w, q in zip(wm, iq):
        if pt.motor_d_current(w, q, c_id0)[1]:
            assert pt.motor_d_current(w, q, c_fw) == (0.0, True)
            assert pt.motor_power_of_current(w, q, c_fw) == pt.motor_power_of_current(w, q, c_id0)
    n_same = 0
    for w, p in zip(wm, pw):
        r0 = pt.dc_power_interval(w, p, c_id0)
        if r0[4] != 0:
            continue
        r1 = pt.dc_power_interval(w, p, c_fw)
        assert r1[4] == 0                                   # field weakening only adds feasible points
        assert r1[0] <= r0[0] + 1e-6                        # and never needs more DC-link power
        lo0, hi0, _ = pt.motor_current_window(w, c_id0)
        req = (pt.transmission_motor_power(p, c_id0) / w - pt.dissipation_torque(w, c_id0)) / (1.5 * 4 * 0.2)
        if req >= lo0 and hi0 >= 0:                         # not limited by the id = 0 window
            np.testing.assert_allclose(r1[:4], r0[:4], rtol=1e-12, atol=1e-9)
            n_same += 1
    assert n_same > 500


def test_field_weakening_extends_the_speed_range(c_fw, c_id0):
    w0 = c_id0.v_phase_max_V / (c_id0.pole_pairs * c_id0.flux_Wb)      # no-load speed with id = 0
    assert pt.motor_current_window(1.3 * w0, c_id0)[2] != 0
    lo, hi, code = pt.motor_current_window(1.3 * w0, c_fw)
    assert code == 0 and hi > 50 and lo < -50


def test_field_weakening_needs_equal_inductances():
    p = load_parameters("series-hev-epower")
    with pytest.raises(InputError, match="inductance_d_H"):
        p.replace(**{"motor.inductance_d_H": 0.3e-3})
