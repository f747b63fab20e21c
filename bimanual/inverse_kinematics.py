"""Inverse kinematics of a planar arm: palm pose ``c = [x, y, yaw]`` [m, m, rad] to joint angles.

Two methods, both plain CasADi expressions (so that the NLP of any chain can be compiled to C):

- closed form, for chains of three revolute joints about the vertical: with ``o1, o2, o3`` the
  shoulder, elbow and wrist joint centres, the wrist centre follows from the palm pose, the
  elbow from the triangle ``|o2 - o1| = L1``, ``|o3 - o2| = L2`` (law of cosines) on one elbow
  branch, and each joint angle from the turn of its link relative to ``q = 0``;
- Newton, for other chains: ``q_{k+1} = q_k - J(q_k)^-1 r(q_k)`` with
  ``r = [palm position - target, wrapped yaw error]``, unrolled for a fixed number of steps from
  the mid-range configuration (`newton_steps_needed`).

The numbers (link geometry, Newton start) are symbols of the arm's `ParameterTable`.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pinocchio as pin

MAX_NEWTON_STEPS = 30  # unrolled Newton steps of the IK of chains other than planar 3R, at most
NEWTON_SAMPLES = 200  # configurations tried to choose the number of steps a chain needs


def yaw_of(rotation) -> ca.SX:
    """Heading [rad] of a rotation matrix's x axis in the horizontal plane."""
    return ca.atan2(rotation[1, 0], rotation[0, 0])


def wrap(angle):
    """``angle`` [rad] wrapped to ``(-pi, pi]``."""
    return ca.atan2(ca.sin(angle), ca.cos(angle))


def _rotate(angle, vector2) -> ca.SX:
    c, s = ca.cos(angle), ca.sin(angle)
    return ca.vertcat(c * vector2[0] - s * vector2[1], s * vector2[0] + c * vector2[1])


def _cross2(a, b):
    return a[0] * b[1] - a[1] * b[0]


def is_planar_3r(model: pin.Model, kinds: list[str], palm_id: int) -> bool:
    """Three revolute joints in a chain, the palm on the last: the closed form applies."""
    if kinds != ["revolute"] * 3 or list(model.parents[1:]) != [0, 1, 2]:
        return False
    return model.frames[palm_id].parentJoint == 3


def zero_geometry(model: pin.Model, palm_id: int):
    """Joint centres ``o1, o2, o3`` [m], palm position [m] and yaw [rad] at ``q = 0``; the sign of
    each joint axis along +z."""
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.zeros(model.nv))
    origins = [np.array(data.oMi[j].translation[:2]) for j in (1, 2, 3)]
    palm = data.oMf[palm_id]
    yaw0 = math.atan2(palm.rotation[1, 0], palm.rotation[0, 0])
    signs = []
    for j in (1, 2, 3):
        axis_local = np.asarray(data.joints[j].S).reshape(6)[3:]
        signs.append(float(np.sign((data.oMi[j].rotation @ axis_local)[2])))
    return origins, np.array(palm.translation[:2]), yaw0, signs


def ik_geometry(parameters, zero) -> dict[str, ca.SX]:
    """The closed-form IK's link geometry at ``q = 0`` (``zero``: `zero_geometry`) as symbols
    added to ``parameters`` (a `ParameterTable`).

    ``shoulder`` ``o1``, link vectors ``upper = o2 - o1`` and ``lower = o3 - o2`` and their
    lengths ``L1, L2`` [m], ``wrist_from_palm = o3 - c`` [m] and the palm yaw ``yaw0`` [rad].
    """
    (o1, o2_0, o3_0), palm_0, yaw0, _ = zero
    add = parameters.add
    return {
        "shoulder": add("ik_shoulder", o1),
        "upper": add("ik_upper_link", o2_0 - o1),
        "lower": add("ik_lower_link", o3_0 - o2_0),
        "length_1": add("ik_length_1", np.linalg.norm(o2_0 - o1)),
        "length_2": add("ik_length_2", np.linalg.norm(o3_0 - o2_0)),
        "wrist_from_palm": add("ik_wrist_from_palm", o3_0 - palm_0),
        "yaw0": add("ik_palm_yaw", yaw0),
    }


