"""The planar system's parameter vector ``theta`` and its CasADi functions.

Every number of a `BimanualSystem` is an entry of ``theta``: first `SYSTEM_PARAMETERS` (the
handle's mass [kg], ``I_zz`` [kg m^2], width ``w`` [m] and palm half-width ``a`` [m], the friction
coefficient ``mu``, gravity ``g`` [m/s^2], the left palm's weight share ``s``), then each arm's
own vector (`Arm.theta_values`). The `parametric` functions take ``theta`` as their last input
and hold only the system's structure, which `structure_key` hashes.

Per arm ``i``, with palm Jacobian ``J_i`` (world axes) and the shift ``T_i`` of the palm twist
to the object's centre ``P`` (lever ``r_i = -+ (w/2) e_x(phi)``):
``Gamma_i = T_i J_i`` (object velocity per joint rate), ``qd_i = Gamma_i^-1 pd`` and the drift
``a_i = T_i Jdot_i qd_i + phid^2 r_i`` [m/s^2, rad/s^2]. With
``Lambda_i = Gamma_i^-T M_i Gamma_i^-1`` and the object's inertia ``M_obj = diag(m, m, I_zz)``:

- ``motion``: ``pdd = (M_obj + sum Lambda_i)^-1 (sum (Gamma_i^-T (tau_i - h_i) + Lambda_i a_i)
  - c [v; 0])``, with the manipulandum's drag ``c`` [N s/m] on the velocity ``v`` of ``P``
  (object: ``M_obj pdd = F_left + F_right - c [v; 0]``), and
  ``F_i = Gamma_i^-T (tau_i - h_i) - Lambda_i (pdd - a_i)`` [N, N, N m], with the palm
  components of `bimanual.contact.palm_components`;
- ``inverse_dynamics``: ``tau_free_i = M_i Gamma_i^-1 (pdd - a_i) + h_i`` [N m] and
  ``Gamma_i^T``, so that ``tau_i = tau_free_i + Gamma_i^T F_i``;
- ``ik``: the joint angles of both arms for the object pose ``p = [x, y, phi]``.

The functions take the system (a `BimanualSystem`) as their first argument.
"""

from __future__ import annotations

import functools
import hashlib
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .contact import PALM_SIGN, palm_components, palm_yaw_in_object
from .parameters import bind

SIDES = ("left", "right")
# from the palm sign convention of contact.py: contact centre at P + offset (w/2) e_x(phi), and
# the palm frame's yaw relative to the object (its x axis the normal into the object)
CONTACT_OFFSETS = {side: -PALM_SIGN[side] for side in SIDES}
PALM_YAW_IN_OBJECT = {side: palm_yaw_in_object(side) for side in SIDES}
SYSTEM_PARAMETERS = (
    "mass",
    "inertia_zz",
    "width",
    "palm_half_width",
    "mu",
    "gravity",
    "weight_share",
    "object_damping",
)
"""The system's own entries of ``theta``, in order (handle [kg, kg m^2, m, m], mu, g [m/s^2],
the left palm's share of the weight, the manipulandum's drag ``c`` [N s/m]); the arms' entries
follow."""


def system_parameter(theta, name: str):
    """Entry ``name`` of `SYSTEM_PARAMETERS` in a parameter vector ``theta``."""
    return theta[SYSTEM_PARAMETERS.index(name)]


@dataclass(frozen=True)
class SystemFunctions:
    """CasADi functions of the system (SX inside, callable on SX, MX or numbers)."""

    ik: ca.Function  # p -> q_left, q_right  (each with a last input theta when parametric)
    motion: ca.Function  # p, pd, tau -> pdd, palm (9), wrench_left, wrench_right
    inverse_dynamics: ca.Function  # p, pd, pdd -> tau_free (6), GammaT_left, GammaT_right, ...


def palm_pose(p, side: str, width):
    """Pose ``[x, y, yaw]`` [m, m, rad] of palm ``side``'s frame for the object pose ``p``
    (SX or numbers) and handle width ``width`` [m]: contact centre ``P -+ (w/2) e_x(phi)``,
    yaw ``phi`` plus the palm's yaw in the object (`bimanual.contact.palm_yaw_in_object`)."""
    x, y, phi = p[0], p[1], p[2]
    offset = CONTACT_OFFSETS[side] * width / 2
    return ca.vertcat(
        x + offset * ca.cos(phi), y + offset * ca.sin(phi), phi + PALM_YAW_IN_OBJECT[side]
    )


