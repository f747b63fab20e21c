"""The palm contact model: the wrench maps invert each other, margins, and circle fits (hypothesis)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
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
