"""The palm contact model: palm force components, friction cones and centre-of-pressure limits.

Each arm ``i`` exerts on the object a generalised force ``F_i = [f_x, f_y, m]`` (world axes,
moment about the handle centre ``P``). In the palm's terms (conventions of the docs' concepts/contact page):

- ``fn = f . n_i``, normal, positive when pushing into the object (``n_left = e_x(phi)``,
  ``n_right = -e_x(phi)``);
- ``ft = f . e_y(phi)``, tangential in the plane, along the object's y axis for both palms;
- ``fz``, vertical, the palm's share of the weight (``fz_left = s m g``,
  ``fz_right = (1 - s) m g``);
- ``mz = m - (r_i x f)_z``, moment about the vertical through the contact centre, where
  ``r_i = -+ (w/2) e_x(phi)`` is the contact centre relative to ``P``.

The interaction force is ``fint = fn_left + fn_right``. The internal components are
``fint`` (squeeze), ``shear = ft_left - ft_right`` and ``twist = mz_left - mz_right``.

Coulomb friction (exact cone): ``sqrt(ft^2 + fz^2) <= mu fn``; centre of pressure on the palm:
``|mz| <= a fn``. Margins are ``mu fn - sqrt(ft^2 + fz^2)`` [N] and ``a fn - |mz|`` [N m].
The functions here accept NumPy arrays and CasADi expressions alike.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import casadi as ca
import numpy as np

PALM_COLUMNS = (
    "fn_left",
    "ft_left",
    "fz_left",
    "mz_left",
    "fn_right",
    "ft_right",
    "fz_right",
    "mz_right",
    "fint",
)
PALM_INDEX = {name: index for index, name in enumerate(PALM_COLUMNS)}
"""Position of each palm column in the 9-vector ``palm`` (``palm[PALM_INDEX["fint"]]``)."""


FRICTION_SMOOTHING_N2 = 1e-12
"""[N^2] under the square root of the friction cone in the optimisers,
``mu fn - sqrt(ft^2 + fz^2 + eps)``: differentiable where the shear vanishes, 1e-6 N at most
off the exact cone (the checks measure the exact one)."""

PALM_SIGN = {"left": 1.0, "right": -1.0}
"""The palm sign convention, the one place it is written: palm ``i``'s inward normal is
``n_i = PALM_SIGN[i] e_x(phi)``, its contact centre ``P - PALM_SIGN[i] (w/2) e_x(phi)``, its frame
(and its F/T sensor's) the object frame turned by `palm_yaw_in_object` (0 or pi), so that a
vector with components ``(a, b)`` in the palm frame is ``PALM_SIGN[i] (a, b)`` in the object
frame. contact, system, distribution and the experiment's sensor conversions all use it."""


def palm_yaw_in_object(side: str) -> float:
    """Yaw of palm ``side``'s frame (x along its inward normal) relative to the object frame."""
    return 0.0 if PALM_SIGN[side] > 0 else math.pi


def contact_point_in_object(side: str, width: float) -> np.ndarray:
    """Contact centre of palm ``side`` in the object frame: ``(-PALM_SIGN (w/2), 0)`` [m]."""
    return np.array([-PALM_SIGN[side] * width / 2, 0.0])


def wrench_map(phi, width: float, side: str) -> np.ndarray:
    """``W_i(phi)`` (``... x 3 x 3``): ``[f_x, f_y, m_P] = W_i [fn, ft, mz]`` in world axes.

    With ``s = PALM_SIGN[side]``: ``f = s fn e_x + ft e_y`` and, the contact centre lying at
    ``r = -s (w/2) e_x`` from ``P``, ``m_P = mz + (r x f)_z = mz - s (w/2) ft``.
    """
    phi = np.asarray(phi, dtype=float)
    sign, c, s = PALM_SIGN[side], np.cos(phi), np.sin(phi)
    w = np.zeros((*phi.shape, 3, 3))
    w[..., 0, 0], w[..., 0, 1] = sign * c, -s
    w[..., 1, 0], w[..., 1, 1] = sign * s, c
    w[..., 2, 1], w[..., 2, 2] = -sign * width / 2, 1.0
    return w


def palm_components(wrench_left, wrench_right, phi, width, fz_left, fz_right):
    """The 9 palm columns ``fn, ft, fz, mz`` (left, right) and ``fint`` from the two wrenches.

    The inverse of `wrench_map`: ``fn = s f . e_x``, ``ft = f . e_y``, ``mz = m_P - (r x f)_z``.

    Args:
        wrench_left: ``[f_x, f_y, m_P]`` exerted by the left arm on the object [N, N m].
        wrench_right: the same for the right arm.
        phi: object orientation [rad].
        width: palm distance ``w`` [m].
        fz_left: vertical force carried by the left palm [N].
        fz_right: vertical force carried by the right palm [N].
    """
    ex = ca.vertcat(ca.cos(phi), ca.sin(phi))
    ey = ca.vertcat(-ca.sin(phi), ca.cos(phi))
    out = []
    for side, wrench, fz in (("left", wrench_left, fz_left), ("right", wrench_right, fz_right)):
        sign = PALM_SIGN[side]
        force = wrench[:2]
        lever = -sign * (width / 2) * ex  # contact centre relative to P
        moment_of_force = lever[0] * force[1] - lever[1] * force[0]
        out += [sign * ca.dot(force, ex), ca.dot(force, ey), fz, wrench[2] - moment_of_force]
    out.append(out[0] + out[4])
    return ca.vertcat(*out)


def palm_wrench_components(palm_wrench, side: str) -> dict:
    """``fn, ft, fz, mz`` of the planar model, and ``torsion``, ``tilt``, from a palm's 6-D
    wrench on the handle in palm axes ``[f_x (= fn), f_y, f_z, m_x, m_y, m_z]`` (3-D model).

    The palm's y axis is the object's for the left palm and its opposite for the right one
    (`PALM_SIGN`), so ``ft = PALM_SIGN[side] f_y`` is along the object's y axis for both, as
    in `palm_components`. Works on CasADi symbols and on NumPy rows alike.
    """
    return {
        "fn": palm_wrench[0],
        "ft": PALM_SIGN[side] * palm_wrench[1],
        "fz": palm_wrench[2],
        "mz": palm_wrench[5],
        "torsion": palm_wrench[3],
        "tilt": palm_wrench[4],
    }


def wrench_from_palm(fn, ft, mz, phi, width, side: str) -> np.ndarray:
    """Generalised force ``[f_x, f_y, m_P]`` of a palm from its components (`wrench_map`)."""
    return wrench_map(phi, width, side) @ np.array([fn, ft, mz], dtype=float)


def internal_palm_components(fint: float, shear: float, twist: float, width: float):
    """Palm components ``(fn, ft, mz)`` of each palm for a purely internal (zero net) force.

    With zero net force and moment about ``P``: ``fn_l = fn_r = fint / 2``,
    ``ft_l = -ft_r = shear / 2`` and ``mz_l + mz_r = (w / 2) shear``, ``mz_l - mz_r = twist``.
    """
    moment_sum = width / 2 * shear
    left = (fint / 2, shear / 2, (moment_sum + twist) / 2)
    right = (fint / 2, -shear / 2, (moment_sum - twist) / 2)
    return left, right


def friction_margin(fn, ft, fz, mu):
    """``mu fn - sqrt(ft^2 + fz^2)`` [N]: positive inside the exact Coulomb cone."""
    return mu * fn - (ft**2 + fz**2) ** 0.5


def cop_margin(fn, mz, half_width):
    """``a fn - |mz|`` [N m]: positive when the centre of pressure lies on the palm."""
    return half_width * fn - abs(mz)


@dataclass
class ContactForces:
    """Palm forces along a trajectory (or at one instant), named as the ``solution.csv`` columns.

    Each field is a NumPy array of the same shape (one value per instant). ``mu`` and
    ``palm_half_width`` give the friction and centre-of-pressure margins.
    """

    fn_left: np.ndarray
    ft_left: np.ndarray
    fz_left: np.ndarray
    mz_left: np.ndarray
    fn_right: np.ndarray
    ft_right: np.ndarray
    fz_right: np.ndarray
    mz_right: np.ndarray
    fint: np.ndarray
    mu: float
    palm_half_width: float

    @classmethod
    def from_columns(cls, matrix, mu: float, palm_half_width: float) -> ContactForces:
        """From an array whose last axis holds the 9 `PALM_COLUMNS` in order."""
        matrix = np.asarray(matrix, dtype=float)
        columns = {name: matrix[..., i] for i, name in enumerate(PALM_COLUMNS)}
        return cls(**columns, mu=mu, palm_half_width=palm_half_width)

    def columns(self) -> dict[str, np.ndarray]:
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name in PALM_COLUMNS}

    @property
    def slip_limit_left(self) -> np.ndarray:
        """Normal force [N] below which the left palm slips: ``sqrt(ft^2 + fz^2) / mu``."""
        return np.hypot(self.ft_left, self.fz_left) / self.mu

    @property
    def slip_limit_right(self) -> np.ndarray:
        """Normal force [N] below which the right palm slips: ``sqrt(ft^2 + fz^2) / mu``."""
        return np.hypot(self.ft_right, self.fz_right) / self.mu

    @property
    def friction_margin_left(self) -> np.ndarray:
        return friction_margin(self.fn_left, self.ft_left, self.fz_left, self.mu)

    @property
    def friction_margin_right(self) -> np.ndarray:
        return friction_margin(self.fn_right, self.ft_right, self.fz_right, self.mu)

    @property
    def cop_margin_left(self) -> np.ndarray:
        return cop_margin(self.fn_left, self.mz_left, self.palm_half_width)

    @property
    def cop_margin_right(self) -> np.ndarray:
        return cop_margin(self.fn_right, self.mz_right, self.palm_half_width)

    @property
    def min_friction_margin(self) -> float:
        """Smallest friction margin of both palms over all instants [N]."""
        return float(min(np.min(self.friction_margin_left), np.min(self.friction_margin_right)))

    @property
    def min_normal_force(self) -> float:
        return float(min(np.min(self.fn_left), np.min(self.fn_right)))

    @property
    def min_cop_margin(self) -> float:
        return float(min(np.min(self.cop_margin_left), np.min(self.cop_margin_right)))

    @property
    def shear(self) -> np.ndarray:
        return self.ft_left - self.ft_right

    @property
    def twist(self) -> np.ndarray:
        return self.mz_left - self.mz_right
