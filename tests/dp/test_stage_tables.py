import numpy as np
import pytest

from dp_hev.dp import stage_tables as st
from dp_hev.dp import stage_tables_reference as ref

SPEEDS = 1.0 + 0.5 * np.arange(40)


def ends(curv):
    """A stage's curvature points: the same curvature at both ends (the largest-curvature layout)."""
    return np.full(2, float(curv))


@pytest.mark.parametrize("curv,vlim,grade", [(0.0, 22.3, 0.0), (0.02, 15.0, 0.03), (0.08, 22.3, -0.05)])
def test_fixed_matches_twin(c_ft, curv, vlim, grade):
    n = SPEEDS.size
    out = [np.empty((n, n), np.int8)] + [np.empty((n, n)) for _ in range(4)]
    st.stage_table_fixed(SPEEDS, SPEEDS, 10.0, ends(curv), vlim, grade, 5.44, c_ft, *out)
    exp = ref.transition_table(SPEEDS[:, None], SPEEDS[None, :], 10.0, curv, vlim, grade, 5.44, c_ft)
    np.testing.assert_array_equal(out[0], exp[0])
    for a, b in zip(out[1:], exp[1:]):
        np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-6, equal_nan=True)
    assert (out[0] == 0).sum() > 50 and (out[0] != 0).sum() > 50


def test_reason_codes(c_ft):
    assert st.transition(20.0, 21.0, 10.0, ends(0.0), 15.0, 0.0, 5.44, c_ft)[0] == st.SPEED_LIMIT
    assert st.transition(1.0, 12.0, 10.0, ends(0.0), 30.0, 0.0, 5.44, c_ft)[0] == st.ACCEL_DIAMOND     # a = 7.15 m/s^2
    assert st.transition(15.0, 15.0, 10.0, ends(0.05), 30.0, 0.0, 5.44, c_ft)[0] == st.ACCEL_DIAMOND  # 11 m/s^2 lateral
    assert st.transition(33.0, 33.0, 10.0, ends(0.0), 40.0, 0.0, 5.44, c_ft)[0] == st.MOTOR_VOLTAGE   # beyond ~110 km/h (rw 0.33 m)
    assert st.transition(10.0, 10.0, 10.0, ends(0.0), 40.0, 0.0, 5.44, c_ft)[0] == st.FEASIBLE


def test_free_is_best_ratio_of_the_search(c_cvt):
    n = SPEEDS.size
    ratios = np.linspace(2.13, 12.7, 107)
    out = [np.empty((n, n), np.int8)] + [np.empty((n, n)) for _ in range(5)]
    st.stage_table_free(SPEEDS, SPEEDS, 10.0, ends(0.0), 22.3, 0.0, ratios, c_cvt, *out)
    code, p_lo, p_hi, dt, ib = ref.transition_table(SPEEDS[:, None, None], SPEEDS[None, :, None], 10.0, 0.0, 22.3,
                                                    0.0, ratios[None, None, :], c_cvt)
    best = np.min(np.where(code == 0, p_lo, np.inf), axis=2)
    feasible = (code == 0).any(axis=2)
    np.testing.assert_array_equal(out[0] == 0, feasible)
    np.testing.assert_allclose(out[1][feasible], best[feasible], rtol=1e-10)
    k = np.nanargmin(np.where(code == 0, p_lo, np.inf), axis=2)
    np.testing.assert_allclose(out[5][feasible], ratios[k][feasible])


def test_state_matches_twin(c_cvt):
    speeds = 1.0 + 1.0 * np.arange(20)
    ratios = np.linspace(2.13, 12.7, 12)
    r, n = ratios.size, speeds.size
    shape = (r, n, n, r)
    out = [np.empty(shape, np.int8)] + [np.empty(shape) for _ in range(4)]
    half = 0.5 * (ratios[-1] - ratios[0]) / (ratios.size - 1)
    st.stage_table_state(speeds, speeds, 10.0, ends(0.01), 22.3, 0.0, ratios, ratios, half, c_cvt, *out)
    exp = ref.stage_table_state(speeds, 10.0, 0.01, 22.3, 0.0, ratios, c_cvt)
    np.testing.assert_array_equal(out[0], exp[0])
    for a, b in zip(out[1:], exp[1:]):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-6, equal_nan=True)
    assert (out[0] == st.RATIO_RATE).any() and (out[0] == 0).any()


