"""Measures of a planar path shared by model predictions and recorded trials.

- Signed radius of curvature: radius of the least-squares circle through the path, positive when
  the path turns counter-clockwise seen from above (centre to the left of the direction of
  travel), ``None`` for a straight path.
- Maximum perpendicular deviation from the straight line between the path's ends.
- Normalised velocity (paper eq. 5): ``dx_hat/dtau = xdot (t_f - t_0) / (x(t_f) - x(t_0))``;
  minimum jerk peaks at exactly 1.875.
"""

from __future__ import annotations

import numpy as np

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


def fit_circle(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares circle (centre [m], radius [m]) through 2-D ``points`` (n x 2).

    Starts from the algebraic (Kasa) fit and minimises the geometric distances
    ``|points - centre| - radius``.
    """
    points = np.asarray(points, dtype=float)
    x, y = points[:, 0], points[:, 1]
    design = np.column_stack([x, y, np.ones_like(x)])
    a, b, c = np.linalg.lstsq(design, x**2 + y**2, rcond=None)[0]
    centre = np.array([a / 2, b / 2])
    radius = float(np.sqrt(max(c + centre @ centre, 0.0)))

    def residual(params: np.ndarray) -> np.ndarray:
        return np.hypot(x - params[0], y - params[1]) - params[2]

    from scipy.optimize import least_squares  # here: importing SciPy takes a second

    fit = least_squares(residual, np.r_[centre, radius], method="lm", xtol=1e-14, ftol=1e-14)
    return fit.x[:2], float(abs(fit.x[2]))


def max_perpendicular_deviation(points: np.ndarray) -> float:
    """Largest distance [m] of ``points`` from the straight line through the first and last."""
    points = np.asarray(points, dtype=float)
    chord = points[-1] - points[0]
    length = np.linalg.norm(chord)
    if length == 0:
        return float(np.max(np.linalg.norm(points - points[0], axis=1)))
    offsets = points - points[0]
    return float(np.max(np.abs(chord[0] * offsets[:, 1] - chord[1] * offsets[:, 0])) / length)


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
