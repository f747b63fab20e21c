"""How the handle moves: in the horizontal plane (3 DoF, the paper's) or freely in SE(3) (6 DoF).

The handle's coordinates ``p`` start with the planar pose ``[x, y, phi]`` in both cases, so that
paths, curvature and yaw read the same; the free handle adds its lift and tilts,
``p = [x, y, phi, z, pitch, roll]`` [m, rad], with the rotation
``R = Rz(phi) Ry(pitch) Rx(roll)`` (yaw, pitch, roll about the moving axes).

Each model gives, as CasADi SX expressions of ``p`` and ``pd = dp/dt``:

- ``rotation(p)``, ``centre(p)``: the object frame in the world;
- ``twist_map(p)``: ``A_P`` (6 x dof) with ``[v_P; omega] = A_P pd``, the velocity of the centre
  ``P`` and the angular velocity, world axes;
- ``mass_matrix(p)`` and ``bias(p, pd)``: the handle's Newton-Euler equation projected on its
  coordinates, ``M(p) pdd + bias(p, pd) = sum_i A_i^T lambda_i`` for the palm wrenches
  ``lambda_i`` (world axes, at the contact points ``c_i``, ``A_i = [[I, -[c_i - P]x], [0, I]] A_P``).

Both add the manipulandum's viscous drag ``-c v_P`` (``c = handle.object_damping`` [N s/m]) to
the forces on the handle: ``bias += A_P^T [c v_P; 0]`` (the linear velocity only).

**Plane**: ``M = diag(m, m, I_zz)``, ``bias = c [xd, yd, 0]``: the guide of the plane (planar arms: the
joints' bearings; spatial arms: the palms, by the optimal control's hold-level constraints)
carries the weight and the tilting moments.

**Free** (``"se3"``): with ``omega = E(p) pd``, ``I_w = R I_body R^T`` and ``a_P = L pdd``,
``M = A_P^T diag(m I_3, I_w) A_P`` and ``bias = A_P^T [m g e_z; I_w Ed pd + omega x I_w omega]``
(``Ed pd = d(E pd)/dp pd``): Newton's ``m a_P = F - m g e_z`` and Euler's
``I_w alpha + omega x I_w omega = sum moments about P``, multiplied by ``A_P^T`` (the principle
of virtual work). The check of a solution does not use these: it runs Pinocchio's RNEA on a
free-flyer model of the handle (`handle_model`).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin

from ..errors import InputError
from ..handle import Handle

MOTIONS = ("plane", "se3")


def _rz(angle):
    c, s = ca.cos(angle), ca.sin(angle)
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


def _ry(angle):
    c, s = ca.cos(angle), ca.sin(angle)
    return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))


def _rx(angle):
    c, s = ca.cos(angle), ca.sin(angle)
    return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))


class PlaneMotion:
    """The paper's handle: ``p = [x, y, phi]`` in the plane ``z = 0``."""

    name = "plane"
    dof = 3
    coordinates = ("x", "y", "phi")

    def __init__(self, handle: Handle, gravity: float):
        self.handle, self.gravity = handle, gravity

    def rotation(self, p):
        return _rz(p[2])

    def centre(self, p):
        return ca.vertcat(p[0], p[1], 0)

    def twist_map(self, p):
        a = ca.SX.zeros(6, 3)
        a[0, 0], a[1, 1], a[5, 2] = 1, 1, 1
        return a

    def mass_matrix(self, p):
        mass = self.handle.mass
        return ca.diag(ca.vertcat(mass, mass, self.handle.inertia_zz))

    def drag(self, p, pd):
        """``A_P^T [c v_P; 0]``: the manipulandum's drag on the coordinates (zero when c = 0)."""
        damping = self.handle.object_damping
        if not damping:
            return ca.SX.zeros(self.dof, 1)
        a = self.twist_map(p)
        velocity = ca.mtimes(a[:3, :], pd)
        return ca.mtimes(a[:3, :].T, damping * velocity)

    def bias(self, p, pd):
        return self.drag(p, pd)

    def embed(self, pose) -> np.ndarray:
        """The coordinates of a planar pose ``[x, y, phi]`` (a task's start or goal)."""
        return np.asarray(pose, dtype=float)


