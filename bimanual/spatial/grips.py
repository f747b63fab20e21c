"""The wrenches with which the palms hold the handle (3-D model), world axes, at the contact
centres ``[f; m]`` [N, N m]:

- `prescribed_wrench`: the rows a planar arm does not carry (its joints' bearings do): the
  vertical force ``f_z`` of its weight share, ``s m g`` (left) and ``(1 - s) m g`` (right);
- `hold_residual`: ``[sum f_z - m g, sum (m_P)_x, sum (m_P)_y]``, zero when spatial palms hold
  the handle level by themselves (moments about the handle centre ``P``);
- `end_wrenches`: both palms holding the handle at rest, the planar internal components plus
  the weight shared by ``s`` and the tilting moments that keep the handle level.

The functions take the system (a `SpatialSystem`) as their first argument.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from ..contact import PALM_SIGN, contact_point_in_object, internal_palm_components
from .contact_frames import SIDES


def prescribed_wrench(system, side: str) -> np.ndarray:
    """World wrench rows not carried by a planar arm: ``f_z`` = its weight share [N]."""
    share = system.weight_share if side == "left" else 1 - system.weight_share
    wrench = np.zeros(6)
    wrench[2] = share * system.weight
    return wrench


def hold_residual(system, p, wrenches):
    """``[sum f_z - m g, sum (m_P)_x, sum (m_P)_y]`` [N, N m]: zero when the palms hold the
    handle level by themselves (moments about the handle centre ``P``). None (0 rows) for the
    free handle, whose dynamics carries its weight."""
    if system.motion.name != "plane":
        return ca.SX(0, 1)
    total_fz, moment = -system.weight, ca.SX.zeros(2, 1)
    for side in SIDES:
        w = wrenches[side]
        lever = contact_point_in_object(side, system.handle.width)[0]
        r = ca.vertcat(lever * ca.cos(p[2]), lever * ca.sin(p[2]), 0)
        about_p = w[3:] + ca.cross(r, w[:3])
        total_fz = total_fz + w[2]
        moment = moment + about_p[:2]
    return ca.vertcat(total_fz, moment)


def end_wrenches(system, p, fint: float, shear: float, twist: float) -> dict[str, np.ndarray]:
    """World wrenches [N, N m] of both palms holding the handle at rest at ``p``: the planar
    internal components (`internal_palm_components`: squeeze ``fint`` [N], shear [N], twist
    [N m]), the weight shared by ``weight_share`` and the tilting moments that keep the handle
    level."""
    p = np.asarray(p, dtype=float)
    phi = p[2]
    ex = np.array([math.cos(phi), math.sin(phi), 0.0])
    ey = np.array([-math.sin(phi), math.cos(phi), 0.0])
    ez = np.array([0.0, 0.0, 1.0])
    palms = dict(zip(SIDES, internal_palm_components(fint, shear, twist, system.handle.width)))
    shares = {"left": system.weight_share, "right": 1 - system.weight_share}
    # palms' vertical forces at -+ (w/2) e_x turn the handle about e_y by (w/2)(fz_l - fz_r)
    unbalanced = system.handle.width / 2 * (shares["left"] - shares["right"]) * system.weight
    out = {}
    for side in SIDES:
        fn, ft, mz = palms[side]
        force = PALM_SIGN[side] * fn * ex + ft * ey + shares[side] * system.weight * ez
        moment = mz * ez - (unbalanced / 2) * ey
        out[side] = np.r_[force, moment]
    return out
