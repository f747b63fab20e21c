"""Joint torques that grip the handle, and the least squeeze that holds it (planar model).

A grip is the torques ``tau_i = M_i qdd_i + h_i + Gamma_i^T F_i`` [N m] of both arms for a state
``(p, pd, pdd)`` of the object, with ``qdd_i = Gamma_i^-1 (pdd - a_i)`` (`bimanual.system_functions`)
and palm wrenches ``F_i`` [N, N, N m] made of

- an internal part with squeeze ``fint`` [N], shear ``ft_left - ft_right`` [N] and twist
  ``mz_left - mz_right`` [N m] (`bimanual.contact.internal_palm_components`), and
- an accelerating part with zero internal components whose sum is ``M_obj pdd + c [v; 0]``
  (`accelerating_wrenches`; ``c`` the manipulandum's drag [N s/m], ``v`` the velocity of ``P``).

The static grip is the case ``pd = pdd = 0``. The functions take the system (a
`BimanualSystem`) as their first argument; its methods check the inputs first.
"""

from __future__ import annotations

import math

import numpy as np

from .contact import internal_palm_components, wrench_from_palm, wrench_map
from .system_functions import SIDES, palm_poses


def grip_torques(system, p, pd, pdd, fint: float, shear: float, twist: float) -> np.ndarray:
    """Joint torques (left 1..n, right 1..n) [N m] at one instant (module docstring), for
    checked inputs ``p, pd, pdd`` (arrays of 3) inside the arms' reach."""
    width = system.handle.width
    components = internal_palm_components(fint, shear, twist, width)
    tau_free, gamma_t_left, gamma_t_right = (
        np.array(v) for v in system.functions.inverse_dynamics(p, pd, pdd)
    )
    wrenches = [wrench_from_palm(*components[k], p[2], width, side) for k, side in enumerate(SIDES)]
    if np.any(pdd != 0) or (system.handle.object_damping and np.any(pd[:2] != 0)):
        accelerating = accelerating_wrenches(system.handle, p[2], pdd, pd)
        wrenches = [w + a for w, a in zip(wrenches, accelerating)]
    return tau_free.ravel() + np.concatenate(
        [gamma_t_left @ wrenches[0], gamma_t_right @ wrenches[1]]
    )


def grip_torques_at_instants(system, p, pd, pdd, fint, shear, twist) -> np.ndarray | None:
    """`grip_torques` at many instants at once (``n x 3`` states, ``n`` internal forces):
    ``n x 6`` torques [N m], or ``None`` when a pose is out of reach or passes a joint limit."""
    p, pd, pdd = (np.atleast_2d(np.asarray(v, dtype=float)) for v in (p, pd, pdd))
    n = p.shape[0]
    q_left, q_right = (np.array(v).T for v in system.functions.ik.map(n)(p.T))
    for side, q in (("left", q_left), ("right", q_right)):
        arm = system.arms[side]
        if not np.all(np.isfinite(q)):
            return None
        if np.any(q < arm.lower - 1e-9) or np.any(q > arm.upper + 1e-9):
            return None
        achieved = np.array(arm.kinematics.map(n)(q.T)[0]).T
        wanted = palm_poses(p, side, system.handle.width)
        yaw_error = np.remainder(achieved[:, 2] - wanted[:, 2] + np.pi, 2 * np.pi) - np.pi
        if np.abs(achieved[:, :2] - wanted[:, :2]).max() > 1e-7 or np.abs(yaw_error).max() > 1e-7:
            return None
    tau_free, gamma_t_left, gamma_t_right = (
        np.array(v) for v in system.functions.inverse_dynamics.map(n)(p.T, pd.T, pdd.T)
    )
    width = system.handle.width
    components = internal_palm_components(
        np.asarray(fint, dtype=float),
        np.asarray(shear, dtype=float),
        np.asarray(twist, dtype=float),
        width,
    )
    torques = [tau_free.T[:, :3], tau_free.T[:, 3:]]
    for k, (side, gamma_t) in enumerate((("left", gamma_t_left), ("right", gamma_t_right))):
        wrench = np.einsum(
            "nij,nj->ni", wrench_map(p[:, 2], width, side), np.column_stack(components[k])
        )
        if np.any(pdd != 0) or (system.handle.object_damping and np.any(pd[:, :2] != 0)):
            wrench = wrench + np.array(
                [accelerating_wrenches(system.handle, p[i, 2], pdd[i], pd[i])[k] for i in range(n)]
            )
        blocks = gamma_t.reshape(3, n, 3).transpose(1, 0, 2)  # n x 3 x 3: Gamma_i^T by instant
        torques[k] = torques[k] + np.einsum("nij,nj->ni", blocks, wrench)
    return np.hstack(torques)


def accelerating_wrenches(handle, phi: float, pdd: np.ndarray, pd=None) -> list[np.ndarray]:
    """Palm wrenches [N, N, N m] (left, right) with zero squeeze, shear and twist that sum to
    ``M_obj pdd + c [v; 0]``, ``M_obj = diag(m, m, I_zz)`` and drag ``c`` [N s/m] of ``handle``,
    at object angle ``phi`` [rad] and velocity ``pd`` (``v = pd[:2]``; none: at rest)."""
    width = handle.width
    columns = []  # wrench of both palms per unit palm component (fn, ft, mz) left, right
    for side in SIDES:
        for unit in np.eye(3):
            columns.append((side, wrench_from_palm(*unit, phi, width, side)))
    net = np.column_stack([w for _, w in columns])  # 3 x 6: sum of both wrenches
    internal = np.array(
        [[1, 0, 0, 1, 0, 0], [0, 1, 0, 0, -1, 0], [0, 0, 1, 0, 0, -1]], dtype=float
    )  # fint, shear, twist
    mass = np.array([handle.mass, handle.mass, handle.inertia_zz])
    force = mass * np.asarray(pdd, dtype=float)
    if pd is not None and handle.object_damping:
        force = force + handle.object_damping * np.r_[pd[0], pd[1], 0.0]
    components = np.linalg.solve(np.vstack([net, internal]), np.r_[force, np.zeros(3)])
    return [net[:, :3] @ components[:3], net[:, 3:] @ components[3:]]


def minimum_interaction_force(
    mu: float, handle, fz: tuple[float, float], shear: float = 0.0, twist: float = 0.0
) -> float:
    """Smallest ``fint`` [N] whose static grip keeps both palms inside their friction cones
    (coefficient ``mu``) and their centres of pressure on the palms (half-width ``a`` of
    ``handle``), with vertical palm forces ``fz`` [N] (left, right).

    With the internal components of `internal_palm_components` (``fn = fint / 2``,
    ``ft = -+ shear / 2``, ``mz = ((w / 2) shear +- twist) / 2``): friction needs
    ``fint >= 2 sqrt(ft^2 + fz^2) / mu``, the centre of pressure ``fint >= 2 |mz| / a``.
    """
    if mu == 0:
        return math.inf
    left, right = internal_palm_components(0.0, shear, twist, handle.width)
    needed = []
    for fz_side, (_, ft, mz) in zip(fz, (left, right)):
        needed.append(2 * math.hypot(ft, fz_side) / mu)
        needed.append(2 * abs(mz) / handle.palm_half_width)
    return max(needed)