class FreeMotion(PlaneMotion):
    """The handle in SE(3): ``p = [x, y, phi, z, pitch, roll]``, gravity along ``-z``."""

    name = "se3"
    dof = 6
    coordinates = ("x", "y", "phi", "z", "pitch", "roll")

    def __init__(self, handle: Handle, gravity: float):
        super().__init__(handle, gravity)
        if handle.inertia_xx is None or handle.inertia_yy is None:
            raise InputError(
                f"object_motion 'se3' needs the handle's inertia_xx and inertia_yy "
                f"(handle {handle.name!r} gives only inertia_zz)"
            )

    def rotation(self, p):
        return ca.mtimes(ca.mtimes(_rz(p[2]), _ry(p[4])), _rx(p[5]))

    def centre(self, p):
        return ca.vertcat(p[0], p[1], p[3])

    def angular_map(self, p):
        """``E`` (3 x 6): ``omega = E pd``, columns ``e_z``, ``Rz e_y``, ``Rz Ry e_x`` on the
        rates of ``phi``, ``pitch``, ``roll``."""
        rz = _rz(p[2])
        e = ca.SX.zeros(3, 6)
        e[:, 2] = ca.DM([0, 0, 1])
        e[:, 4] = rz[:, 1]
        e[:, 5] = ca.mtimes(rz, _ry(p[4]))[:, 0]
        return e

    def twist_map(self, p):
        linear = ca.SX.zeros(3, 6)
        linear[0, 0], linear[1, 1], linear[2, 3] = 1, 1, 1
        return ca.vertcat(linear, self.angular_map(p))

    def world_inertia(self, p):
        h = self.handle
        body = ca.diag(ca.vertcat(h.inertia_xx, h.inertia_yy, h.inertia_zz))
        rotation = self.rotation(p)
        return ca.mtimes(ca.mtimes(rotation, body), rotation.T)

    def mass_matrix(self, p):
        a = self.twist_map(p)
        spatial = ca.diagcat(self.handle.mass * ca.SX.eye(3), self.world_inertia(p))
        return ca.mtimes(ca.mtimes(a.T, spatial), a)

    def bias(self, p, pd):
        omega = ca.mtimes(self.angular_map(p), pd)
        omega_drift = ca.mtimes(ca.jacobian(omega, p), pd)  # Ed pd
        inertia = self.world_inertia(p)
        euler = ca.mtimes(inertia, omega_drift) + ca.cross(omega, ca.mtimes(inertia, omega))
        newton = ca.vertcat(0, 0, self.handle.mass * self.gravity)
        return ca.mtimes(self.twist_map(p).T, ca.vertcat(newton, euler)) + self.drag(p, pd)

    def embed(self, pose) -> np.ndarray:
        return np.r_[np.asarray(pose, dtype=float), 0.0, 0.0, 0.0]


def motion(name: str, handle: Handle, gravity: float) -> PlaneMotion:
    """The handle's motion model ``name`` (`MOTIONS`)."""
    if name not in MOTIONS:
        raise InputError(f"object_motion must be one of {MOTIONS}, got {name!r}")
    return (PlaneMotion if name == "plane" else FreeMotion)(handle, gravity)


def handle_model(handle: Handle, gravity: float) -> pin.Model:
    """The handle as a Pinocchio free flyer (one body, its inertia about ``P``), for checks."""
    model = pin.Model()
    model.gravity.linear = np.array([0.0, 0.0, -gravity])
    joint = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "handle")
    inertia = np.diag([handle.inertia_xx, handle.inertia_yy, handle.inertia_zz])
    model.appendBodyToJoint(
        joint, pin.Inertia(handle.mass, np.zeros(3), inertia), pin.SE3.Identity()
    )
    return model
