"""The checks of a 3-D solution, by Pinocchio's numerics (`SpatialSolution.check`).

They do not use the CasADi graph of the optimal control; at every node they measure, with
Pinocchio:

- ``closure_position`` / ``closure_velocity``: the palm contact frame by
  ``pin.framesForwardKinematics`` (and its twist by ``pin.getFrameVelocity``) against the
  handle's contact frame, on the arm's active rows [m, rad; m/s, rad/s];
- ``equation_of_motion``: ``|pin.rnea(q, qd, qdd) + J^T w - tau|`` [N m], ``J`` by
  ``pin.getFrameJacobian``, with the solution's accelerations and palm wrenches ``w``;
- ``closure_acceleration``: ``pin.getFrameClassicalAcceleration`` against ``A pdd + b``;
- ``handle_dynamics``: in the plane ``M_obj pdd + c [v; 0] - sum A^T w``; free in SE(3),
  Pinocchio's RNEA of the handle as a free flyer (`motion.handle_model`) plus the drag
  ``c R^T v_P`` against the palms' wrenches about its centre, in its axes [N, N m] (``c`` the
  manipulandum's drag, `bimanual.handle.Handle.object_damping`);
- ``dynamics_residual``: the states re-integrated over each interval by SciPy's DOP853 with the
  closed-chain dynamics assembled from Pinocchio's ``crba``, ``nle`` and frame Jacobians, against
  the next node [state units];
- ``wrench_cone``: planar arms, ``mu fn - |(ft, fz)|`` and ``a fn - |mz|``; spatial arms, the
  margin of a corner-force certificate re-solved for the wrench (`cone_certificates`) [N];
- ``hold_level`` (spatial arms): vertical force and tilting moments of the palms on the handle
  minus its weight [N, N m];
- ``joint_limit_margin``, ``velocity_limit_margin``, ``torque_limit_margin``;
- ``boundary_error``: end poses, rest, and the end torques against the static grips.

Each is a `Check` against its tolerance in `TOLERANCES` (a lower bound for `LOWER_BOUNDS`).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from .. import grip_models
from ..checks import Check
from ..contact import contact_point_in_object, palm_wrench_components
from ..options import OcpOptions
from .contact import cone_certificates
from .contact_frames import SIDES

TOLERANCES = {
    "closure_position": 1e-6,
    "closure_velocity": 1e-6,
    "closure_acceleration": 1e-6,
    "equation_of_motion": 1e-6,
    "handle_dynamics": 1e-6,
    "dynamics_residual": 1e-6,
    "wrench_cone": -1e-6,
    "normal_force": -1e-6,
    "hold_level": 1e-6,
    # IPOPT relaxes bounds by 1e-8 relative (bound_relax_factor): a few 1e-8 rad at 3 rad
    "joint_limit_margin": -1e-7,
    "velocity_limit_margin": -1e-7,
    "torque_limit_margin": -1e-7,
    "boundary_error": 1e-6,
    "grip_margin": -1e-6,
}
LOWER_BOUNDS = {
    "grip_margin",
    "wrench_cone",
    "normal_force",
    "joint_limit_margin",
    "velocity_limit_margin",
    "torque_limit_margin",
}


def add_check(checks: dict[str, Check], name: str, value: float, detail: str = "") -> None:
    """``checks[name]``: ``value`` against ``TOLERANCES[name]``."""
    checks[name] = Check.of(name, value, TOLERANCES[name], name in LOWER_BOUNDS, detail)


def run_checks(solution, options: OcpOptions) -> dict[str, Check]:
    """Every check of the module docstring for ``solution`` (a `SpatialSolution`) and the
    resolved ``options``, added in order to ``solution.checks``, which is returned."""
    checks = solution.checks
    system = solution.system
    worst = {k: 0.0 for k in ("pos", "vel", "acc", "eom", "obj", "hold", "bound")}
    margins = {"joint": np.inf, "velocity": np.inf, "torque": np.inf}
    kinematics = system.function("handle_kinematics")
    if system.motion.name != "plane":  # the handle as a Pinocchio free flyer, and its data
        from .motion import handle_model

        model = handle_model(system.handle, system.gravity)
        handle = (model, model.createData())
    for k in range(solution.nodes + 1):
        a_l, b_l, a_r, b_r, mass, bias = (
            np.array(v) for v in kinematics(solution.p[k], solution.pd[k])
        )
        maps = {"left": (a_l, b_l.ravel()), "right": (a_r, b_r.ravel())}
        generalized = np.zeros(system.dof)
        world_sum = {}
        for side in SIDES:
            arm = system.arms[side]
            rows = arm.active_rows
            model, data = arm.model, arm.data
            q, qd, qdd = solution.q[side][k], solution.qd[side][k], solution.qdd[side][k]
            pin.forwardKinematics(model, data, q, qd, qdd)
            pin.updateFramePlacements(model, data)
            placement = data.oMf[arm.palm_id]
            target = system.palm_target_se3(solution.p[k], side)
            # the true rotation angle (pin.log3), not the OCP's rotation_error, which also
            # vanishes at half turns
            angle = pin.log3(target.rotation.T @ placement.rotation)
            pose_error = np.r_[placement.translation - target.translation, target.rotation @ angle][
                rows
            ]
            worst["pos"] = max(worst["pos"], np.abs(pose_error).max())
            frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            twist = pin.getFrameVelocity(model, data, arm.palm_id, frame).vector
            a6, drift = maps[side]
            worst["vel"] = max(worst["vel"], np.abs((twist - a6 @ solution.pd[k])[rows]).max())
            acc = pin.getFrameClassicalAcceleration(model, data, arm.palm_id, frame).vector
            worst["acc"] = max(
                worst["acc"], np.abs((acc - a6 @ solution.pdd[k] - drift)[rows]).max()
            )
            jacobian = arm.jacobian(q)
            w = solution.wrench_world[side][k]
            residual = pin.rnea(model, data, q, qd, qdd) + jacobian.T @ w - solution.tau[side][k]
            worst["eom"] = max(worst["eom"], np.abs(residual).max())
            generalized += a6.T @ w
            world_sum[side] = w
            margins["joint"] = min(
                margins["joint"], np.min(np.minimum(q - arm.lower, arm.upper - q))
            )
            vlim = np.where(arm.velocity_limit > 0, arm.velocity_limit, np.inf)
            margins["velocity"] = min(margins["velocity"], np.min(vlim - np.abs(qd)))
            elim = np.full(arm.nq, np.inf)
            if options.torque_limits:
                elim = np.where(arm.effort_limit > 0, arm.effort_limit, np.inf)
            if options.torque_limit is not None:
                elim = np.minimum(elim, options.torque_limit)
            margins["torque"] = min(margins["torque"], np.min(elim - np.abs(solution.tau[side][k])))
        if system.motion.name == "plane":
            drag = system.handle.object_damping * np.r_[solution.pd[k][:2], 0.0]
            residual = mass @ solution.pdd[k] + drag - generalized
        else:
            residual = free_handle_residual(solution, k, world_sum, handle)
        worst["obj"] = max(worst["obj"], np.abs(residual).max())
        if not system.planar and system.motion.name == "plane" and 0 < k < solution.nodes:
            hold = hold_error(system, solution.p[k], world_sum)
            worst["hold"] = max(worst["hold"], np.abs(hold).max())
    add_check(checks, "closure_position", worst["pos"])
    add_check(checks, "closure_velocity", worst["vel"])
    add_check(checks, "closure_acceleration", worst["acc"])
    add_check(checks, "equation_of_motion", worst["eom"])
    add_check(checks, "handle_dynamics", worst["obj"])
    add_check(checks, "dynamics_residual", dynamics_residual(solution))
    add_check(checks, "wrench_cone", cone_margin(solution))
    fn = np.minimum(solution.wrench["left"][:, 0], solution.wrench["right"][:, 0])
    add_check(
        checks, "normal_force", float(fn.min()) - options.fn_min, f"fn_min = {options.fn_min:g} N"
    )
    if not system.planar and system.motion.name == "plane":
        add_check(checks, "hold_level", worst["hold"])
    if options.joint_limits:
        add_check(checks, "joint_limit_margin", margins["joint"])
    if options.velocity_limits:
        add_check(checks, "velocity_limit_margin", margins["velocity"])
    if options.torque_limits or options.torque_limit is not None:
        add_check(checks, "torque_limit_margin", margins["torque"])
    add_check(checks, "boundary_error", boundary_error(solution))
    if options.grip != "coulomb":
        add_check(checks, "grip_margin", grip_margin(solution, options), options.grip)
    return checks


def grip_margin(solution, options: OcpOptions) -> float:
    """The least of the grip model's rows over the nodes [N] (`bimanual.grip_models`), from
    the palm wrenches and the handle's velocity in object axes (plane motion)."""
    system = solution.system
    palms = {}
    for side in SIDES:
        parts = palm_wrench_components(solution.wrench[side].T, side)
        palms[side] = (parts["fn"], parts["ft"], parts["fz"])
    velocity = grip_models.object_velocity(solution.p[:, 2], solution.pd[:, 0], solution.pd[:, 1])
    values = grip_models.values_of(options)
    return grip_models.grip_margin(
        options.grip, values, palms, system.mu, system.handle.mass, velocity
    )


