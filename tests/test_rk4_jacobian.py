"""The RK4 substep's Jacobians chained in MX from one evaluation of the dynamics' Jacobian
(`bimanual.transcription.kernels.rk4_jacobian`, `rk4_midpoint_jacobian`) against closed forms,
finite differences and CasADi's AD of the whole substep."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from nlp_points import point_off_guess

from bimanual.costs import parse_cost, with_regularization
from bimanual.ocp import OcpOptions, ShootingProblem, initial_guess
from bimanual.planar_nlp import NX, planar_options
from bimanual.task import Task
from bimanual.transcription import with_jacobian
from bimanual.transcription.kernels import rk4_jacobian, rk4_midpoint_jacobian


def linear_dynamics_jacobian(a: np.ndarray, b: np.ndarray) -> ca.Function:
    """``xdot = A x + B u`` and its Jacobian ``[A B]``, with an unused ``theta``."""
    x, u, theta = ca.SX.sym("x", a.shape[0]), ca.SX.sym("u", b.shape[1]), ca.SX.sym("theta")
    xdot = ca.mtimes(a, x) + ca.mtimes(b, u)
    return ca.Function("f", [x, u, theta], [xdot, ca.jacobian(xdot, ca.vertcat(x, u))])


def test_the_chained_jacobian_of_linear_dynamics_is_rk4s_truncated_exponential():
    """For ``xdot = A x + B u`` one RK4 step is ``x+ = Phi x + Gamma u`` with, by hand,
    ``Phi = sum_{k<=4} (hA)^k / k!`` and ``Gamma = h sum_{k<=3} (hA)^k / (k+1)! B``."""
    rng = np.random.default_rng(3)
    a, b = rng.standard_normal((4, 4)), rng.standard_normal((4, 2))
    x, u, h = rng.standard_normal(4), rng.standard_normal(2), 0.3
    step = rk4_jacobian(linear_dynamics_jacobian(a, b))
    x_next, jacobian = (value.full() for value in step(x, u, h, 0.0))
    ha, eye = h * a, np.eye(4)
    phi = eye + ha + ha @ ha / 2 + ha @ ha @ ha / 6 + ha @ ha @ ha @ ha / 24
    gamma = h * (eye + ha / 2 + ha @ ha / 6 + ha @ ha @ ha / 24) @ b
    assert np.allclose(jacobian, np.hstack([phi, gamma]), rtol=0, atol=1e-14)
    assert np.allclose(x_next.ravel(), phi @ x + gamma @ u, rtol=0, atol=1e-14)


@pytest.fixture(scope="module")
def interval():
    """The default planar arms' interval model (minimum jerk added: a cost read at RK4's
    midpoint state), a point along the quintic guess off its nodes, and its parameters."""
    from bimanual.system import BimanualSystem

    system = BimanualSystem.default()
    weights = with_regularization(parse_cost("torque_change+0.1*min_jerk"))
    options = planar_options(OcpOptions(nodes=20, substeps=1, compile=False))
    problem = ShootingProblem(system, weights, options)
    task = Task.between_targets(1, 3)
    guess = initial_guess(system, task, options.nodes)
    rng = np.random.default_rng(5)
    x = guess[:NX, 7] + 1e-3 * rng.standard_normal(NX)
    u = guess[NX:, 7] / task.duration
    params = np.asarray(problem.parameters(task.duration, weights, system)).ravel()
    n_theta = problem.interval.substep.size1_in(3)
    return problem.interval, x, u, params[1:-n_theta], params[-n_theta:]


def central_differences(function, x: np.ndarray, u: np.ndarray, *rest) -> np.ndarray:
    """d function / d(x, u) by central differences of its value (no AD)."""
    point, columns, step = np.concatenate([x, u]), [], 1e-6
    for j in range(point.size):
        shift = np.zeros(point.size)
        shift[j] = step
        up, down = point + shift, point - shift
        plus = function(up[:NX], up[NX:], *rest).full().ravel()
        minus = function(down[:NX], down[NX:], *rest).full().ravel()
        columns.append((plus - minus) / (2 * step))
    return np.column_stack(columns)


def test_the_chained_step_jacobian_of_the_planar_arms_is_that_of_the_whole_substep(interval):
    """Against SX's AD of the four stages at once (what the library compiled before) and
    against central differences of the substep's value."""
    model, x, u, _, theta = interval
    h = 0.01
    symbols = [ca.SX.sym(f"in{i}", model.substep.size1_in(i)) for i in range(4)]
    whole = with_jacobian(model.substep, *symbols)
    chained = rk4_jacobian(model.dynamics_jacobian)
    (value, jacobian), (expected_value, expected) = (
        [out.full() for out in f(x, u, h, theta)] for f in (chained, whole)
    )
    scale = np.abs(expected).max()
    assert np.abs(value - expected_value).max() <= 1e-14 * np.abs(expected_value).max()
    assert np.abs(jacobian - expected).max() <= 1e-13 * scale
    differences = central_differences(model.substep, x, u, h, theta)
    assert np.abs(jacobian - differences).max() <= 1e-6 * scale


def test_the_chained_midpoint_cost_jacobian_is_that_of_the_whole_substep(interval):
    """The minimum-jerk residual at RK4's midpoint state, chained, against SX's AD of the
    substep's residual and against central differences of its value."""
    model, x, u, weights, theta = interval
    assert not model.control_only
    units = {unit.name(): unit for unit in model.units()}
    substep_cost = units["interval_substep_cost_residual"]
    residual_jacobian = units["interval_residual_jacobian"]
    h = 0.01
    symbols = [ca.SX.sym(f"in{i}", substep_cost.size1_in(i)) for i in range(5)]
    whole = with_jacobian(substep_cost, *symbols)
    chained = rk4_midpoint_jacobian(model.dynamics_jacobian, residual_jacobian)
    (value, jacobian), (expected_value, expected) = (
        [out.full() for out in f(x, u, h, weights, theta)] for f in (chained, whole)
    )
    scale = np.abs(expected).max()
    assert np.abs(value - expected_value).max() <= 1e-14 * np.abs(expected_value).max()
    assert np.abs(jacobian - expected).max() <= 1e-13 * scale
    differences = central_differences(substep_cost, x, u, h, weights, theta)
    assert np.abs(jacobian - differences).max() <= 1e-6 * scale


def test_the_nlp_gradient_of_a_midpoint_cost_equals_automatic_differentiation():
    """``grad_f`` IPOPT is given (from the chained Jacobians, two substeps per interval)
    against CasADi's own AD of the NLP's objective."""
    from bimanual.system import BimanualSystem

    system = BimanualSystem.default()
    weights = with_regularization(parse_cost("torque_change+0.1*min_jerk"))
    options = OcpOptions(nodes=10, substeps=2, compile=False)
    problem = ShootingProblem(system, weights, options)
    task = Task.between_targets(1, 3)
    w, params = point_off_guess(problem, system, task, seed=2)
    objective = problem.solver.get_function("nlp_f")
    given = problem.solver.get_function("nlp_grad_f")
    x, p = ca.MX.sym("x", w.size), ca.MX.sym("p", params.size)
    reference = ca.Function("reference", [x, p], [ca.gradient(objective(x, p), x)])
    expected = reference(w, params).full().ravel()
    gradient = given(w, params)[1].full().ravel()
    assert np.abs(gradient - expected).max() <= 1e-10 * np.abs(expected).max()
