"""Pinocchio models evaluated with CasADi symbols.

The ``pin`` wheel on PyPI has no ``pinocchio.casadi``. This module evaluates a
`pinocchio.Model` with CasADi ``SX`` symbols by spatial algebra over the model's own
joints, placements and inertias (Featherstone's recursive Newton-Euler algorithm), in
Pinocchio's conventions:

- spatial motions and forces are 6-vectors ``[linear; angular]``;
- ``oMi`` is the placement of joint frame ``i`` in the world, ``liMi`` in its parent;
- frame Jacobians and accelerations are given in ``LOCAL_WORLD_ALIGNED`` (origin of the frame,
  axes of the world).

Supported joints: every 1-DoF revolute (``RX``, ``RY``, ``RZ``, ``RevoluteUnaligned``) and
prismatic (``PX``, ``PY``, ``PZ``, ``PrismaticUnaligned``) joint; fixed joints are frames.
Any other joint is a `ModelError` naming it.

With a `ParameterTable`, the model's numbers (joint placements, masses, centres of mass,
inertias, gravity, frame placements) enter the expressions as its symbols instead of constants,
so that one graph serves every model of the same structure (joint types, axes, tree); without
one they are constants.

It is used whatever Pinocchio install is present (also where ``pinocchio.casadi`` exists, on
conda-forge), so that one tested path computes every model; `tests/test_symbolic.py` checks it
against Pinocchio's numeric algorithms on every shipped model and on robots of
``example-robot-data``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import pinocchio as pin

from .errors import FrameNotFound, ModelError
from .parameters import ParameterTable

SUPPORTED_JOINTS = {
    "JointModelRX": "revolute",
    "JointModelRY": "revolute",
    "JointModelRZ": "revolute",
    "JointModelRevoluteUnaligned": "revolute",
    "JointModelPX": "prismatic",
    "JointModelPY": "prismatic",
    "JointModelPZ": "prismatic",
    "JointModelPrismaticUnaligned": "prismatic",
}


@dataclass(frozen=True)
class _JointTerms:
    """The numbers of one joint as graph terms (symbols of a `ParameterTable`, or constants)."""

    rotation: ca.SX
    translation: ca.SX
    mass: ca.SX
    lever: ca.SX
    inertia: ca.SX


@dataclass(frozen=True)
class _Joint:
    """What the recursion needs of one 1-DoF joint (constants are NumPy arrays)."""

    parent: int
    rotation_in_parent: np.ndarray  # R of the joint placement (at q = 0) in the parent joint
    translation_in_parent: np.ndarray
    kind: str  # "revolute" | "prismatic"
    axis: np.ndarray  # unit axis in the joint frame
    index_v: int
    mass: float
    lever: np.ndarray  # centre of mass in the joint frame [m]
    inertia_at_com: np.ndarray  # rotational inertia about the centre of mass [kg m^2]


def joint_kinds(model: pin.Model) -> list[str]:
    """Kind (``revolute`` or ``prismatic``) of each joint of ``model``, or a clear error."""
    kinds = []
    for j in range(1, model.njoints):
        joint = model.joints[j]
        kind = SUPPORTED_JOINTS.get(joint.shortname())
        if kind is None or joint.nq != 1 or joint.nv != 1:
            raise ModelError(
                f"model {model.name!r}: joint {model.names[j]!r} is of type "
                f"{joint.shortname()} (nq={joint.nq}, nv={joint.nv}); only 1-DoF revolute and "
                "prismatic joints are supported"
            )
        kinds.append(kind)
    return kinds


def _dm(array: np.ndarray) -> ca.DM:
    return ca.DM(np.asarray(array, dtype=float))


def _rotation_about_axis(axis: np.ndarray, angle: ca.SX) -> ca.SX:
    """Rotation by ``angle`` about unit ``axis``: ``I + sin(a) [u]x + (1 - cos(a)) [u]x^2``."""
    u = np.asarray(axis, dtype=float)
    skew = np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])
    return _dm(np.eye(3)) + ca.sin(angle) * _dm(skew) + (1 - ca.cos(angle)) * _dm(skew @ skew)


def _motion_act_inv(rotation, translation, linear, angular):
    """Express a motion given in the parent frame in the child frame (``M.actInv(m)``)."""
    angular_child = ca.mtimes(rotation.T, angular)
    linear_child = ca.mtimes(rotation.T, linear - ca.cross(translation, angular))
    return linear_child, angular_child


def _force_act(rotation, translation, force, torque):
    """Express a force given in the child frame in the parent frame (``M.act(f)``)."""
    force_parent = ca.mtimes(rotation, force)
    torque_parent = ca.mtimes(rotation, torque) + ca.cross(translation, force_parent)
    return force_parent, torque_parent


class SymbolicModel:
    """A `pinocchio.Model` whose algorithms take and return CasADi ``SX`` expressions.

    Only serial and tree models of 1-DoF joints are supported (see module docstring).
    ``nq == nv`` for them, so ``q``, ``v`` and ``a`` are all ``(nv, 1)`` column vectors.
    """

    def __init__(self, model: pin.Model, table: ParameterTable | None = None):
        kinds = joint_kinds(model)
        self.table = table
        data = model.createData()
        pin.forwardKinematics(model, data, pin.neutral(model))
        self.model = model
        self.nv = model.nv
        self._gravity = np.asarray(model.gravity.linear, dtype=float)
        self._joints: list[_Joint] = []
        for j, kind in zip(range(1, model.njoints), kinds):
            subspace = np.asarray(data.joints[j].S).reshape(6)
            axis = subspace[3:] if kind == "revolute" else subspace[:3]
            inertia = model.inertias[j]
            placement = model.jointPlacements[j]
            self._joints.append(
                _Joint(
                    parent=model.parents[j],
                    rotation_in_parent=np.array(placement.rotation),
                    translation_in_parent=np.array(placement.translation),
                    kind=kind,
                    axis=axis / np.linalg.norm(axis),
                    index_v=model.joints[j].idx_v,
                    mass=float(inertia.mass),
                    lever=np.array(inertia.lever),
                    inertia_at_com=np.array(inertia.inertia),
                )
            )
        # the numbers as graph terms: symbols of the table, or constants without one
        self._gravity_term = self._term("gravity", self._gravity, sparse=True)
        self._terms = []
        for j, joint in enumerate(self._joints, start=1):
            name = f"joint{j}"
            inertia = (
                self.table.add_symmetric(f"{name}_inertia", joint.inertia_at_com)
                if self.table is not None
                else _dm(joint.inertia_at_com)
            )
            self._terms.append(
                _JointTerms(
                    rotation=self._term(
                        f"{name}_rotation", joint.rotation_in_parent, rotation=True
                    ),
                    translation=self._term(f"{name}_translation", joint.translation_in_parent),
                    mass=self._term(f"{name}_mass", joint.mass, sparse=True),
                    lever=self._term(f"{name}_com", joint.lever, sparse=True),
                    inertia=inertia,
                )
            )
        self._frame_terms: dict[int, tuple] = {}

    def _term(self, name: str, value, sparse: bool = False, rotation: bool = False):
        """``value`` as a graph term: the table's symbols, or a constant without a table."""
        if self.table is None:
            return _dm(value)
        return self.table.add(name, value, sparse=sparse, rotation=rotation)

    def _frame(self, frame_id: int) -> tuple:
        """Placement ``(R, p)`` of a frame in its parent joint, as graph terms (made once)."""
        if frame_id not in self._frame_terms:
            placement = self.model.frames[frame_id].placement
            self._frame_terms[frame_id] = (
                self._term(f"frame{frame_id}_rotation", placement.rotation, rotation=True),
                self._term(f"frame{frame_id}_translation", placement.translation),
            )
        return self._frame_terms[frame_id]

    # -- kinematics ----------------------------------------------------------------------------

    def frame_id(self, name: str) -> int:
        """Index of frame ``name``; `FrameNotFound` lists the frames that exist."""
        if not self.model.existFrame(name):
            raise FrameNotFound(name, self.model.name, [f.name for f in self.model.frames])
        return self.model.getFrameId(name)

    def _joint_in_parent(self, joint: _Joint, q_j):
        """Placement ``liMi(q)`` of a joint frame in its parent: placement times joint motion."""
        terms = self._terms[next(k for k, other in enumerate(self._joints) if other is joint)]
        rotation_p, translation_p = terms.rotation, terms.translation
        if joint.kind == "revolute":
            return ca.mtimes(rotation_p, _rotation_about_axis(joint.axis, q_j)), translation_p
        return rotation_p, translation_p + ca.mtimes(rotation_p, _dm(joint.axis) * q_j)

    def joint_placements(self, q) -> list[tuple[ca.SX, ca.SX]]:
        """``oMi`` as ``(R, p)`` for every joint, index 0 being the universe."""
        placements = [(_dm(np.eye(3)), _dm(np.zeros(3)))]
        for joint in self._joints:
            rotation_l, translation_l = self._joint_in_parent(joint, q[joint.index_v])
            rotation_o, translation_o = placements[joint.parent]
            placements.append(
                (
                    ca.mtimes(rotation_o, rotation_l),
                    translation_o + ca.mtimes(rotation_o, translation_l),
                )
            )
        return placements

    def frame_placement(self, q, frame_id: int) -> tuple[ca.SX, ca.SX]:
        """``oMf`` of a frame as ``(R, p)``: rotation (3x3) and position [m] in the world."""
        frame = self.model.frames[frame_id]
        rotation_o, translation_o = self.joint_placements(q)[frame.parentJoint]
        rotation_f, translation_f = self._frame(frame_id)
        return (
            ca.mtimes(rotation_o, rotation_f),
            translation_o + ca.mtimes(rotation_o, translation_f),
        )

    def _support(self, joint_index: int) -> list[int]:
        """Joints (1-based) from the root to ``joint_index`` included."""
        support = []
        while joint_index > 0:
            support.append(joint_index)
            joint_index = self._joints[joint_index - 1].parent
        return support[::-1]

    def frame_jacobian(self, q, frame_id: int) -> ca.SX:
        """Frame Jacobian (6 x nv) in ``LOCAL_WORLD_ALIGNED``: ``[v_origin; omega]`` in world axes.

        Column ``j`` is the joint's motion subspace moved to the frame origin ``c``:
        ``omega_j = R_j s_w``, ``v_j = R_j s_v + omega_j x (c - o_j)``.
        """
        placements = self.joint_placements(q)
        frame = self.model.frames[frame_id]
        _, origin = self.frame_placement(q, frame_id)
        jacobian = ca.SX.zeros(6, self.nv)
        for j in self._support(frame.parentJoint):
            joint = self._joints[j - 1]
            rotation_j, origin_j = placements[j]
            axis_world = ca.mtimes(rotation_j, _dm(joint.axis))
            if joint.kind == "revolute":
                jacobian[:3, joint.index_v] = ca.cross(axis_world, origin - origin_j)
                jacobian[3:, joint.index_v] = axis_world
            else:
                jacobian[:3, joint.index_v] = axis_world
        return jacobian

    # -- dynamics ------------------------------------------------------------------------------

    def _forward_pass(self, q, v, a, with_gravity: bool):
        """Spatial velocity and acceleration of each joint, in its own frame."""
        zero = _dm(np.zeros(3))
        base_acceleration = -self._gravity_term if with_gravity else zero
        velocities = [(zero, zero)]
        accelerations = [(base_acceleration, zero)]
        transforms = [None]
        for joint in self._joints:
            rotation, translation = self._joint_in_parent(joint, q[joint.index_v])
            transforms.append((rotation, translation))
            axis = _dm(joint.axis)
            qd, qdd = v[joint.index_v], a[joint.index_v]
            if joint.kind == "revolute":
                s_linear, s_angular = _dm(np.zeros(3)), axis
            else:
                s_linear, s_angular = axis, _dm(np.zeros(3))
            v_linear, v_angular = _motion_act_inv(rotation, translation, *velocities[joint.parent])
            v_linear = v_linear + s_linear * qd
            v_angular = v_angular + s_angular * qd
            a_linear, a_angular = _motion_act_inv(
                rotation, translation, *accelerations[joint.parent]
            )
            # a_i = X a_parent + S qdd + v_i x (S qd), with (v, w) x (s_v, s_w) = (w x s_v + v x s_w, w x s_w)
            a_linear = a_linear + s_linear * qdd + ca.cross(v_angular, s_linear * qd)
            a_linear = a_linear + ca.cross(v_linear, s_angular * qd)
            a_angular = a_angular + s_angular * qdd + ca.cross(v_angular, s_angular * qd)
            velocities.append((v_linear, v_angular))
            accelerations.append((a_linear, a_angular))
        return transforms, velocities, accelerations

    def rnea(self, q, v, a) -> ca.SX:
        """Joint torques ``tau = M(q) a + C(q, v) v + g(q)`` [N m or N], gravity included."""
        transforms, velocities, accelerations = self._forward_pass(q, v, a, with_gravity=True)
        forces = [None] + [None] * len(self._joints)
        for i, terms in enumerate(self._terms, start=1):
            mass, lever, inertia_com = terms.mass, terms.lever, terms.inertia
            v_linear, v_angular = velocities[i]
            a_linear, a_angular = accelerations[i]
            # I * m: f = m (v - c x w), n = I_c w + c x f ; f_i = I a_i + v_i x* (I v_i)
            momentum_linear = mass * (v_linear - ca.cross(lever, v_angular))
            momentum_angular = ca.mtimes(inertia_com, v_angular) + ca.cross(lever, momentum_linear)
            inertial_linear = mass * (a_linear - ca.cross(lever, a_angular))
            inertial_angular = ca.mtimes(inertia_com, a_angular) + ca.cross(lever, inertial_linear)
            force = inertial_linear + ca.cross(v_angular, momentum_linear)
            torque = (
                inertial_angular
                + ca.cross(v_angular, momentum_angular)
                + ca.cross(v_linear, momentum_linear)
            )
            forces[i] = [force, torque]
        tau = ca.SX.zeros(self.nv, 1)
        for i in range(len(self._joints), 0, -1):
            joint = self._joints[i - 1]
            force, torque = forces[i]
            axis = _dm(joint.axis)
            projected = ca.dot(axis, torque) if joint.kind == "revolute" else ca.dot(axis, force)
            tau[joint.index_v] = projected
            if joint.parent > 0:
                rotation, translation = transforms[i]
                force_p, torque_p = _force_act(rotation, translation, force, torque)
                forces[joint.parent][0] = forces[joint.parent][0] + force_p
                forces[joint.parent][1] = forces[joint.parent][1] + torque_p
        return tau

    def mass_matrix(self, q) -> ca.SX:
        """Joint-space inertia ``M(q)`` (nv x nv, full and symmetric): ``d rnea / d a``."""
        a = ca.SX.sym("a", self.nv)
        return ca.jacobian(self.rnea(q, ca.SX.zeros(self.nv, 1), a), a)

    def nonlinear_effects(self, q, v) -> ca.SX:
        """Coriolis, centrifugal and gravity torques ``h(q, v) = C(q, v) v + g(q)``."""
        return self.rnea(q, v, ca.SX.zeros(self.nv, 1))

    def frame_classical_acceleration(self, q, v, a, frame_id: int) -> ca.SX:
        """Classical acceleration ``[a_origin; alpha]`` of a frame in ``LOCAL_WORLD_ALIGNED``.

        ``a_origin`` is the second time derivative of the frame origin [m/s^2], ``alpha`` the
        angular acceleration [rad/s^2], both in world axes; gravity is not included.
        """
        frame = self.model.frames[frame_id]
        _, velocities, accelerations = self._forward_pass(q, v, a, with_gravity=False)
        rotation_f, translation_f = self._frame(frame_id)
        v_linear, v_angular = _motion_act_inv(
            rotation_f, translation_f, *velocities[frame.parentJoint]
        )
        a_linear, a_angular = _motion_act_inv(
            rotation_f, translation_f, *accelerations[frame.parentJoint]
        )
        classical_linear = a_linear + ca.cross(v_angular, v_linear)
        rotation_world, _ = self.frame_placement(q, frame_id)
        return ca.vertcat(
            ca.mtimes(rotation_world, classical_linear), ca.mtimes(rotation_world, a_angular)
        )


def symbolic_model(model: pin.Model, table: ParameterTable | None = None) -> SymbolicModel:
    """A `SymbolicModel` of ``model`` (spatial algebra over its joints, in CasADi ``SX``); with
    ``table``, the model's numbers are its symbols."""
    return SymbolicModel(model, table)