def free_handle_residual(solution, k: int, world: dict[str, np.ndarray], handle) -> np.ndarray:
    """``pin.rnea`` of the handle as a free flyer (``handle``: `motion.handle_model` and its
    data) minus the palms' wrenches about ``P`` in the handle's axes, at node ``k`` [N, N m].
    The free flyer's
    velocity is ``[R^T v_P, R^T omega]`` and its acceleration
    ``[R^T a_P - (R^T omega) x (R^T v_P), R^T alpha]`` (Pinocchio's local spatial terms)."""
    system = solution.system
    p, pd, pdd = solution.p[k], solution.pd[k], solution.pdd[k]
    twist, acceleration, rotation, centre = system.function("handle_motion")(p, pd, pdd)
    twist, acceleration, centre = (np.array(v).ravel() for v in (twist, acceleration, centre))
    rotation = np.array(rotation)
    v_local = np.r_[rotation.T @ twist[:3], rotation.T @ twist[3:]]
    a_local = np.r_[
        rotation.T @ acceleration[:3] - np.cross(v_local[3:], v_local[:3]),
        rotation.T @ acceleration[3:],
    ]
    q = np.r_[centre, pin.Quaternion(rotation).coeffs()]
    needed = pin.rnea(*handle, q, v_local, a_local)
    needed[:3] += rotation.T @ (system.handle.object_damping * twist[:3])  # against the drag
    total = np.zeros(6)
    for side in SIDES:
        w = world[side]
        _, contact = system.palm_target(p, side)
        moment = w[3:] + np.cross(contact - centre, w[:3])
        total += np.r_[rotation.T @ w[:3], rotation.T @ moment]
    return needed - total


