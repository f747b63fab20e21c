"""The closed-chain dynamics of a 3-D system as CasADi functions of the state.

State ``x = [p, q_l, q_r, pd, qd_l, qd_r, tau_l, tau_r]``, control ``u = [taudot_l, taudot_r]``
(`SpatialSystem.split`). Per arm ``i``, with ``M_i, h_i`` its joint-space inertia and nonlinear
effects, ``J_i`` the palm Jacobian and ``d_i`` its drift (active rows ``S_i``), ``A_i, b_i`` the
contact centre's twist map and drift (`bimanual.spatial.contact_frames`) and ``K_i = J_i M_i^-1
J_i^T``:

- palm wrench ``lambda_i = K_i^-1 (J_i M_i^-1 (tau_i - h_i) + d_i - b_i) - K_i^-1 A_i pdd``
  [N, N m] (world axes, at the contact centre);
- handle ``(M_obj + sum A_i^T K_i^-1 A_i) pdd = sum A_i^T K_i^-1 (J_i M_i^-1 (tau_i - h_i) + d_i
  - b_i) - h_obj`` [m/s^2, rad/s^2];
- joints ``qdd_i = M_i^-1 (tau_i - h_i - J_i^T lambda_i)``.

The same equations as one linear system ``G(z, x) = 0`` in ``z = [pdd, qdd_l, qdd_r, lambda_l,
lambda_r]``: ``rnea_i(q, qd, qdd) - tau_i + J_i^T lambda_i = 0``, ``J_i qdd_i + d_i - b_i - A_i
pdd = 0``, ``M_obj pdd + h_obj - sum A_i^T lambda_i = 0``; ``G_z`` is symmetric,
``[[M_obj, 0, -A^T], [0, M, J^T], [-A, J, 0]]`` per arm.

The functions take the system (a `SpatialSystem`) as their first argument and return the
functions by name (`SpatialSystem.function` keeps them).
"""

from __future__ import annotations

import casadi as ca

from .arm import rotation_error
from .contact_frames import SIDES


def handle_kinematics_functions(system) -> dict[str, ca.Function]:
    """Numeric helpers: ``palm_targets(p)`` (both palms' ``R, c``) and
    ``handle_kinematics(p, pd)``: ``A_l, b_l, A_r, b_r, M(p), bias(p, pd)``;
    ``handle_motion(p, pd, pdd)``: the centre's twist ``[v_P; omega]`` and acceleration
    ``[a_P; alpha]`` (world axes), ``R`` and ``P``."""
    functions = {}
    p, pd = ca.SX.sym("p", system.dof), ca.SX.sym("pd", system.dof)
    pdd = ca.SX.sym("pdd", system.dof)
    twist = ca.mtimes(system.motion.twist_map(p), pd)
    acceleration = ca.mtimes(system.motion.twist_map(p), pdd) + ca.mtimes(ca.jacobian(twist, p), pd)
    functions["handle_motion"] = ca.Function(
        "handle_motion",
        [p, pd, pdd],
        [twist, acceleration, system.motion.rotation(p), system.motion.centre(p)],
    )
    targets, maps = [], []
    for side in SIDES:
        targets += list(system.palm_target(p, side))
        maps += list(system.contact_twist_map(p, side, pd))
    functions["palm_targets"] = ca.Function("palm_targets", [p], targets)
    functions["handle_kinematics"] = ca.Function(
        "handle_kinematics",
        [p, pd],
        [*maps, system.motion.mass_matrix(p), system.motion.bias(p, pd)],
        ["p", "pd"],
        ["A_left", "b_left", "A_right", "b_right", "M", "bias"],
    )
    return functions


