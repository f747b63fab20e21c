"""The initial guess of the 3-D optimal control: the minimum-jerk path through inverse
kinematics, the end grips' torques blended along it, the contact variables decomposed; or a
previous solution resampled (a warm start)."""

from __future__ import annotations

import numpy as np

from ..errors import InputError, UnreachablePoseError
from ..task import Task
from .problem import SpatialProblem, ray_matrix
from .system import SIDES, SpatialSystem


def end_wrenches(system: SpatialSystem, task: Task) -> tuple[np.ndarray, np.ndarray]:
    """World wrenches (left, right stacked, 12) of the end grips of an at-rest task."""
    out = []
    for k, pose in enumerate((task.start, task.goal)):
        values = [getattr(task, key)[k] for key in ("fint", "shear", "twist")]
        wrenches = system.end_wrenches(pose, *values)
        out.append(np.r_[wrenches["left"], wrenches["right"]])
    return out[0], out[1]


def initial_guess(system: SpatialSystem, problem: SpatialProblem, task: Task):
    """IK along the minimum-jerk path (each node from the previous one, by `SpatialArm.ik`'s
    projections: the human pair's guess at N = 50 in 0.19 s, 1.33 s with IPOPT's two NLPs at
    every node), joint rates from the palm twist (least-norm), static grip torques of the end
    wrenches blended along the path, torque rates by finite differences, corner forces by
    least-norm decomposition."""
    nx, nu, n = problem.layout
    times = np.linspace(0.0, task.duration, n + 1)
    planar_p, planar_pd, _ = task.minimum_jerk(times)
    p = np.array([system.motion.embed(row) for row in planar_p])  # level, at z = 0
    pd = np.array([system.motion.embed(row) for row in planar_pd])
    kinematics = system.function("handle_kinematics")
    s = times / task.duration
    w_start, w_goal = end_wrenches(system, task)
    states = np.zeros((nx, n + 1))
    corners = np.zeros((problem.corners, n - 1))
    q_prev = {side: None for side in SIDES}
    grip = {side: system.function(f"grip_{side}") for side in SIDES}
    g_map = ray_matrix(system, problem.options) if problem.options.contact == "rays" else None
    g_map = system.corner_map() if g_map is None else g_map
    size = problem.corners // 2
    for k in range(n + 1):
        q, qd, tau = {}, {}, {}
        wrench = (1 - s[k]) * w_start + s[k] * w_goal
        contact_maps = kinematics(p[k], pd[k])  # A_left, b_left, A_right, b_right, ...
        for j, side in enumerate(SIDES):
            arm = system.arms[side]
            try:
                q[side] = arm.ik(
                    system.palm_target_se3(p[k], side),
                    q_prev[side],
                    f"the handle at ({p[k][0]:.3f}, {p[k][1]:.3f}, {p[k][2]:.3f}) "
                    f"(t = {times[k]:.2f} s of the minimum-jerk path)",
                )
            except UnreachablePoseError:
                raise
            q_prev[side] = q[side]
            jacobian = arm.jacobian(q[side])[arm.active_rows]
            a6 = np.array(contact_maps[2 * j])
            twist = (a6 @ pd[k])[arm.active_rows]
            qd[side] = np.linalg.lstsq(jacobian, twist, rcond=None)[0]
            w = wrench[6 * j : 6 * j + 6]
            tau[side] = np.array(grip[side](q[side], w)).ravel()
            if problem.corners and 0 < k < n:
                rotation, _ = system.palm_target(p[k], side)
                w_palm = np.r_[rotation.T @ w[:3], rotation.T @ w[3:]]
                corners[size * j : size * (j + 1), k - 1] = _decompose(g_map, w_palm, problem)
        states[:, k] = np.r_[
            p[k], q["left"], q["right"], pd[k], qd["left"], qd["right"], tau["left"], tau["right"]
        ]
    tau_rows = np.arange(nx)[2 * system.positions :]
    controls = np.gradient(states[tau_rows], times, axis=1)[:, :n]
    return states, controls, corners


def _decompose(g_map: np.ndarray, w_palm: np.ndarray, problem: SpatialProblem) -> np.ndarray:
    """Contact variables for a palm wrench: least-norm corner forces, or non-negative ray
    weights (SciPy's NNLS, the residual left to IPOPT when the guess is outside the cone)."""
    if problem.options.contact != "rays":
        return np.linalg.lstsq(g_map, w_palm, rcond=None)[0]
    from scipy.optimize import nnls

    return nnls(g_map, w_palm)[0]


def null_directions(system: SpatialSystem, states: np.ndarray) -> np.ndarray:
    """Each redundant arm's null-space direction of ``J`` at the guess's goal configuration
    (zeros for the others); any direction not orthogonal to the true one serves."""
    parts = system.split(states[:, -1])
    out = []
    for side, q in (("left", parts[1]), ("right", parts[2])):
        arm = system.arms[side]
        if arm.redundancy:
            out.append(np.linalg.svd(arm.jacobian(q)[arm.active_rows])[2][-1])
        else:
            out.append(np.zeros(arm.nq))
    return np.concatenate(out)


def resampled_guess(previous, problem: SpatialProblem, task: Task, states: np.ndarray):
    """States, controls and contact variables of a previous solution at this problem's nodes,
    over normalised time (the torque rates scaled by the ratio of the durations)."""
    nx, nu, n = problem.layout
    if previous.system.nx != nx or previous.corner_forces.shape[1] != problem.corners:
        raise InputError(
            "warm_start is a solution of another system or contact model: give one of this "
            "system and options"
        )
    s_old = previous.t / previous.t[-1]
    s_new = np.linspace(0.0, 1.0, n + 1)

    def resample(values: np.ndarray, at: np.ndarray, where: np.ndarray) -> np.ndarray:
        return np.column_stack([np.interp(at, where, values[:, j]) for j in range(values.shape[1])])

    old_states = previous.state_matrix()
    new_states = resample(old_states, s_new, s_old).T
    rates = np.hstack([previous.taudot["left"], previous.taudot["right"]])
    scale = previous.t[-1] / task.duration
    controls = (resample(rates, s_new[:-1], s_old[: len(rates)]) * scale).T
    corners = np.zeros((problem.corners, n - 1))
    if problem.corners:
        corners = resample(previous.corner_forces, s_new[1:-1], s_old[1:-1]).T
    return new_states, controls, corners
