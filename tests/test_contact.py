"""The palm contact model: the wrench maps invert each other, margins, and circle fits (hypothesis)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.integrate import trapezoid

from bimanual.contact import (
    friction_margin,
    internal_palm_components,
    palm_components,
    wrench_from_palm,
)
from bimanual.path_metrics import (
    deviation_from_chord,
    fit_circle,
    max_perpendicular_deviation,
    minimum_jerk_normalized_velocity,
    signed_radius_of_curvature,
)

force = st.floats(-50, 50, allow_nan=False)
angle = st.floats(-math.pi, math.pi, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(force, force, st.floats(-2, 2), force, force, st.floats(-2, 2), angle, st.floats(0.05, 0.6))
def test_palm_components_invert_the_wrench_map(fn_l, ft_l, mz_l, fn_r, ft_r, mz_r, phi, width):
    left = wrench_from_palm(fn_l, ft_l, mz_l, phi, width, "left")
    right = wrench_from_palm(fn_r, ft_r, mz_r, phi, width, "right")
    palm = np.array(palm_components(left, right, phi, width, 4.0, 4.5)).ravel()
    expected = [fn_l, ft_l, 4.0, mz_l, fn_r, ft_r, 4.5, mz_r, fn_l + fn_r]
    assert np.allclose(palm, expected, atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(st.floats(0, 40), st.floats(-5, 5), st.floats(-1, 1), angle, st.floats(0.05, 0.6))
def test_internal_forces_have_no_net_wrench(fint, shear, twist, phi, width):
    (fn_l, ft_l, mz_l), (fn_r, ft_r, mz_r) = internal_palm_components(fint, shear, twist, width)
    net = wrench_from_palm(fn_l, ft_l, mz_l, phi, width, "left") + wrench_from_palm(
        fn_r, ft_r, mz_r, phi, width, "right"
    )
    assert np.allclose(net, 0.0, atol=1e-9)
    assert math.isclose(fn_l + fn_r, fint, abs_tol=1e-12)
    assert math.isclose(ft_l - ft_r, shear, abs_tol=1e-12)
    assert math.isclose(mz_l - mz_r, twist, abs_tol=1e-12)


def test_friction_margin_is_zero_on_the_cone():
    assert friction_margin(5.0, 3.0, 4.0, 1.0) == 0.0
    assert friction_margin(5.0, 0.0, 4.0, 1.0) == 1.0


@settings(max_examples=100, deadline=None)
@given(st.floats(0.1, 3.0), st.floats(0.1, 1.5), angle, st.booleans())
def test_exact_arcs_give_their_signed_radius(radius, sweep, start, counter_clockwise):
    turn = sweep if counter_clockwise else -sweep
    angles = start + np.linspace(0.0, turn, 80)
    points = np.column_stack([0.3 + radius * np.cos(angles), -0.2 + radius * np.sin(angles)])
    measured = signed_radius_of_curvature(points)
    assert math.isclose(measured, math.copysign(radius, turn), rel_tol=1e-6)
    sagitta = radius * (1 - math.cos(sweep / 2))
    assert math.isclose(max_perpendicular_deviation(points), sagitta, rel_tol=1e-3)


@settings(max_examples=60, deadline=None)
@given(
    st.floats(0.1, 30.0),
    st.floats(0.02, 3.0),
    st.integers(10, 200),
    st.sampled_from([1e-5, 1e-3]),
    st.integers(0, 2**31),
)
# found by hypothesis: the sum of squares flat to its rounding, the gradient still 1.4e-9
@example(radius=1.0, sweep=0.3125, n=179, noise=1e-3, seed=0)
def test_the_circle_fit_is_the_geometric_least_squares_minimum(radius, sweep, n, noise, seed):
    """Noisy arcs: the fit against SciPy's Levenberg-Marquardt run to convergence from another
    start (analytic Jacobian, tolerances 1e-15), and the minimum's first-order condition
    ``J^T r = 0``."""
    from scipy.optimize import least_squares

    rng = np.random.default_rng(seed)
    angles = rng.uniform(0, 2 * math.pi) + np.linspace(0.0, sweep, n)
    points = radius * np.column_stack([np.cos(angles), np.sin(angles)])
    points += rng.normal(0.0, noise * radius * sweep, points.shape)
    centre, fitted = fit_circle(points)

    def residual(p):
        return np.hypot(*(points - p[:2]).T) - p[2]

    def jacobian(p):
        offsets = points - p[:2]
        distance = np.hypot(*offsets.T)[:, None]
        return np.hstack([-offsets / distance, -np.ones_like(distance)])

    start = np.r_[centre * 1.001 + 0.001 * radius, 1.001 * fitted]
    reference = least_squares(
        residual, start, jac=jacobian, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15
    )
    # the sum of squares is as low; the radius as close as the arc determines it (an arc of a
    # few hundredths of a radian leaves it flat to rounding over a few 1e-7 of it)
    assert np.sum(residual(np.r_[centre, fitted]) ** 2) <= np.sum(reference.fun**2) * (1 + 1e-9)
    if sweep >= 0.1:
        assert fitted == pytest.approx(abs(reference.x[2]), rel=1e-7)
    gradient = jacobian(np.r_[centre, fitted]).T @ residual(np.r_[centre, fitted])
    assert np.abs(gradient).max() <= 1e-9 * max(1.0, radius)


def test_deviation_from_the_chord_of_a_half_circle():
    # A counter-clockwise half circle of radius 0.1 m from (0.1, 0) to (-0.1, 0) about the origin:
    # travel is along -x, its left is -y, and the path bulges to +y, the right of travel.
    angles = np.linspace(0.0, np.pi, 181)
    points = np.column_stack([0.1 * np.cos(angles), 0.1 * np.sin(angles)])
    along, left = deviation_from_chord(points)
    assert along[0] == 0.0 and along[-1] == pytest.approx(1.0)
    assert along[90] == pytest.approx(0.5) and left[90] == pytest.approx(-0.1)
    # at angle theta: x = 0.1 cos(theta), so along = (0.1 - x) / 0.2, and |left| = 0.1 sin(theta)
    assert np.allclose(along, (1 - np.cos(angles)) / 2)
    assert np.allclose(left, -0.1 * np.sin(angles))
    assert signed_radius_of_curvature(points) == pytest.approx(0.1)


def test_a_straight_line_has_no_radius():
    points = np.column_stack([np.linspace(0, 0.2, 50), np.linspace(0.5, 0.3, 50)])
    assert signed_radius_of_curvature(points) is None


def test_minimum_jerk_reference_over_the_whole_movement_peaks_at_1_875():
    tau = np.linspace(0.0, 1.0, 2001)
    whole = minimum_jerk_normalized_velocity(tau)
    assert whole.max() == pytest.approx(1.875) and whole[0] == 0.0


@pytest.mark.parametrize("threshold", [0.05, 0.2])
def test_minimum_jerk_reference_cut_at_a_threshold_is_normalised_like_a_trial(threshold):
    # Oracle: sample the closed-form minimum jerk finely, cut it where its speed crosses
    # threshold * peak, and normalise time and amplitude over the cut (paper eq. 1-5).
    s = np.linspace(0.0, 1.0, 400_001)
    speed = 30 * s**2 * (1 - s) ** 2
    inside = speed >= threshold * 1.875
    s_cut, v_cut = s[inside], speed[inside]
    position = 10 * s_cut**3 - 15 * s_cut**4 + 6 * s_cut**5
    expected = v_cut * (s_cut[-1] - s_cut[0]) / (position[-1] - position[0])
    tau = (s_cut - s_cut[0]) / (s_cut[-1] - s_cut[0])
    assert np.allclose(minimum_jerk_normalized_velocity(tau, threshold), expected, atol=1e-4)
    reference = minimum_jerk_normalized_velocity(np.linspace(0, 1, 1001), threshold)
    assert reference[0] / reference[500] == pytest.approx(threshold)  # crosses at the cut
    assert trapezoid(reference, dx=1e-3) == pytest.approx(1.0, abs=1e-6)  # unit amplitude


# -- the palm sign convention against values derived by hand, phi = 30 deg, w = 0.30 m ----------
# e_x = (cos 30, sin 30) = (0.8660254, 0.5), e_y = (-0.5, 0.8660254). The left palm touches at
# P - 0.15 e_x pushing along +e_x, the right one at P + 0.15 e_x pushing along -e_x.
C30, S30, W = math.sqrt(3) / 2, 0.5, 0.30
HAND_CASES = {
    # name: (fint, shear, twist), (fn, ft, mz) left, right, wrench [fx, fy, m_P] left, right
    "squeeze 10 N": (
        (10.0, 0.0, 0.0),
        (5.0, 0.0, 0.0),
        (5.0, 0.0, 0.0),
        (5 * C30, 5 * S30, 0.0),  # 5 N along +e_x
        (-5 * C30, -5 * S30, 0.0),  # 5 N along -e_x
    ),
    "shear 2 N": (
        (0.0, 2.0, 0.0),
        # ft = +-1 N; the pair of 1 N forces 0.30 m apart turns the object by -0.30 N m, which
        # the palms' moments cancel: mz_l + mz_r = 0.15 * 2 = 0.30 N m, shared equally
        (0.0, 1.0, 0.15),
        (0.0, -1.0, 0.15),
        # left: 1 N along +e_y at r = -0.15 e_x: (r x f)_z = -0.15 N m, plus mz 0.15 -> 0
        (-S30, C30, 0.0),
        (S30, -C30, 0.0),
    ),
    "twist 0.2 N m": (
        (0.0, 0.0, 0.2),
        (0.0, 0.0, 0.1),
        (0.0, 0.0, -0.1),
        (0.0, 0.0, 0.1),
        (0.0, 0.0, -0.1),
    ),
}


@pytest.mark.parametrize("case", HAND_CASES.values(), ids=HAND_CASES.keys())
def test_palm_sign_convention_by_hand(case):
    from bimanual.distribution import wrench_maps

    internal, palm_left, palm_right, wrench_left, wrench_right = case
    phi = math.radians(30)
    left, right = internal_palm_components(*internal, W)
    assert np.allclose(left, palm_left) and np.allclose(right, palm_right)
    assert np.allclose(wrench_from_palm(*palm_left, phi, W, "left"), wrench_left)
    assert np.allclose(wrench_from_palm(*palm_right, phi, W, "right"), wrench_right)
    map_left, map_right = wrench_maps(np.array([phi]), W)
    assert np.allclose(map_left[0] @ palm_left, wrench_left)
    assert np.allclose(map_right[0] @ palm_right, wrench_right)
    columns = np.array(palm_components(wrench_left, wrench_right, phi, W, 4.0, 4.0)).ravel()
    assert np.allclose(columns, [*palm_left[:2], 4.0, palm_left[2], *palm_right[:2], 4.0,
                                 palm_right[2], palm_left[0] + palm_right[0]])  # fmt: skip


def test_palm_frames_and_sensor_readings_by_hand(system):
    """Contact centres P -+ 0.15 e_x, palm yaws phi and phi + pi; a sensor on the right palm
    reads the right palm's ft = -1 N (along e_y) as +1 N along its own y axis (-e_y)."""
    from bimanual.experiment.trials import palm_forces

    p = np.array([0.0, 0.45, math.radians(30)])
    left = np.array(system.palm_pose(p, "left")).ravel()
    right = np.array(system.palm_pose(p, "right")).ravel()
    assert np.allclose(left, [-0.15 * C30, 0.45 - 0.15 * S30, math.radians(30)])
    assert np.allclose(right, [0.15 * C30, 0.45 + 0.15 * S30, math.radians(210)])
    handle = system.handle  # sensors at the contact centres (-+0.15, 0)
    readings = {  # fx fy fz mx my mz in each sensor's frame, shear case of HAND_CASES
        "left": np.array([[0.0, 1.0, 4.0, 0.0, 0.0, 0.15]]),
        "right": np.array([[0.0, 1.0, 4.0, 0.0, 0.0, 0.15]]),
    }
    palm = palm_forces(readings, p[None], handle)
    assert palm["ft_left"][0] == pytest.approx(1.0) and palm["ft_right"][0] == pytest.approx(-1.0)
    assert palm["mz_left"][0] == pytest.approx(0.15) and palm["mz_right"][0] == pytest.approx(0.15)


def test_minimum_jerk_profile_closed_form():
    from bimanual.path_metrics import minimum_jerk

    s = np.linspace(0.0, 1.0, 2001)
    shape, rate, curvature = minimum_jerk(s)
    assert shape[0] == 0 and shape[-1] == 1 and rate[[0, -1]].tolist() == [0, 0]
    assert minimum_jerk(0.5)[1] == 1.875 and minimum_jerk(0.5)[0] == 0.5
    assert np.allclose(np.gradient(shape, s)[1:-1], rate[1:-1], atol=1e-5)
    assert np.allclose(np.gradient(rate, s)[1:-1], curvature[1:-1], atol=1e-4)