@functools.cache
def _palm_pose_function(side: str) -> ca.Function:
    """`palm_pose` of ``side`` as a function ``(p, width) -> pose`` (one SX graph)."""
    p, width = ca.SX.sym("p", 3), ca.SX.sym("width")
    return ca.Function(f"palm_pose_{side}", [p, width], [palm_pose(p, side, width)])


def palm_poses(p: np.ndarray, side: str, width: float) -> np.ndarray:
    """`palm_pose` at many object poses at once: ``p`` ``n x 3`` -> ``n x 3`` [m, m, rad]
    (one call of the mapped function, where a loop over the poses calls CasADi ``n`` times)."""
    p = np.atleast_2d(np.asarray(p, dtype=float))
    return np.array(_palm_pose_function(side).map(p.shape[0])(p.T, width)).T


def theta_slices(arms: dict) -> dict[str, slice]:
    """Where each arm's entries lie in ``theta`` (after `SYSTEM_PARAMETERS`)."""
    start = len(SYSTEM_PARAMETERS)
    middle = start + len(arms["left"].theta_values)
    end = middle + len(arms["right"].theta_values)
    return {"left": slice(start, middle), "right": slice(middle, end)}


def theta_vector(system) -> np.ndarray:
    """A system's parameter vector: `SYSTEM_PARAMETERS`, then each arm's ``theta``."""
    handle = system.handle
    own = {
        "mass": handle.mass,
        "inertia_zz": handle.inertia_zz,
        "width": handle.width,
        "palm_half_width": handle.palm_half_width,
        "mu": system.mu,
        "gravity": system.gravity,
        "weight_share": system.weight_share,
        "object_damping": handle.object_damping,
    }
    return np.r_[
        [own[name] for name in SYSTEM_PARAMETERS],
        system.arms["left"].theta_values,
        system.arms["right"].theta_values,
    ]


def arm_closure_terms(system, side: str, p, pd, theta):
    """Closure quantities of one arm as SX expressions of ``p``, ``pd`` and ``theta``:
    ``q, qd, Gamma, Gamma^-1, M, h, a`` (module docstring)."""
    arm = system.arms[side]
    arm_theta = theta[theta_slices(system.arms)[side]]
    width = system_parameter(theta, "width")
    q = arm.ik_parametric(palm_pose(p, side, width), arm_theta)
    _, jacobian, *_ = arm.kinematics_parametric(q, arm_theta)
    lever = CONTACT_OFFSETS[side] * width / 2
    rx, ry = lever * ca.cos(p[2]), lever * ca.sin(p[2])
    # object twist from palm twist: Pd = cd + omega (ry, -rx)
    shift = ca.vertcat(ca.horzcat(1, 0, ry), ca.horzcat(0, 1, -rx), ca.horzcat(0, 0, 1))
    gamma = ca.mtimes(shift, jacobian)
    gamma_inv = ca.inv(gamma)
    qd = ca.mtimes(gamma_inv, pd)
    mass_matrix, bias, palm_drift = arm.dynamics_parametric(q, qd, arm_theta)
    omega = pd[2]
    drift = ca.mtimes(shift, palm_drift) + ca.vertcat(omega**2 * rx, omega**2 * ry, 0)
    return q, qd, gamma, gamma_inv, mass_matrix, bias, drift


def joint_accelerations(system, p, pd, pdd, theta):
    """Joint accelerations of both arms (left joints, then right) [rad/s^2 or m/s^2] for the
    object's ``p, pd, pdd``, as SX of them and ``theta``: ``qdd_i = Gamma_i^-1 (pdd - a_i)``."""
    accelerations = []
    for side in SIDES:
        _, _, _, gamma_inv, _, _, drift = arm_closure_terms(system, side, p, pd, theta)
        accelerations.append(ca.mtimes(gamma_inv, pdd - drift))
    return ca.vertcat(*accelerations)


