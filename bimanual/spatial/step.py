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
    """``step(x, u, h) -> x_next``: ``substeps`` RK4 steps of ``h / substeps`` [s], with the
    Jacobian by the implicit function theorem (see the module), evaluated with ``kernels``
    (`kernels.compiled`; default: the SX functions)."""
    nx, nu = system.nx, system.nu
    positions = 3 + sum(system.sizes)  # p, q_l, q_r; then their rates, then the torques
    accelerations = positions

    def rates(y, u, kernels=system.closed_chain()):
        g_z, g_0 = kernels[0](y)
        z = -ca.solve(g_z, g_0, LINEAR_SOLVER)
        return ca.vertcat(y[positions : 2 * positions], z[:accelerations], u), z, g_z

    x, u, h = ca.MX.sym("x", nx), ca.MX.sym("u", nu), ca.MX.sym("h")
    s = h / substeps
    x_next = x
    for _ in range(substeps):
        k1 = rates(x_next, u)[0]
        k2 = rates(x_next + s / 2 * k1, u)[0]
        k3 = rates(x_next + s / 2 * k2, u)[0]
        k4 = rates(x_next + s * k3, u)[0]
        x_next = x_next + s / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    # the Jacobian: sensitivities d(.)/dw, w = [x, u, h]
    xj, uj, hj = ca.MX.sym("x", nx), ca.MX.sym("u", nu), ca.MX.sym("h")
    out = ca.MX.sym("out_x_next", nx)  # the step's value (unused)
    columns = nx + nu + 1
    du = ca.horzcat(ca.DM(nu, nx), ca.DM.eye(nu), ca.DM(nu, 1))
    ds = ca.horzcat(ca.DM(1, nx + nu), ca.DM([[1.0 / substeps]]))  # d(h / substeps)/dw

    kernels = kernels or system.closed_chain()

    def stage(y, dy):
        k, z, g_z = rates(y, uj, kernels)
        dz_dy = -ca.solve(g_z, kernels[1](z, y), LINEAR_SOLVER)
        dk = ca.vertcat(
            dy[positions : 2 * positions, :], ca.mtimes(dz_dy[:accelerations, :], dy), du
        )
        return k, dk

    sj = hj / substeps
    xi, si = xj, ca.MX(ca.horzcat(ca.DM.eye(nx), ca.DM(nx, columns - nx)))
    for _ in range(substeps):
        k1, d1 = stage(xi, si)
        k2, d2 = stage(xi + sj / 2 * k1, si + sj / 2 * d1 + ca.mtimes(k1 / 2, ds))
        k3, d3 = stage(xi + sj / 2 * k2, si + sj / 2 * d2 + ca.mtimes(k2 / 2, ds))
        k4, d4 = stage(xi + sj * k3, si + sj * d3 + ca.mtimes(k3, ds))
        k_sum = k1 + 2 * k2 + 2 * k3 + k4
        xi = xi + sj / 6 * k_sum
        si = si + sj / 6 * (d1 + 2 * d2 + 2 * d3 + d4) + ca.mtimes(k_sum / 6, ds)
    jacobian = ca.Function(
        "jac_step",
        [xj, uj, hj, out],
        [si[:, :nx], si[:, nx : nx + nu], si[:, nx + nu :]],
        ["x", "u", "h", "out_x_next"],
        ["jac_x_next_x", "jac_x_next_u", "jac_x_next_h"],
    )
    return _first_order("step", [x, u, h], [x_next], jacobian)