def test_windowed_tables_are_slices_of_the_full_ones(c_ft, c_cvt):
    """A banded pass's table between two windows of the lattice is the full table's block (all modes)."""
    n = SPEEDS.size
    full = [np.empty((n, n), np.int8)] + [np.empty((n, n)) for _ in range(4)]
    st.stage_table_fixed(SPEEDS, SPEEDS, 20.0, ends(0.01), 22.3, 0.02, 5.44, c_ft, *full)
    i0, j0, w = 5, 9, 12
    win = [np.empty((w, w), np.int8)] + [np.empty((w, w)) for _ in range(4)]
    st.stage_table_fixed(SPEEDS[i0:i0 + w], SPEEDS[j0:j0 + w], 20.0, ends(0.01), 22.3, 0.02, 5.44, c_ft, *win)
    for a, b in zip(win, full):
        np.testing.assert_array_equal(a, b[i0:i0 + w, j0:j0 + w])
    speeds = 1.0 + 1.0 * np.arange(20)
    ratios = np.linspace(2.13, 12.7, 12)
    half = 0.5 * (ratios[-1] - ratios[0]) / (ratios.size - 1)
    r0, r1, rw, w = 3, 4, 5, 8
    shape = (rw, w, w, rw)
    out = [np.empty(shape, np.int8)] + [np.empty(shape) for _ in range(4)]
    st.stage_table_state(speeds[i0:i0 + w], speeds[j0 - 3:j0 - 3 + w], 20.0, ends(0.01), 22.3, 0.0, ratios[r0:r0 + rw],
                         ratios[r1:r1 + rw], half, c_cvt, *out)
    exp = ref.stage_table_state(speeds, 20.0, 0.01, 22.3, 0.0, ratios, c_cvt)
    block = (slice(r0, r0 + rw), slice(i0, i0 + w), slice(j0 - 3, j0 - 3 + w), slice(r1, r1 + rw))
    np.testing.assert_array_equal(out[0], exp[0][block])
    for a, b in zip(out[1:], exp[1:]):
        np.testing.assert_allclose(a, b[block], rtol=1e-9, atol=1e-6, equal_nan=True)
    assert (out[0] == 0).any()


def test_curvature_points_match_the_twin(c_ft):
    """The diamond checked at the stage's curvature points: the kernel and its twin agree on every transition."""
    n = SPEEDS.size
    pts = np.array([0.0, 0.004, 0.02, 0.05, 0.03, 0.01, 0.0, 0.0, 0.002])
    out = [np.empty((n, n), np.int8)] + [np.empty((n, n)) for _ in range(4)]
    st.stage_table_fixed(SPEEDS, SPEEDS, 20.0, pts, 22.3, 0.0, 5.44, c_ft, *out)
    exp = ref.transition_table(SPEEDS[:, None], SPEEDS[None, :], 20.0, pts, 22.3, 0.0, 5.44, c_ft)
    np.testing.assert_array_equal(out[0], exp[0])
    assert (out[0] == st.ACCEL_DIAMOND).sum() > 50 and (out[0] == 0).sum() > 50


def test_a_curve_inside_the_stage_binds_and_a_curve_at_one_end_does_not_bind_the_other(c_ft):
    """Straight at both ends, a 0.05 1/m curve in the middle: at 12 m/s the lateral acceleration there is 7.2
    m/s^2 (> ay_max 4), so the stage is infeasible although both ends are straight. A curve over the first fifth of a
    stage only limits that fifth: leaving it from 6 to 9 m/s is feasible, where the curve held at both ends (the
    stage's largest curvature) would ask for 81 x 0.05 = 4.05 m/s^2 of lateral acceleration at 9 m/s."""
    assert st.transition(12.0, 12.0, 20.0, np.array([0.0, 0.05, 0.0]), 30.0, 0.0, 5.44, c_ft)[0] == st.ACCEL_DIAMOND
    assert st.transition(12.0, 12.0, 20.0, ends(0.0), 30.0, 0.0, 5.44, c_ft)[0] == st.FEASIBLE
    curve_at_start = np.array([0.05, 0.05, 0.0, 0.0, 0.0, 0.0])
    assert st.transition(6.0, 9.0, 20.0, curve_at_start, 30.0, 0.0, 5.44, c_ft)[0] == st.FEASIBLE
    assert st.transition(6.0, 9.0, 20.0, ends(0.05), 30.0, 0.0, 5.44, c_ft)[0] == st.ACCEL_DIAMOND


@pytest.mark.parametrize("curv,vlim,grade", [(0.0, 22.3, 0.0), (0.03, 15.0, 0.04), (0.08, 22.3, -0.05)])
def test_kinematic_table_is_the_twins_kinematic_codes(c_ft, curv, vlim, grade):
    """The production kernel the closed loop's viable speeds use, against the twin's codes (a ratio-free subset)."""
    code = st.kinematic_table(SPEEDS, SPEEDS[:25], 10.0, np.array([curv, curv / 2, curv]), vlim, grade, c_ft)
    exp = ref.transition_table(SPEEDS[:, None], SPEEDS[None, :25], 10.0, np.array([curv, curv / 2, curv]), vlim,
                               grade, 5.44, c_ft)[0]
    kinematic = np.where((exp == st.SPEED_LIMIT) | (exp == st.ACCEL_DIAMOND), exp, st.FEASIBLE)
    np.testing.assert_array_equal(code, kinematic)
    assert (code == st.ACCEL_DIAMOND).any() and (code == st.FEASIBLE).any()
