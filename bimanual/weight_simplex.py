"""Weights of a cost mix on the simplex: the grid, the refined minimum, and its uncertainty.

The weights ``w`` of ``K`` cost terms lie on the simplex ``w_k >= 0, sum_k w_k = 1``, a space
of ``K - 1`` free weights (``w_1 = 1 - sum_(k>1) w_k``). Given each trial's fit error at every
point of a grid on it (``errors``, grid points x trials, dimensionless like ``fit_error``):

- `simplex_grid`: the points ``k / resolution``;
- `estimate`: the minimum of the mean error over trials, refined by a quadratic fitted to its
  square around the best grid point (`quadratic_minimum`);
- `interpolate`: one trial's error at weights off the grid (inverse-distance weighting);
- `leave_one_out_errors` and `bootstrap_ci95`: cross-validation and confidence intervals from
  the same error curves, with no further solve.

NumPy only: the solves that fill ``errors`` are `bimanual.identification.identify`'s.
"""

from __future__ import annotations

import itertools

import numpy as np


def simplex_grid(terms: int, resolution: int) -> np.ndarray:
    """Weights ``k / resolution`` summing to 1, ordered so that neighbours follow each other."""
    points = [
        np.array(c) / resolution
        for c in itertools.product(range(resolution + 1), repeat=terms - 1)
        if sum(c) <= resolution
    ]
    return np.array([np.r_[1 - p.sum(), p] for p in points])


def quadratic_minimum(points: np.ndarray, values: np.ndarray, best: int, step: float):
    """Minimiser of a quadratic fitted to the grid points near the best one (free weights only:
    the first weight is 1 minus the others), kept inside the simplex; the best grid point when
    the fit is not convex."""
    free = points[:, 1:]
    near = np.linalg.norm(free - free[best], axis=1) <= 1.5 * step + 1e-12
    x, y = free[near] - free[best], values[near]
    d = free.shape[1]
    columns = [np.ones(len(x))] + [x[:, i] for i in range(d)]
    pairs = [(i, j) for i in range(d) for j in range(i, d)]
    columns += [x[:, i] * x[:, j] for i, j in pairs]
    design = np.column_stack(columns)
    fallback = points[best], values[best], None
    if len(x) < design.shape[1]:
        return fallback
    coef = np.linalg.lstsq(design, y, rcond=None)[0]
    gradient = coef[1 : 1 + d]
    hessian = np.zeros((d, d))
    for (i, j), c in zip(pairs, coef[1 + d :]):
        hessian[i, j] += c if i != j else 2 * c
        if i != j:
            hessian[j, i] += c
    if np.any(np.linalg.eigvalsh(hessian) <= 0):
        return fallback[0], fallback[1], hessian
    offset = -np.linalg.solve(hessian, gradient)
    offset *= min(1.0, step / max(np.linalg.norm(offset), 1e-15))  # stay within one grid step
    weights = np.clip(free[best] + offset, 0.0, 1.0)
    if weights.sum() > 1:
        weights /= weights.sum()
    value = coef[0] + gradient @ offset + 0.5 * offset @ hessian @ offset
    return np.r_[1 - weights.sum(), weights], float(value), hessian


def estimate(points: np.ndarray, errors: np.ndarray, step: float):
    """Weights minimising the mean of the error curves ``errors`` (grid points x trials).

    The fit error is a root mean square: near its minimum it behaves as
    ``sqrt(e0^2 + (w - w0)^T C (w - w0))``, a cone where ``e0`` is small, whose square is a
    quadratic. The quadratic is therefore fitted to the squared mean error, which locates ``w0``
    without the pull toward the best grid point that a quadratic fitted to the cone itself has.
    """
    total = errors.mean(axis=1)
    best = int(np.argmin(total))
    weights, value, hessian = quadratic_minimum(points, total**2, best, step)
    return weights, float(np.sqrt(max(value, 0.0))), hessian


def interpolate(points: np.ndarray, values: np.ndarray, weights: np.ndarray, step: float) -> float:
    """One trial's error at ``weights`` (inverse-distance weighting of the nearest grid points)."""
    distance = np.linalg.norm(points[:, 1:] - weights[1:], axis=1)
    if distance.min() < 1e-12:
        return float(values[np.argmin(distance)])
    near = distance <= 1.5 * step
    if not near.any():
        near = distance <= distance.min() + 1e-12
    factor = 1 / distance[near] ** 2
    return float(np.sum(factor * values[near]) / factor.sum())


def leave_one_out_errors(points: np.ndarray, errors: np.ndarray, step: float) -> list[float]:
    """Each trial's error at the weights `estimate` finds from the other trials."""
    trials = errors.shape[1]
    loo = []
    for j in range(trials):
        others = [i for i in range(trials) if i != j]
        weights = estimate(points, errors[:, others], step)[0]
        loo.append(interpolate(points, errors[:, j], weights, step))
    return loo


def bootstrap_ci95(
    points: np.ndarray, errors: np.ndarray, step: float, names: list[str], draws: int, seed: int
) -> dict[str, tuple[float, float]]:
    """The 2.5 and 97.5 percentiles of each weight over ``draws`` resamples of the trials (drawn
    with replacement, generator seeded by ``seed``), by term name."""
    trials = errors.shape[1]
    rng = np.random.default_rng(seed)
    weights = np.array(
        [
            estimate(points, errors[:, rng.integers(trials, size=trials)], step)[0]
            for _ in range(draws)
        ]
    )
    return {
        t: (float(np.percentile(weights[:, k], 2.5)), float(np.percentile(weights[:, k], 97.5)))
        for k, t in enumerate(names)
    }
