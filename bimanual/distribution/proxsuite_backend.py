"""The ProxSuite backend: the dense solver's settings, the solve from a feasible point, the QP with a
slack on the friction facets, and which instants continue the one before (warm starts)."""

from __future__ import annotations

import math

import numpy as np
import proxsuite

from .checks import INEQUALITY_TOLERANCE, _accepted
from .qp import BIG, QPData

FAST_MAX_ITER = 50  # outer iterations of a fast-pass solve; a cold start needs about 10
RETRY_MAX_ITER = 200


def _configure(qp, max_iter: int = RETRY_MAX_ITER) -> None:
    """Tight tolerances; a primal-infeasibility test strict enough not to reject feasible QPs.

    With ProxSuite's default ``eps_primal_inf`` some feasible instants of the default 1-3
    motion (cone and centre-of-pressure limits active together) came back as infeasible, so an
    infeasible QP runs to ``max_iter`` outer iterations instead (about 25 inner ones each).
    """
    qp.settings.eps_abs, qp.settings.eps_rel = 1e-9, 0.0  # the checks ask for 1e-8
    qp.settings.eps_primal_inf = 1e-12
    qp.settings.max_iter = max_iter


def _from_feasible_point(
    data: QPData, k: int, start: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Instant ``k`` solved with every row, started at a feasible point: ``z``, the equality and
    inequality multipliers, and the iterations.

    The relaxed problem has shown the QP feasible, or all but (``start`` is its point, slack
    below `NEARLY_FEASIBLE`), so ProxSuite's primal-infeasibility test is off: on the static
    holds of a recorded trial (accelerations of 1e-8 m/s^2 left by the filter, the optimum at
    the polyhedron's vertex with the centre of pressure on its limit) it declared feasible QPs
    infeasible from any cold start. Small initial penalties keep the start.
    """
    qp = proxsuite.proxqp.dense.QP(6, 3, data.C.shape[1])
    _configure(qp)
    qp.settings.eps_primal_inf = 0.0
    qp.settings.default_mu_eq, qp.settings.default_mu_in = 1e-9, 1e-8
    qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START
    qp.init(data.H[k], data.g[k], data.A[k], data.b[k], data.C[k], data.l[k], data.u[k])
    qp.solve(start, np.zeros(3), np.zeros(data.C.shape[1]))
    results = qp.results
    return results.x.copy(), results.y.copy(), results.z.copy(), results.info.iter


def _relaxed(data: QPData, k: int) -> tuple[float, np.ndarray, int]:
    """Smallest slack ``s`` [N] on every friction facet that makes instant ``k`` feasible.

    ``min 1/2 s^2`` subject to the equality, every other row as it is, the facets relaxed to
    ``... <= u + s`` and ``s >= 0``. Returns ``s``, the palm components and ProxSuite's
    iterations; ``s`` is NaN when no slack makes the instant feasible (the torque limits,
    ``fn_min`` or the centre of pressure cannot be met, whatever the friction), checked on the
    result rather than taken from the solver's status.
    """
    n_in = data.C.shape[1]
    C = np.hstack([data.C[k], np.zeros((n_in, 1))])
    C[data.friction_rows, 6] = -1.0
    H = 1e-12 * np.eye(7)  # keeps z unique without biasing the slack
    H[6, 6] = 1.0
    qp = proxsuite.proxqp.dense.QP(7, 3, n_in + 1)
    _configure(qp)
    qp.init(
        H,
        np.zeros(7),
        np.hstack([data.A[k], np.zeros((3, 1))]),
        data.b[k],
        np.vstack([C, np.eye(7)[6]]),
        np.r_[data.l[k], 0.0],
        np.r_[data.u[k], BIG],
    )
    qp.solve()
    x = qp.results.x
    values = C @ x
    violation = np.max(np.maximum(data.l[k] - values, values - data.u[k]))
    residual = np.max(np.abs(data.A[k] @ x[:6] - data.b[k]))
    holds = _accepted(residual, violation) and x[6] >= -INEQUALITY_TOLERANCE
    return (max(x[6], 0.0) if holds else math.nan), x[:6].copy(), qp.results.info.iter


def _continuing(data: QPData) -> np.ndarray:
    """Which instants are close to the one before (a trajectory), so that warm starting helps."""
    continuing = np.zeros(len(data.b), dtype=bool)
    if len(data.b) > 1:
        db = np.abs(np.diff(data.b, axis=0)).max(axis=1)
        dg = np.abs(np.diff(data.g, axis=0)).max(axis=1)
        continuing[1:] = (db < 0.5) & (dg < 0.5 * (1.0 + np.abs(data.g[:-1]).max(axis=1)))
    return continuing
