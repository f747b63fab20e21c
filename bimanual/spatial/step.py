"""The RK4 step of the closed-chain dynamics, with its Jacobian by the implicit function theorem.

The accelerations and palm wrenches ``z = [pdd, qdd_l, qdd_r, lambda_l, lambda_r]`` of a state
``x`` solve the linear system ``G(z, x) = 0`` (`SpatialSystem.closed_chain`):

    M_obj pdd - sum A_i^T lambda_i = 0                          (handle)
    rnea_i(q_i, qd_i, qdd_i) - tau_i + J_i^T lambda_i = 0       (arm i: M qdd + h = tau - J^T lambda)
    J_i qdd_i + d_i - A_i pdd - b_i = 0                         (closure, acceleration level)

``G`` is linear in ``z``: ``z = -G_z^-1 G(0, x)``, and by the implicit function theorem
``dz/dx = -G_z^-1 G_x(z, x)``. Both need only the inverse dynamics (RNEA) and the palm's
classical acceleration, never a symbolic ``M^-1``: ``G_x`` of two 7-joint arms is about 23 000
SX instructions, where the Jacobian of the explicit ODE (``M^-1`` expanded) is 350 000.

The step's Jacobian follows RK4's stages by the chain rule: with ``w = [x, u, h]`` and the stage
point ``y = x_i + c s k`` (``s = h / substeps``), ``dk/dw = [dy_v; dacc/dy dy; du/dw]`` where
``dy_v`` are the velocity rows of ``dy/dw``. The step is a CasADi function whose Jacobian is that
function (``custom_jacobian``): IPOPT's constraint Jacobian calls it once per interval instead of
propagating seeds through the graph. Only first derivatives are given, so the step serves the
Gauss-Newton and limited-memory Hessians (the exact Hessian uses the AD step).
"""

from __future__ import annotations

import casadi as ca

from .system import SpatialSystem

Kernels = tuple[ca.Function, ca.Function]  # (closed_chain_terms, closed_chain_jacobian)
LINEAR_SOLVER = "qr"  # CasADi's sparse QR: G_z is symmetric but indefinite (a saddle point)


def _first_order(name: str, inputs, outputs, jacobian: ca.Function) -> ca.Function:
    """A function whose derivatives are ``jacobian`` (no AD through its graph)."""
    return ca.Function(
        name,
        inputs,
        outputs,
        {
            "custom_jacobian": jacobian,
            "jac_penalty": 0,
            "enable_forward": False,
            "enable_reverse": False,
            "enable_fd": False,
        },
    )


def closed_chain_solution(system: SpatialSystem, kernels: Kernels | None = None) -> ca.Function:
    """``z(x) = -G_z^-1 G(0, x)`` (accelerations and palm wrenches of a state) with the
    Jacobian ``-G_z^-1 G_x(z, x)`` (implicit function theorem), evaluated with ``kernels``
    (`kernels.compiled`; default: the SX functions)."""
    terms, _ = system.closed_chain()
    terms_j, state_jacobian = kernels or system.closed_chain()
    x = ca.MX.sym("x", system.nx)
    z = -ca.solve(*terms(x), LINEAR_SOLVER)
    xj, out = ca.MX.sym("x", system.nx), ca.MX.sym("out_z", z.shape[0])
    g_z, _ = terms_j(xj)
    jacobian = ca.Function(
        "jac_closed_chain_solution",
        [xj, out],
        [-ca.solve(g_z, state_jacobian(out, xj), LINEAR_SOLVER)],
        ["x", "out_z"],
        ["jac_z_x"],
    )
    return _first_order("closed_chain_solution", [x], [z], jacobian)


def rk4_step(system: SpatialSystem, substeps: int, kernels: Kernels | None = None) -> ca.Function:
    """``step(x, u, h) -> x_next``: ``substeps`` RK4 steps of ``h / substeps`` [s] of the
    closed-chain dynamics, whose Jacobian is `rk4_jacobian` (evaluated with ``kernels``,
    `kernels.compiled`; default: the SX functions)."""
    x, u, h = ca.MX.sym("x", system.nx), ca.MX.sym("u", system.nu), ca.MX.sym("h")
    terms, _ = system.closed_chain()
    x_next = _rk4(lambda y: _rates(system, terms, y, u)[0], x, h, substeps)
    jacobian = rk4_jacobian(system, substeps, kernels or system.closed_chain())
    return _first_order("step", [x, u, h], [x_next], jacobian)


def rk4_step_ad(system: SpatialSystem, substeps: int) -> ca.Function:
    """The same RK4 step for CasADi's AD (``derivatives="ad"``, the exact Hessian): the SX ODE
    for planar chains, MX linear-solver nodes for longer ones (`SpatialSystem.ode_mx`: half the
    cost of the step's Jacobian of a 7-joint arm against the SX form's symbolic ``M^-1``)."""
    symbol = ca.SX if system.planar else ca.MX
    x, u, h = symbol.sym("x", system.nx), symbol.sym("u", system.nu), symbol.sym("h")
    ode = system.function("ode") if system.planar else system.ode_mx
    return ca.Function("step", [x, u, h], [_rk4(lambda y: ode(y, u), x, h, substeps)])


