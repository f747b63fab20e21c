"""Measures of a planar path shared by model predictions and recorded trials.

- Signed radius of curvature: radius of the least-squares circle through the path, positive when
  the path turns counter-clockwise seen from above (centre to the left of the direction of
  travel), ``None`` for a straight path.
- Signed deviation from the straight line between the path's ends (left of travel positive),
  and its largest magnitude.
- Normalised amplitude (paper eq. 2): ``x_hat = (x(t) - x(t_0)) / (x(t_f) - x(t_0))``.
- Normalised velocity (paper eq. 5): ``dx_hat/dtau = xdot (t_f - t_0) / (x(t_f) - x(t_0))``;
  minimum jerk peaks at exactly 1.875 over its whole movement, and its reference for trials cut
  at a speed threshold is normalised between the same thresholds.
"""

from __future__ import annotations

import numpy as np

from .errors import InputError

STRAIGHT_RATIO = 1e-5  # a path whose deviation is below this fraction of its length is straight
SIGNIFICANT_AMPLITUDE = 1e-3  # m or rad: a pose component that moves less is not significant


def minimum_jerk(s):
    """The minimum-jerk profile (Flash & Hogan) at normalised times ``s`` in [0, 1], rest to rest.

    Returns ``x(s) = 10 s^3 - 15 s^4 + 6 s^5`` and its derivatives ``dx/ds`` and ``d2x/ds2``
    (divide by ``T`` and ``T^2`` for time derivatives); ``dx/ds`` peaks at 1.875.
    """
    shape = 10 * s**3 - 15 * s**4 + 6 * s**5
    rate = 30 * s**2 - 60 * s**3 + 30 * s**4
    curvature = 60 * s - 180 * s**2 + 120 * s**3
    return shape, rate, curvature


def significant_components(start, goal, threshold: float = SIGNIFICANT_AMPLITUDE) -> list[int]:
    """Indices of the pose components whose amplitude ``|goal - start|`` exceeds ``threshold``
    (paper section 2: the components a motion is about)."""
    amplitude = np.abs(np.asarray(goal, dtype=float) - np.asarray(start, dtype=float))
    return [j for j in range(len(amplitude)) if amplitude[j] > threshold]


CIRCLE_FIT_ITERATIONS = 100  # Gauss-Newton steps at most
COST_ROUNDING = 1e-12
"""A step of `fit_circle` whose sum of squares grows by at most this share of it is taken: near
the minimum the sum is flat to its rounding (a relative 1e-14 to 1e-13 for a few hundred points)
while the gradient is not yet zero (a step that gained 1e-9 relative on the radius of a noisy
0.31 rad arc raised the sum by 4e-14 of it)."""