def closed_form_ik(pose, branch: float, geometry: dict[str, ca.SX], signs: list[float]):
    """Joint angles [rad] of a planar 3R arm for a palm pose, on one elbow ``branch`` (+1 or -1)
    (module docstring; the numbers are the symbols of `ik_geometry`, ``signs`` the joint axes'
    signs along +z)."""
    o1, length_1, length_2 = geometry["shoulder"], geometry["length_1"], geometry["length_2"]
    turn = pose[2] - geometry["yaw0"]
    o3 = pose[:2] + _rotate(turn, geometry["wrist_from_palm"])
    reach = o3 - o1
    distance = ca.norm_2(reach)
    cos_angle = (length_1**2 + distance**2 - length_2**2) / (2 * length_1 * distance)
    direction = ca.atan2(reach[1], reach[0]) + branch * ca.acos(cos_angle)
    o2 = o1 + length_1 * ca.vertcat(ca.cos(direction), ca.sin(direction))
    u0, u = geometry["upper"], o2 - o1
    v0, v = geometry["lower"], o3 - o2
    turn_1 = ca.atan2(_cross2(u0, u), ca.dot(u0, u))
    turn_2 = ca.atan2(_cross2(v0, v), ca.dot(v0, v))
    return ca.vertcat(
        signs[0] * turn_1, signs[1] * wrap(turn_2 - turn_1), signs[2] * wrap(turn - turn_2)
    )


def reach_limits(zero) -> tuple[np.ndarray, float, float]:
    """Shoulder centre [m] and the min/max distance [m] from it to the wrist centre (planar 3R;
    ``zero``: `zero_geometry`)."""
    (o1, o2_0, o3_0), _, _, _ = zero
    length_1, length_2 = np.linalg.norm(o2_0 - o1), np.linalg.norm(o3_0 - o2_0)
    return o1, abs(length_1 - length_2), length_1 + length_2


def wrist_centre(zero, palm_pose: np.ndarray) -> np.ndarray:
    """World ``(x, y)`` [m] of the wrist joint centre for a palm pose (planar 3R)."""
    (_, _, o3_0), palm_0, yaw0, _ = zero
    turn = palm_pose[2] - yaw0
    rotation = np.array([[math.cos(turn), -math.sin(turn)], [math.sin(turn), math.cos(turn)]])
    return np.asarray(palm_pose[:2]) + rotation @ (o3_0 - palm_0)


def newton_residual(kinematics: ca.Function, q, pose):
    """Newton's residual ``r = [palm position - target, wrapped yaw error]`` [m, rad] and the
    planar palm Jacobian at ``q`` (``kinematics``: the arm's kinematics function)."""
    palm_pose, jacobian, *_ = kinematics(q)
    return ca.vertcat(palm_pose[:2] - pose[:2], wrap(palm_pose[2] - pose[2])), jacobian


def newton_steps_needed(
    kinematics: ca.Function, reference: np.ndarray, lower: np.ndarray, upper: np.ndarray
) -> int:
    """Newton steps that reach every sampled configuration's palm pose from ``reference`` (to
    1e-12), and half as many again (at least two) for the poses between the samples; at most
    `MAX_NEWTON_STEPS`.

    `NEWTON_SAMPLES` configurations drawn (seeded) inside the joint limits ``lower, upper``
    (within pi of ``reference`` for an unlimited joint).
    """
    nq = reference.size
    lower = np.where(np.isfinite(lower), lower, reference - math.pi)
    upper = np.where(np.isfinite(upper), upper, reference + math.pi)
    lower, upper = (
        np.maximum(lower, reference - math.pi),
        np.minimum(upper, reference + math.pi),
    )
    rng = np.random.default_rng(0)
    needed = 0
    for q_target in rng.uniform(lower, upper, (NEWTON_SAMPLES, nq)):
        target = np.array(kinematics(q_target)[0]).ravel()
        q = reference.copy()
        for step in range(1, MAX_NEWTON_STEPS + 1):
            residual, jacobian = (np.array(v) for v in newton_residual(kinematics, q, target))
            try:
                q = q - np.linalg.solve(jacobian, residual.ravel())
            except np.linalg.LinAlgError:
                break
            if np.abs(np.array(newton_residual(kinematics, q, target)[0])).max() < 1e-12:
                needed = max(needed, step)
                break
    return min(MAX_NEWTON_STEPS, needed + max(2, needed // 2))


def newton_ik(pose, steps: int, kinematics_symbolic: ca.Function, parameters, start: np.ndarray):
    """Joint angles for a palm pose by ``steps`` unrolled Newton steps (module docstring) from
    ``start``, added to ``parameters`` as ``ik_start``; ``kinematics_symbolic`` takes ``q`` and
    the table's symbols before the start."""
    theta = parameters.symbols  # the model's numbers (the start is added after them)
    q = parameters.add("ik_start", start)
    for _ in range(steps):
        palm_pose, jacobian, *_ = kinematics_symbolic(q, theta)
        residual = ca.vertcat(palm_pose[:2] - pose[:2], wrap(palm_pose[2] - pose[2]))
        q = q - ca.solve(jacobian, residual)
    return q