def cone_margin(solution) -> float:
    """The least wrench-cone margin of both palms over the nodes [N]: planar arms the smaller
    of ``mu fn - |(ft, fz)|`` and ``a fn - |mz|``, spatial arms `cone_certificates`'."""
    system = solution.system
    w = np.vstack([solution.wrench[side] for side in SIDES])
    a = system.handle.palm_half_width
    if system.planar:
        friction = system.mu * w[:, 0] - np.hypot(w[:, 1], w[:, 2])
        return float(min(friction.min(), (a * w[:, 0] - np.abs(w[:, 5])).min()))
    margins, _ = cone_certificates(w, system.mu, a, system.palm_half_height)
    return float(margins.min())


def boundary_error(solution) -> float:
    """Largest error of the end poses, rest (velocities) and end torques against the static
    grips ``pin.computeGeneralizedGravity + J^T w`` [m, rad, m/s, N m]."""
    embed = solution.system.motion.embed
    errors = [
        np.abs(solution.p[0] - embed(solution.task.start)).max(),
        np.abs(solution.p[-1] - embed(solution.task.goal)).max(),
        np.abs(solution.pd[[0, -1]]).max(),
    ]
    for k, wrenches in ((0, solution.wrenches_at_ends[0]), (-1, solution.wrenches_at_ends[1])):
        for j, side in enumerate(SIDES):
            arm = solution.system.arms[side]
            q = solution.q[side][k]
            errors.append(np.abs(solution.qd[side][k]).max())
            gravity = pin.computeGeneralizedGravity(arm.model, arm.data, q)
            grip = gravity + arm.jacobian(q).T @ wrenches[6 * j : 6 * j + 6]
            errors.append(np.abs(grip - solution.tau[side][k]).max())
    return float(max(errors))