def dynamics_functions(system) -> dict[str, ca.Function]:
    """``accelerations(x)``: ``pdd, qdd_l, qdd_r`` and both palms' world wrenches (module
    docstring); ``ode(x, u)``: ``xdot``; ``closure(x)`` / ``closure_pose(x)``: the pose (and
    velocity) errors of the palms on their active rows; ``palm_wrenches(x)``: the wrenches in
    palm axes; ``hold(x)``: `hold_residual`; ``grip_left/right(q, w)``: ``g(q) + J^T w``."""
    functions = {}
    x = ca.SX.sym("x", system.nx)
    p, q_l, q_r, pd, qd_l, qd_r, tau_l, tau_r = system.split(x)
    q = {"left": q_l, "right": q_r}
    qd = {"left": qd_l, "right": qd_r}
    tau = {"left": tau_l, "right": tau_r}
    lhs = system.motion.mass_matrix(p)
    rhs = -system.motion.bias(p, pd)
    per_arm = {}
    for side, arm in system.arms.items():
        rows = arm.active_rows
        mass_matrix, bias, drift6 = arm.dynamics_terms(q[side], qd[side])
        _, _, jacobian6 = arm.kinematics(q[side])
        jacobian, drift = jacobian6[rows, :], drift6[rows]
        a6, b6 = system.contact_twist_map(p, side, pd)
        a, b = a6[rows, :], b6[rows]
        solved = ca.solve(mass_matrix, ca.horzcat(tau[side] - bias, jacobian.T))
        free_acc, minv_jt = solved[:, 0], solved[:, 1:]
        k = ca.mtimes(jacobian, minv_jt)
        kinv = ca.solve(k, ca.horzcat(ca.mtimes(jacobian, free_acc) + drift - b, a))
        lambda0, kinv_a = kinv[:, 0], kinv[:, 1:]
        lhs = lhs + ca.mtimes(a.T, kinv_a)
        rhs = rhs + ca.mtimes(a.T, lambda0)
        per_arm[side] = (lambda0, kinv_a, free_acc, minv_jt, rows)
    pdd = ca.solve(lhs, rhs)
    qdd, wrenches = {}, {}
    for side, (lambda0, kinv_a, free_acc, minv_jt, _rows) in per_arm.items():
        lam = lambda0 - ca.mtimes(kinv_a, pdd)
        qdd[side] = free_acc - ca.mtimes(minv_jt, lam)
        wrenches[side] = world_wrench(system, side, lam)
    acceleration = ca.vertcat(pdd, qdd["left"], qdd["right"])
    functions["accelerations"] = ca.Function(
        "accelerations",
        [x],
        [pdd, qdd["left"], qdd["right"], wrenches["left"], wrenches["right"]],
        ["x"],
        ["pdd", "qdd_left", "qdd_right", "wrench_left", "wrench_right"],
    )
    u = ca.SX.sym("u", system.nu)
    n = system.positions
    xdot = ca.vertcat(x[n : 2 * n], acceleration, u)
    functions["ode"] = ca.Function("ode", [x, u], [xdot], ["x", "u"], ["xdot"])
    # closure (position and velocity, active rows) and the palm wrenches in palm axes
    closure = []
    for side, arm in system.arms.items():
        rows = arm.active_rows
        rotation, position, jacobian6 = arm.kinematics(q[side])
        rotation_d, centre_d = system.palm_target(p, side)
        pose_error = ca.vertcat(position - centre_d, rotation_error(rotation, rotation_d))
        a6, _ = system.contact_twist_map(p, side)
        velocity_error = ca.mtimes(jacobian6, qd[side]) - ca.mtimes(a6, pd)
        closure += [pose_error[rows], velocity_error[rows]]
    palm_wrench = palm_wrenches(system, p, wrenches)
    functions["closure"] = ca.Function("closure", [x], [ca.vertcat(*closure)])
    functions["closure_pose"] = ca.Function("closure_pose", [x], [ca.vertcat(*closure[::2])])
    functions["palm_wrenches"] = ca.Function(
        "palm_wrenches", [x], palm_wrench, ["x"], ["left", "right"]
    )
    functions["hold"] = ca.Function("hold", [x], [system.hold_residual(p, wrenches)])
    # static grip torques at rest for given palm wrenches (world axes): g(q) + J^T w
    grips = []
    for side, arm in system.arms.items():
        w = ca.SX.sym(f"w_{side}", 6)
        _, _, jacobian6 = arm.kinematics(q[side])
        gravity = arm.symbolic.rnea(q[side], ca.SX.zeros(arm.nq), ca.SX.zeros(arm.nq))
        grips.append(
            ca.Function(f"grip_{side}", [q[side], w], [gravity + ca.mtimes(jacobian6.T, w)])
        )
    functions["grip_left"], functions["grip_right"] = grips
    return functions


def world_wrench(system, side: str, lam):
    """The palm's world wrench (6) from its active rows ``lambda``; planar arms add the
    prescribed rows (`prescribed_wrench`)."""
    full = ca.SX(system.prescribed_wrench(side)) if system.planar else ca.SX.zeros(6, 1)
    for k, row in enumerate(system.arms[side].active_rows):
        full[row] = lam[k]
    return full


def palm_wrenches(system, p, world: dict) -> list:
    """World wrenches at the contact centres in each palm's axes (``R_d(p)^T``)."""
    out = []
    for side in SIDES:
        rotation_d, _ = system.palm_target(p, side)
        w = world[side]
        out.append(ca.vertcat(ca.mtimes(rotation_d.T, w[:3]), ca.mtimes(rotation_d.T, w[3:])))
    return out