def fit_circle(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares circle (centre [m], radius [m]) through 2-D ``points`` (n x 2).

    Minimises the geometric distances ``r_i = |points_i - c| - R`` over ``(c, R)``, from the
    algebraic (Kasa) fit, by Gauss-Newton steps: with ``u_i = (points_i - c) / |points_i - c|``
    the Jacobian's rows are ``(-u_i, -1)``, and each step ``delta`` solves the linear least
    squares ``J delta = -r``, halved until the sum of squares does not grow (beyond its rounding,
    `COST_ROUNDING`). It stops when a step moves ``(c, R)`` by less than 1e-14 of their size, or
    after a step that did not lower the sum (the last correction, within its rounding). Its sum
    of squares is as low as that of SciPy's Levenberg-Marquardt run to convergence
    (``least_squares(method="lm")``, tolerances 1e-15), its gradient ``J^T r`` below 1e-9, and
    its radius that one's to 1e-7 relative on noisy arcs of 0.1 rad or more
    (``tests/test_contact.py``; an arc of a few hundredths of a radian leaves the sum flat to
    rounding over a few 1e-7 of the radius).
    It replaced that call with SciPy's default tolerances, whose import took 0.37 s of every
    ``bimanual solve`` and which stopped up to 6e-7 (relative) short of the minimum on the
    model's paths (its ``gtol``).
    """
    points = np.asarray(points, dtype=float)
    x, y = points[:, 0], points[:, 1]
    design = np.column_stack([x, y, np.ones_like(x)])
    a, b, c = np.linalg.lstsq(design, x**2 + y**2, rcond=None)[0]
    params = np.array([a / 2, b / 2, np.sqrt(max(c + (a / 2) ** 2 + (b / 2) ** 2, 0.0))])
    residual, jacobian = _circle_residual(points, params)
    cost = residual @ residual
    for _ in range(CIRCLE_FIT_ITERATIONS):
        step = np.linalg.lstsq(jacobian, -residual, rcond=None)[0]
        for _halving in range(30):  # a descent direction: a short enough step lowers the cost
            trial_residual, trial_jacobian = _circle_residual(points, params + step)
            if trial_residual @ trial_residual <= cost * (1.0 + COST_ROUNDING):
                break
            step = step / 2
        else:  # no step lowers the sum of squares: at its minimum, to rounding
            break
        params, residual, jacobian = params + step, trial_residual, trial_jacobian
        previous, cost = cost, residual @ residual
        if cost >= previous or np.linalg.norm(step) <= 1e-14 * (1.0 + np.linalg.norm(params)):
            break
    return params[:2], float(abs(params[2]))


def _circle_residual(points: np.ndarray, params: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distances ``|points_i - c| - R`` of `fit_circle` and their Jacobian in ``(c, R)``."""
    offsets = points - params[:2]
    distance = np.hypot(offsets[:, 0], offsets[:, 1])
    jacobian = np.column_stack([-offsets / distance[:, None], -np.ones_like(distance)])
    return distance - params[2], jacobian


def deviation_from_chord(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where each point lies relative to the straight line (chord) from the first to the last.

    Returns ``(s, d)``: ``s`` the normalised distance along the chord (0 at the first point, 1 at
    the last), ``d`` the signed perpendicular deviation [m], positive to the **left** of the
    direction of travel. A path that turns counter-clockwise (positive radius) bows to the right
    of its chord, so its ``d`` is negative.
    """
    points = np.asarray(points, dtype=float)
    chord = points[-1] - points[0]
    length = float(np.linalg.norm(chord))
    if length == 0:
        raise InputError("the path's first and last points coincide: it has no chord")
    offsets = points - points[0]
    along = offsets @ chord / length**2
    left = (chord[0] * offsets[:, 1] - chord[1] * offsets[:, 0]) / length
    return along, left


def max_perpendicular_deviation(points: np.ndarray) -> float:
    """Largest distance [m] of ``points`` from the straight line through the first and last."""
    points = np.asarray(points, dtype=float)
    if np.linalg.norm(points[-1] - points[0]) == 0:
        return float(np.max(np.linalg.norm(points - points[0], axis=1)))
    return float(np.max(np.abs(deviation_from_chord(points)[1])))


def signed_radius_of_curvature(points: np.ndarray) -> float | None:
    """Signed radius [m] of the least-squares circle, CCW positive; ``None`` when straight."""
    points = np.asarray(points, dtype=float)
    chord = points[-1] - points[0]
    length = float(np.linalg.norm(chord))
    if length == 0 or max_perpendicular_deviation(points) < STRAIGHT_RATIO * length:
        return None
    centre, radius = fit_circle(points)
    side = chord[0] * (centre[1] - points[0][1]) - chord[1] * (centre[0] - points[0][0])
    return radius if side > 0 else -radius


def normalized_velocity(velocity: np.ndarray, duration: float, amplitude: float) -> np.ndarray:
    """Paper eq. 5: ``velocity * duration / amplitude`` (dimensionless)."""
    return np.asarray(velocity) * duration / amplitude


def minimum_jerk_normalized_velocity(tau: np.ndarray, threshold: float = 0.0) -> np.ndarray:
    """Minimum-jerk normalised velocity (eq. 5) between the instants where its speed crosses
    ``threshold`` times its peak, over normalised time ``tau`` in [0, 1].

    Minimum jerk over ``s`` in [0, 1] has position ``10 s^3 - 15 s^4 + 6 s^5`` and speed
    ``v(s) = 30 s^2 (1 - s)^2`` (peak 1.875 at ``s = 1/2``). A trial is normalised between its onset
    and offset, where its speed crosses ``threshold`` of its peak; the reference is cut the same way:
    ``s0`` solves ``v(s0) = threshold * 1.875``, ``s1 = 1 - s0``, ``s = s0 + tau (s1 - s0)``, and the
    velocity is rescaled by ``(s1 - s0) / (x(s1) - x(s0))``. ``threshold = 0`` is the whole
    movement (peak 1.875); 0.05, the paper's 5 %, gives a peak of about 1.66.
    """
    if not 0.0 <= threshold < 1.0:
        raise InputError(f"threshold must lie in [0, 1), got {threshold!r}")
    # v(s0) = 30 u^2 with u = s0 (1 - s0) = sqrt(threshold * 1.875 / 30)
    u = np.sqrt(threshold * 1.875 / 30.0)
    s0 = (1.0 - np.sqrt(1.0 - 4.0 * u)) / 2.0
    s1 = 1.0 - s0

    def position(s):
        return 10 * s**3 - 15 * s**4 + 6 * s**5

    s = s0 + np.asarray(tau, dtype=float) * (s1 - s0)
    return 30 * s**2 * (1 - s) ** 2 * (s1 - s0) / (position(s1) - position(s0))


def normalized_amplitude(values: np.ndarray, start: float, end: float) -> np.ndarray:
    """Paper eq. 2: ``(x - x(t_0)) / (x(t_f) - x(t_0))`` (dimensionless, 0 at onset, 1 at offset)."""
    return (np.asarray(values) - start) / (end - start)