def _rk4(rate, x, h, substeps: int):
    """``substeps`` classical RK4 steps of ``h / substeps`` from ``x`` with ``xdot = rate(x)``."""
    s = h / substeps
    for _ in range(substeps):
        k1 = rate(x)
        k2 = rate(x + s / 2 * k1)
        k3 = rate(x + s / 2 * k2)
        k4 = rate(x + s * k3)
        x = x + s / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def rk4_jacobian(system: SpatialSystem, substeps: int, kernels: Kernels) -> ca.Function:
    """``jac_step(x, u, h, x_next) -> (dF/dx, dF/du, dF/dh)`` by the chain rule through the
    RK4 stages (`rk4_sensitivities`)."""
    nx, nu = system.nx, system.nu
    x, u, h = ca.MX.sym("x", nx), ca.MX.sym("u", nu), ca.MX.sym("h")
    out = ca.MX.sym("out_x_next", nx)  # the step's value (not needed)
    _, si = rk4_sensitivities(system, substeps, kernels, x, u, h)
    return ca.Function(
        "jac_step",
        [x, u, h, out],
        [si[:, :nx], si[:, nx : nx + nu], si[:, nx + nu :]],
        ["x", "u", "h", "out_x_next"],
        ["jac_x_next_x", "jac_x_next_u", "jac_x_next_h"],
    )


def step_with_jacobian(system: SpatialSystem, substeps: int, kernels: Kernels) -> ca.Function:
    """``step_jacobian(x, u, h, theta) -> (x_next, dF/d(x, u))`` in one pass: the step's value
    is the last stage point of `rk4_sensitivities` (the same operations as `rk4_step`), so the
    stages are evaluated once for both; ``theta`` is empty (the interval model's inputs)."""
    nx, nu = system.nx, system.nu
    x, u, h = ca.MX.sym("x", nx), ca.MX.sym("u", nu), ca.MX.sym("h")
    theta = ca.MX.sym("theta", 0)
    x_next, si = rk4_sensitivities(system, substeps, kernels, x, u, h)
    return ca.Function(
        "step_jacobian",
        [x, u, h, theta],
        [x_next, si[:, : nx + nu]],
        ["x", "u", "h", "theta"],
        ["x_next", "jacobian"],
    )


def rk4_sensitivities(system: SpatialSystem, substeps: int, kernels: Kernels, x, u, h):
    """``(x_next, S)``: the RK4 step from ``x`` and its sensitivities ``S = dx_next/dw`` of
    ``w = [x, u, h]`` (``nx x (nx + nu + 1)``), by the chain rule through the stages: ``S``
    starts at ``[I, 0, 0]``; a stage at ``y = x_i + c s k`` has ``dy = S_i + c s dk + c k ds``
    and ``dk = [dy_velocities; dacc/dy dy; du]`` with ``dacc/dy`` from
    ``dz/dy = -G_z^-1 G_x``."""
    nx, nu = system.nx, system.nu
    positions = system.positions
    du = ca.horzcat(ca.DM(nu, nx), ca.DM.eye(nu), ca.DM(nu, 1))
    ds = ca.horzcat(ca.DM(1, nx + nu), ca.DM([[1.0 / substeps]]))  # d(h / substeps)/dw

    def stage(y, dy):
        k, z, g_z = _rates(system, kernels[0], y, u)
        dz_dy = -ca.solve(g_z, kernels[1](z, y), LINEAR_SOLVER)
        dk = ca.vertcat(dy[positions : 2 * positions, :], ca.mtimes(dz_dy[:positions, :], dy), du)
        return k, dk

    s = h / substeps
    xi, si = x, ca.MX(ca.horzcat(ca.DM.eye(nx), ca.DM(nx, nu + 1)))
    for _ in range(substeps):
        k1, d1 = stage(xi, si)
        k2, d2 = stage(xi + s / 2 * k1, si + s / 2 * d1 + ca.mtimes(k1 / 2, ds))
        k3, d3 = stage(xi + s / 2 * k2, si + s / 2 * d2 + ca.mtimes(k2 / 2, ds))
        k4, d4 = stage(xi + s * k3, si + s * d3 + ca.mtimes(k3, ds))
        k_sum = k1 + 2 * k2 + 2 * k3 + k4
        xi = xi + s / 6 * k_sum
        si = si + s / 6 * (d1 + 2 * d2 + 2 * d3 + d4) + ca.mtimes(k_sum / 6, ds)
    return xi, si


def _rates(system: SpatialSystem, terms: ca.Function, y, u):
    """``xdot = [velocities, accelerations, u]`` at state ``y``, with ``z`` and ``G_z``: the
    accelerations ``[pdd, qdd_l, qdd_r]`` are the first entries of ``z``."""
    positions = system.positions
    g_z, g_0 = terms(y)
    z = -ca.solve(g_z, g_0, LINEAR_SOLVER)
    return ca.vertcat(y[positions : 2 * positions], z[:positions], u), z, g_z