def closed_chain_functions(system) -> dict[str, ca.Function]:
    """``closed_chain_terms(x) -> (G_z, G(0, x))``, ``closed_chain_jacobian(z, x) -> G_x`` and
    ``closed_chain_wrenches(x, z)``: the palm wrenches in palm axes and the hold residual, of
    the linear system ``G(z, x) = 0`` in ``z = [pdd, qdd_l, qdd_r, lambda_l, lambda_r]``
    (module docstring)."""
    functions = {}
    x = ca.SX.sym("x", system.nx)
    p, q_l, q_r, pd, qd_l, qd_r, tau_l, tau_r = system.split(x)
    nl, nr = system.sizes
    rows = {side: system.arms[side].active_rows for side in SIDES}
    d = system.dof
    z = ca.SX.sym("z", d + nl + nr + len(rows["left"]) + len(rows["right"]))
    pdd, qdd = z[:d], {"left": z[d : d + nl], "right": z[d + nl : d + nl + nr]}
    start = d + nl + nr
    lam = {
        "left": z[start : start + len(rows["left"])],
        "right": z[start + len(rows["left"]) :],
    }
    states = {"left": (q_l, qd_l, tau_l), "right": (q_r, qd_r, tau_r)}
    handle = ca.mtimes(system.motion.mass_matrix(p), pdd) + system.motion.bias(p, pd)
    arms, closures = [], []
    for side in SIDES:
        arm, active, (q, qd, tau) = system.arms[side], rows[side], states[side]
        _, _, jacobian6 = arm.kinematics(q)
        acceleration6 = arm.symbolic.frame_classical_acceleration(q, qd, qdd[side], arm.palm_id)
        a6, b6 = system.contact_twist_map(p, side, pd)
        jacobian, a = jacobian6[active, :], a6[active, :]
        arms.append(arm.symbolic.rnea(q, qd, qdd[side]) - tau + ca.mtimes(jacobian.T, lam[side]))
        closures.append(acceleration6[active] - b6[active] - ca.mtimes(a, pdd))
        handle = handle - ca.mtimes(a.T, lam[side])
    residual = ca.vertcat(handle, *arms, *closures)
    zero = ca.substitute(residual, z, ca.SX.zeros(z.shape))
    world = {side: world_wrench(system, side, lam[side]) for side in SIDES}
    functions["closed_chain_wrenches"] = ca.Function(
        "closed_chain_wrenches",
        [x, z],
        [*palm_wrenches(system, p, world), system.hold_residual(p, world)],
        ["x", "z"],
        ["left", "right", "hold"],
    )
    functions["closed_chain_terms"] = ca.Function(
        "closed_chain_terms", [x], [ca.jacobian(residual, z), zero], ["x"], ["G_z", "G_0"]
    )
    functions["closed_chain_jacobian"] = ca.Function(
        "closed_chain_jacobian", [z, x], [ca.jacobian(residual, x)], ["z", "x"], ["G_x"]
    )
    return functions


def ode_blocks(system) -> ca.Function:
    """``blocks(x)``: per arm ``M, h, J, d - b, A`` (active rows), then ``M_obj, h_obj``: the SX
    terms of which `ode_mx` assembles ``xdot``."""
    xs = ca.SX.sym("x", system.nx)
    p, q_l, q_r, pd, qd_l, qd_r, *_ = system.split(xs)
    outputs = []
    for side, q, qd in (("left", q_l, qd_l), ("right", q_r, qd_r)):
        arm = system.arms[side]
        rows = arm.active_rows
        mass_matrix, bias, drift6 = arm.dynamics_terms(q, qd)
        _, _, jacobian6 = arm.kinematics(q)
        a6, b6 = system.contact_twist_map(p, side, pd)
        b = b6[rows]
        outputs += [mass_matrix, bias, jacobian6[rows, :], drift6[rows] - b, a6[rows, :]]
    outputs += [system.motion.mass_matrix(p), system.motion.bias(p, pd)]
    return ca.Function("blocks", [xs], outputs)


def ode_mx(system, blocks: ca.Function, x, u):
    """The same ``xdot`` as the ``ode`` function for MX arguments, with the linear solves
    as MX linear-solver nodes: their derivatives reuse the factorisation, where the SX
    form expands ``M^-1`` symbolically (cheaper for long chains). ``blocks``: `ode_blocks`."""
    blocks = blocks(x)
    p, q_l, q_r, pd, qd_l, qd_r, tau_l, tau_r = system.split(x)
    lhs, rhs = blocks[10], -blocks[11]
    per_arm = []
    for k, tau in enumerate((tau_l, tau_r)):
        mass_matrix, bias, jacobian, drift, a = blocks[5 * k : 5 * k + 5]
        solved = ca.solve(mass_matrix, ca.horzcat(tau - bias, jacobian.T), "ldl")
        free_acc, minv_jt = solved[:, 0], solved[:, 1:]
        kmat = ca.mtimes(jacobian, minv_jt)
        kinv = ca.solve(kmat, ca.horzcat(ca.mtimes(jacobian, free_acc) + drift, a), "ldl")
        lambda0, kinv_a = kinv[:, 0], kinv[:, 1:]
        lhs = lhs + ca.mtimes(a.T, kinv_a)
        rhs = rhs + ca.mtimes(a.T, lambda0)
        per_arm.append((lambda0, kinv_a, free_acc, minv_jt))
    pdd = ca.solve(lhs, rhs)
    qdd = [f - ca.mtimes(m, l0 - ca.mtimes(ka, pdd)) for l0, ka, f, m in per_arm]
    n = system.positions
    return ca.vertcat(x[n : 2 * n], pdd, qdd[0], qdd[1], u)