def parametric_functions(system) -> SystemFunctions:
    """The ``ik``, ``motion`` and ``inverse_dynamics`` functions (module docstring) with
    ``theta`` as their last input."""
    p, pd, pdd = ca.SX.sym("p", 3), ca.SX.sym("pd", 3), ca.SX.sym("pdd", 3)
    tau = ca.SX.sym("tau", 6)
    theta = ca.SX.sym("theta", theta_vector(system).size)
    mass, inertia_zz = (system_parameter(theta, k) for k in ("mass", "inertia_zz"))
    width = system_parameter(theta, "width")
    mass_object = ca.diag(ca.vertcat(mass, mass, inertia_zz))
    terms = {side: arm_closure_terms(system, side, p, pd, theta) for side in SIDES}
    total_inertia = mass_object
    # the manipulandum's viscous drag -c v on the velocity v of P (none on the rotation)
    damping = system_parameter(theta, "object_damping")
    rhs = -damping * ca.vertcat(pd[0], pd[1], 0)
    parts = {}
    for k, side in enumerate(SIDES):
        q, qd, gamma, gamma_inv, mass_matrix, bias, drift = terms[side]
        lam = ca.mtimes([gamma_inv.T, mass_matrix, gamma_inv])
        free_wrench = ca.mtimes(gamma_inv.T, tau[3 * k : 3 * k + 3] - bias)
        parts[side] = (free_wrench, lam, drift)
        total_inertia = total_inertia + lam
        rhs = rhs + free_wrench + ca.mtimes(lam, drift)
    acceleration = ca.solve(total_inertia, rhs)
    wrenches = {
        side: parts[side][0] - ca.mtimes(parts[side][1], acceleration - parts[side][2])
        for side in SIDES
    }
    weight = mass * system_parameter(theta, "gravity")
    share = system_parameter(theta, "weight_share")
    palm = palm_components(
        wrenches["left"], wrenches["right"], p[2], width, share * weight, (1 - share) * weight
    )
    motion = ca.Function(
        "motion",
        [p, pd, tau, theta],
        [acceleration, palm, wrenches["left"], wrenches["right"]],
        ["p", "pd", "tau", "theta"],
        ["pdd", "palm", "wrench_left", "wrench_right"],
    )
    # inverse dynamics: tau_i = M_i qdd_i + h_i + Gamma_i^T F_i
    tau_free, gamma_t = [], []
    for side in SIDES:
        _, _, gamma, gamma_inv, mass_matrix, bias, drift = terms[side]
        qdd = ca.mtimes(gamma_inv, pdd - drift)
        tau_free.append(ca.mtimes(mass_matrix, qdd) + bias)
        gamma_t.append(gamma.T)
    inverse_dynamics = ca.Function(
        "inverse_dynamics",
        [p, pd, pdd, theta],
        [ca.vertcat(*tau_free), gamma_t[0], gamma_t[1]],
        ["p", "pd", "pdd", "theta"],
        ["tau_free", "gamma_t_left", "gamma_t_right"],
    )
    ik = ca.Function(
        "ik",
        [p, theta],
        [terms["left"][0], terms["right"][0]],
        ["p", "theta"],
        ["q_left", "q_right"],
    )
    return SystemFunctions(ik, motion, inverse_dynamics)


def structure_key(system) -> str:
    """Hash of what cannot be a parameter: the graph of the system's `parametric` functions and
    its arms' joint names (which name the joint-limit constraints)."""
    digest = hashlib.sha256()
    parametric = system.parametric
    for function in (parametric.ik, parametric.motion, parametric.inverse_dynamics):
        digest.update(function.serialize().encode())
    for side in SIDES:  # the joint names name the joint-limit constraints
        digest.update(" ".join(system.arms[side].model.names).encode())
    return digest.hexdigest()[:16]


def bound_functions(parametric: SystemFunctions, theta) -> SystemFunctions:
    """``parametric`` with its last input fixed to ``theta`` (`bimanual.parameters.bind`)."""
    return SystemFunctions(
        *(bind(f, theta) for f in (parametric.ik, parametric.motion, parametric.inverse_dynamics))
    )