def closed_chain_rhs(system, x, u) -> np.ndarray:
    """``xdot`` of the closed chain by Pinocchio (``crba``, ``nle``, Jacobian, drift), NumPy
    (the equations of `bimanual.spatial.closed_chain`)."""
    p, q_l, q_r, pd, qd_l, qd_r, *_ = system.split(x)
    q, qd = {"left": q_l, "right": q_r}, {"left": qd_l, "right": qd_r}
    tau = dict(zip(SIDES, system.split(x)[6:]))
    a_l, b_l, a_r, b_r, lhs, bias = (
        np.array(v) for v in system.function("handle_kinematics")(p, pd)
    )
    maps = {"left": (a_l, b_l.ravel()), "right": (a_r, b_r.ravel())}
    rhs = -bias.ravel()
    per = {}
    for side in SIDES:
        arm = system.arms[side]
        rows = arm.active_rows
        model, data = arm.model, arm.data
        mass = pin.crba(model, data, q[side])
        mass = np.triu(mass) + np.triu(mass, 1).T
        bias = pin.nle(model, data, q[side], qd[side])
        pin.forwardKinematics(model, data, q[side], qd[side], np.zeros(arm.nq))
        pin.updateFramePlacements(model, data)
        frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        drift = pin.getFrameClassicalAcceleration(model, data, arm.palm_id, frame).vector[rows]
        jacobian = arm.jacobian(q[side])[rows]
        a6, b6 = maps[side]
        a, b = a6[rows], b6[rows]
        free = np.linalg.solve(mass, tau[side] - bias)
        minv_jt = np.linalg.solve(mass, jacobian.T)
        k = jacobian @ minv_jt
        lambda0 = np.linalg.solve(k, jacobian @ free + drift - b)
        kinv_a = np.linalg.solve(k, a)
        lhs += a.T @ kinv_a
        rhs += a.T @ lambda0
        per[side] = (lambda0, kinv_a, free, minv_jt)
    pdd = np.linalg.solve(lhs, rhs)
    qdd = {}
    for side, (lambda0, kinv_a, free, minv_jt) in per.items():
        qdd[side] = free - minv_jt @ (lambda0 - kinv_a @ pdd)
    n = system.positions
    return np.r_[x[n : 2 * n], pdd, qdd["left"], qdd["right"], u]


REINTEGRATION_TOLERANCE = 1e-10
"""DOP853's ``rtol`` and ``atol`` in `dynamics_residual`. Against DOP853 at 1e-13, the end
states lie within 4e-14 on the human pair's 1-3 solve at N = 50 and within 2.6e-11 at N = 12
(the check's bound is 1e-6); at N = 50 each interval takes one step, 14 evaluations of the
dynamics (23 at 1e-11 on the human pair, 16 on the Panda pair)."""


def dynamics_residual(solution) -> float:
    """Largest defect after re-integrating each interval from its node (DOP853 at
    `REINTEGRATION_TOLERANCE`) with the Pinocchio dynamics of `closed_chain_rhs`."""
    states = solution.state_matrix()
    from scipy.integrate import solve_ivp  # here: importing it takes about half a second

    controls = np.hstack([solution.taudot["left"], solution.taudot["right"]])
    worst = 0.0
    for k in range(solution.nodes):
        result = solve_ivp(
            lambda _t, x, u=controls[k]: closed_chain_rhs(solution.system, x, u),
            (solution.t[k], solution.t[k + 1]),
            states[k],
            method="DOP853",
            rtol=REINTEGRATION_TOLERANCE,
            atol=REINTEGRATION_TOLERANCE,
        )
        worst = max(worst, float(np.abs(result.y[:, -1] - states[k + 1]).max()))
    return worst


def hold_error(system, p, wrenches: dict[str, np.ndarray]) -> np.ndarray:
    """Vertical force minus weight and tilting moments about ``P`` of both palms (NumPy)."""
    total = np.array([-system.weight, 0.0, 0.0])
    for side in SIDES:
        w = wrenches[side]
        lever = contact_point_in_object(side, system.handle.width)[0]
        r = np.array([lever * math.cos(p[2]), lever * math.sin(p[2]), 0.0])
        about_p = w[3:] + np.cross(r, w[:3])
        total += np.r_[w[2], about_p[:2]]
    return total
