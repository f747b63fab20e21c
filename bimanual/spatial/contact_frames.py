"""Where the palms hold the handle, and how fast those places move (3-D model).

Palm ``i``'s contact frame at the handle pose ``p`` is ``T_obj(p) X_i``: centre
``c_i = P + R(p) [l_i, 0, 0]`` with the lever ``l_i = -+ w/2`` [m]
(`bimanual.contact.contact_point_in_object`) and axes ``R(p) R_z(psi_i)``, ``psi_i`` the palm's yaw
in the object (its x axis the inward normal). ``A_i(p)`` (6 x dof) maps the handle's velocity
``pd`` to the contact centre's twist ``[v_c; omega]`` (world axes) [m/s, rad/s], and
``b_i = (d A_i / dt) pd`` is its drift [m/s^2, rad/s^2]; in the plane
``b_i = -phid^2 (c_i - P)``.

The functions take the system (a `SpatialSystem`) as their first argument.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pinocchio as pin

from ..contact import contact_point_in_object, palm_yaw_in_object
from ..errors import InputError

SIDES = ("left", "right")


def _rz(angle):
    c, s = ca.cos(angle), ca.sin(angle)
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


def _rz_np(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def palm_target(system, p, side: str):
    """Contact frame ``(R, c)`` that palm ``side`` must reach at pose ``p`` (SX or numbers)."""
    lever = contact_point_in_object(side, system.handle.width)[0]
    numeric = isinstance(p, (np.ndarray, list, tuple))
    if numeric and system.motion.name == "plane":
        p = np.asarray(p, dtype=float)
        rotation = _rz_np(p[2])
        centre = np.array([p[0], p[1], 0.0]) + rotation @ np.array([lever, 0.0, 0.0])
        return _rz_np(p[2] + palm_yaw_in_object(side)), centre
    if numeric:
        p = np.asarray(p, dtype=float)
        if p.shape != (system.dof,):
            raise InputError(
                f"the handle free in SE(3) has the pose {system.motion.coordinates}, got "
                f"{p.shape[0] if p.ndim == 1 else p.shape} numbers (system.motion.embed "
                "turns a planar pose into one)"
            )
        targets = system.function("palm_targets")(p)
        rotation, centre = targets[:2] if side == "left" else targets[2:]
        return np.array(rotation), np.array(centre).ravel()
    if system.motion.name == "plane":
        rotation = _rz(p[2])
        centre = ca.vertcat(p[0], p[1], 0) + ca.mtimes(rotation, ca.DM([lever, 0.0, 0.0]))
        return _rz(p[2] + palm_yaw_in_object(side)), centre
    rotation = system.motion.rotation(p)
    centre = system.motion.centre(p) + ca.mtimes(rotation, ca.DM([lever, 0.0, 0.0]))
    return ca.mtimes(rotation, _rz(palm_yaw_in_object(side))), centre


def palm_target_se3(system, p, side: str) -> pin.SE3:
    """`palm_target` at a numeric pose as a Pinocchio ``SE3``."""
    rotation, centre = palm_target(system, np.asarray(p, dtype=float), side)
    return pin.SE3(rotation, centre)


def contact_twist_map(system, p, side: str, pd=None):
    """``A_i(p)`` (6 x dof): the contact centre's twist ``[v_c; omega] = A_i pd`` (world
    axes), and its drift ``b_i = (d A_i / dt) pd`` (given ``pd``; else None)."""
    lever = contact_point_in_object(side, system.handle.width)[0]
    if system.motion.name == "plane":
        rx, ry = lever * ca.cos(p[2]), lever * ca.sin(p[2])
        a = ca.vertcat(
            ca.horzcat(1, 0, -ry),
            ca.horzcat(0, 1, rx),
            ca.horzcat(0, 0, 0),
            ca.horzcat(0, 0, 0),
            ca.horzcat(0, 0, 0),
            ca.horzcat(0, 0, 1),
        )
        drift = None if pd is None else -(pd[2] ** 2) * ca.vertcat(rx, ry, 0, 0, 0, 0)
        return a, drift
    r = ca.mtimes(system.motion.rotation(p), ca.DM([lever, 0.0, 0.0]))
    transfer = ca.SX.eye(6)
    transfer[:3, 3:] = -ca.skew(r)
    a = ca.mtimes(transfer, system.motion.twist_map(p))
    drift = None if pd is None else ca.mtimes(ca.jacobian(ca.mtimes(a, pd), p), pd)
    return a, drift
