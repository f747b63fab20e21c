"""What "solved" means for an instant: primal feasibility, the dual residual and the duality gap,
computed from the QP data and a solver's primal and dual results (as qpsolvers' ``Solution``)."""

from __future__ import annotations

import numpy as np

from .qp import BIG, QPData

EQUALITY_TOLERANCE = 1e-8  # N, N m
INEQUALITY_TOLERANCE = 1e-8
DUAL_TOLERANCE = 1e-7  # |H z + g + A'y + C'w|_inf; ProxSuite's results reach about 1e-9
GAP_TOLERANCE = 1e-6  # duality gap; about 3e-8 at most on the default motions


def _violations(z: np.ndarray, data: QPData, rows) -> tuple[np.ndarray, np.ndarray]:
    """Equality residual and largest inequality violation of ``z`` at instants ``rows``."""
    residual = np.abs(np.einsum("nij,nj->ni", data.A[rows], z) - data.b[rows]).max(axis=1)
    values = np.einsum("nij,nj->ni", data.C[rows], z)
    violation = np.maximum(data.l[rows] - values, values - data.u[rows]).max(axis=1)
    return residual, violation


def _accepted(residual, violation):
    return (residual <= EQUALITY_TOLERANCE) & (violation <= INEQUALITY_TOLERANCE)


def _optimal(dual, gap):
    return (dual <= DUAL_TOLERANCE) & (gap <= GAP_TOLERANCE)


def _optimality(
    data: QPData, rows, z: np.ndarray, y: np.ndarray, w: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Dual residual and duality gap of ``z`` with multipliers ``y`` (equality), ``w``
    (inequality rows, in ProxSuite's sign: positive at an upper bound, negative at a lower one).

    ``|H z + g + A'y + C'w|_inf`` and ``|z'Hz + g'z + b'y + u'max(w, 0) + l'min(w, 0)|`` (as
    qpsolvers' ``Solution.dual_residual`` and ``duality_gap``); ``w`` may cover only the first
    rows of ``C`` (the others' multipliers are zero). Infinite bounds (`BIG`) add nothing.
    """
    count = w.shape[1]
    H, g, A, b = data.H[rows], data.g[rows], data.A[rows], data.b[rows]
    C, lower, upper = data.C[rows][:, :count], data.l[rows][:, :count], data.u[rows][:, :count]
    stationarity = (
        np.einsum("nij,nj->ni", H, z)
        + g
        + np.einsum("nji,nj->ni", A, y)
        + np.einsum("nji,nj->ni", C, w)
    )
    finite_upper = np.where(upper < BIG / 2, upper, 0.0)
    finite_lower = np.where(lower > -BIG / 2, lower, 0.0)
    gap = (
        np.einsum("ni,nij,nj->n", z, H, z)
        + np.einsum("ni,ni->n", g, z)
        + np.einsum("ni,ni->n", b, y)
        + np.einsum("ni,ni->n", finite_upper, np.maximum(w, 0.0))
        + np.einsum("ni,ni->n", finite_lower, np.minimum(w, 0.0))
    )
    return np.abs(stationarity).max(axis=1), np.abs(gap)
