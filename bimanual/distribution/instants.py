"""Every instant solved: the fast pass along the trajectory, the checks, and the retry policy for the
instants the fast pass did not solve."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import proxsuite

from .checks import INEQUALITY_TOLERANCE, _accepted, _optimal, _optimality, _violations
from .proxsuite_backend import (
    FAST_MAX_ITER,
    _configure,
    _continuing,
    _from_feasible_point,
    _relaxed,
)
from .qp import QPData

NEARLY_FEASIBLE = 1e-6  # N: a relaxed QP's slack below this is checked by a full solve


@dataclass
class InstantSolutions:
    """What `solve_qps` found at each instant."""

    z: np.ndarray  # (n, 6) palm components
    status: np.ndarray  # "solved", "infeasible" or "failed"
    missing_margin: np.ndarray  # [N], 0 where solved, NaN where no friction margin would do
    equality_residual: np.ndarray  # [N, N m]
    iterations: np.ndarray  # ProxSuite iterations, retries included
    dual_residual: np.ndarray  # NaN where not solved
    duality_gap: np.ndarray  # NaN where not solved


def solve_qps(data: QPData) -> InstantSolutions:
    """Solve every instant with one ProxSuite QP object, updated and warm started.

    Consecutive instants of a trajectory start from the previous solution; an instant far from
    the previous one (or after one the solver did not finish) starts from the
    equality-constrained guess. This fast pass leaves out the rows that change from instant to
    instant (torque limits) and stops at `FAST_MAX_ITER`. Every result is then checked
    (equality residual, every inequality, torque limits included); an instant that fails goes
    to `_retry`.

    Instants are solved in the order given: pass a trajectory in time order, since an instant
    started cold costs about four times as many iterations as one warm started.
    """
    n, m = data.H.shape[0], data.constant_rows
    guesses = proxsuite.proxqp.InitialGuess
    finished = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
    qp = proxsuite.proxqp.dense.QP(6, 3, m)
    _configure(qp, FAST_MAX_ITER)
    qp.init(data.H[0], data.g[0], data.A[0], data.b[0], data.C[0, :m], data.l[0, :m], data.u[0, :m])
    z, iterations = np.zeros((n, 6)), np.zeros(n, dtype=int)
    y, w = np.zeros((n, 3)), np.zeros((n, m))
    warm, cold = guesses.WARM_START_WITH_PREVIOUS_RESULT, guesses.EQUALITY_CONSTRAINED_INITIAL_GUESS
    settings, results = qp.settings, qp.results
    previous_finished = False
    for k, continuing in enumerate(_continuing(data)):
        if k > 0:
            qp.update(H=data.H[k], g=data.g[k], A=data.A[k], b=data.b[k])
        settings.initial_guess = warm if continuing and previous_finished else cold
        qp.solve()
        info = results.info
        z[k], iterations[k] = results.x, info.iter
        y[k], w[k] = results.y, results.z
        previous_finished = info.status == finished
    residuals, violations = _violations(z, data, np.arange(n))
    dual, gap = _optimality(data, np.arange(n), z, y, w)
    status = np.full(n, "solved", dtype=object)
    missing = np.zeros(n)
    for k in np.flatnonzero(~(_accepted(residuals, violations) & _optimal(dual, gap))):
        status[k], z[k], missing[k], extra, (dual[k], gap[k]) = _retry(data, k)
        iterations[k] += extra
        residuals[k] = _violations(z[[k]], data, [k])[0][0]
    return InstantSolutions(z, status, missing, residuals, iterations, dual, gap)


def _retry(data: QPData, k: int) -> tuple[str, np.ndarray, float, int, tuple[float, float]]:
    """An instant the fast pass did not solve: ``status, z, missing margin [N], iterations`` and
    the dual residual and duality gap (NaN unless solved).

    The relaxed QP says first whether the friction facets can hold the instant at all:

    - a positive slack: ``"infeasible"``, the slack is the missing margin and ``z`` the forces
      that would hold with it;
    - no slack makes it feasible: ``"infeasible"``, margin and ``z`` NaN (a limit other than
      friction cannot be met);
    - zero slack, or one below `NEARLY_FEASIBLE` (the relaxed QP is not more accurate than
      that where the feasible set shrinks to a point): the instant is solved again with every
      row from the relaxed point (`_from_feasible_point`); ``"solved"`` if the result passes
      the checks (primal and optimality), else ``"infeasible"`` with the slack if it exceeds the
      tolerance, else ``"failed"`` (the solver did not converge on a feasible QP) with ``z`` NaN.
    """
    none = (math.nan, math.nan)
    slack, relaxed, iterations = _relaxed(data, k)
    if math.isnan(slack):
        return "infeasible", np.full(6, math.nan), math.nan, iterations, none
    if slack > NEARLY_FEASIBLE:
        return "infeasible", relaxed, slack, iterations, none
    z, y, w, more = _from_feasible_point(data, k, relaxed)
    dual, gap = (float(v[0]) for v in _optimality(data, [k], z[None], y[None], w[None]))
    if _accepted(*_violations(z[None], data, [k]))[0] and _optimal(dual, gap):
        return "solved", z, 0.0, iterations + more, (dual, gap)
    if slack > INEQUALITY_TOLERANCE:
        return "infeasible", relaxed, slack, iterations + more, none
    return "failed", np.full(6, math.nan), 0.0, iterations + more, none
