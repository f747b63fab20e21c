"""The contact wrench cone of a flat rectangular palm with Coulomb friction.

Palm frame (the docs' 3-D conventions): origin at the contact centre, ``x`` the inward normal,
``y`` and ``z`` in the contact plane (``z`` up while holding); the palm is the rectangle
``|y| <= a``, ``|z| <= b``. The wrench the palm exerts on the handle, at the contact centre in
palm axes, is ``w = [f_x, f_y, f_z, m_x, m_y, m_z]``: ``f_x = fn`` pushes into the handle,
``m_x`` is the torsion about the normal, ``m_y`` tilts the palm about its horizontal axis and
``m_z`` (the planar model's ``mz``) turns it about the vertical.

**The exact cone.** A pressure distribution on the rectangle whose every element obeys Coulomb's
law ``|f_t| <= mu f_n`` generates exactly the wrenches of four Coulomb cones at the corners
``r_k = (0, +-a, +-b)`` (the rectangle is the convex hull of its corners; Caron, Pham and
Nakamura, "Stability of surface contacts for humanoid robots", ICRA 2015, section III):

``w = sum_k G_k f_k``,  ``f_k = (n_k, t_k1, t_k2)``,  ``sqrt(t_k1^2 + t_k2^2) <= mu n_k``,

with ``G_k = [I; [r_k]_x]``: ``f = sum f_k``; ``m_x = sum (y_k t_k2 - z_k t_k1)``,
``m_y = sum z_k n_k``, ``m_z = -sum y_k n_k``. With the friction cones linearised to pyramids,
Caron et al. eliminate the ``f_k`` in closed form: ``|f_y|, |f_z| <= mu f_x``,
``|m_z| <= a f_x``, ``|m_y| <= b f_x`` and ``tau_min <= m_x <= tau_max`` with
``tau_min = -mu (a + b) f_x + |b f_y - mu m_y| + |a f_z - mu m_z|`` and
``tau_max = mu (a + b) f_x - |b f_y + mu m_y| - |a f_z + mu m_z|`` (their eq. (13) with
``X = a``, ``Y = b`` in our axes, up to the signs of the axis order). The optimal control keeps the
exact (circular) corner cones: the four corner forces are variables at each node, tied to the
palm wrench by ``w = G f``. The check (`cone_certificate`) re-solves that decomposition for the
wrench Pinocchio computes.

**The planar model** keeps ``sqrt(ft^2 + fz^2) <= mu fn`` and ``|mz| <= a fn`` and leaves
``m_x``, ``m_y`` free. That set is the projection of the exact cone onto ``(fn, ft, fz, mz)``:
a uniform pressure in ``z`` split in ``y`` to put the centre of pressure at ``-mz / fn``, with the
same tangential ratio everywhere, reaches every such point (and the total tangential force of
any distribution is at most ``mu fn``, its centre of pressure on the palm). So the planar model
is the 3-D model whose palm moments ``m_x``, ``m_y`` are carried by the joints' bearings.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

CORNER_SIGNS = ((1, 1), (1, -1), (-1, -1), (-1, 1))  # (y, z) signs of the four corners
SMOOTHING_N = 1e-9  # N: sqrt(t^2 + eps^2) keeps the cone constraint differentiable at t = 0


def corner_positions(half_width: float, half_height: float) -> np.ndarray:
    """The four corners ``(0, +-a, +-b)`` of the palm in the palm frame [m] (4 x 3)."""
    return np.array([[0.0, sy * half_width, sz * half_height] for sy, sz in CORNER_SIGNS])


def corner_map(half_width: float, half_height: float) -> np.ndarray:
    """``G`` (6 x 12): palm wrench ``[f; m]`` (palm axes) from the 4 stacked corner forces."""
    blocks = []
    for corner in corner_positions(half_width, half_height):
        skew = np.array(
            [[0, -corner[2], corner[1]], [corner[2], 0, -corner[0]], [-corner[1], corner[0], 0]]
        )
        blocks.append(np.vstack([np.eye(3), skew]))
    return np.hstack(blocks)


def corner_cone_margins(corner_forces, mu: float):
    """``mu n_k - sqrt(t_k1^2 + t_k2^2)`` for each corner [N] (NumPy or CasADi, 12-vector in)."""
    margins = []
    for k in range(4):
        n, t1, t2 = corner_forces[3 * k], corner_forces[3 * k + 1], corner_forces[3 * k + 2]
        if isinstance(corner_forces, np.ndarray):
            margins.append(mu * n - np.hypot(t1, t2))
        else:
            margins.append(mu * n - ca.sqrt(t1**2 + t2**2 + SMOOTHING_N**2))
    return margins if isinstance(corner_forces, np.ndarray) else ca.vertcat(*margins)


def cone_certificate(wrench_palm: np.ndarray, mu: float, half_width: float, half_height: float):
    """Corner forces for a palm wrench and the cone margin they prove.

    Solves ``max s`` s.t. ``G f = w``, ``mu n_k - |t_k| >= s`` (a small second-order cone
    program, by CasADi's IPOPT, independent of the optimal control's graph). Returns
    ``(margin [N], corner forces (12,))``: the wrench lies in the exact cone iff ``margin >= 0``.
    """
    g = corner_map(half_width, half_height)
    f, s = ca.SX.sym("f", 12), ca.SX.sym("s")
    cone = corner_cone_margins(f, mu) - s
    nlp = {"x": ca.vertcat(f, s), "f": -s + 1e-6 * ca.sumsqr(f), "g": ca.vertcat(ca.mtimes(g, f), cone)}
    solver = _certificate_solver(nlp, (mu, half_width, half_height))
    w = np.asarray(wrench_palm, dtype=float)
    start = np.linalg.lstsq(g, w, rcond=None)[0]
    result = solver(
        x0=np.r_[start, 0.0],
        lbg=np.r_[w, np.zeros(4)],
        ubg=np.r_[w, np.full(4, np.inf)],
        lbx=np.r_[np.full(12, -np.inf), -1e6],
        ubx=np.r_[np.full(12, np.inf), 1e6],
    )
    forces = np.array(result["x"]).ravel()[:12]
    residual = np.abs(g @ forces - w).max()
    margin = min(corner_cone_margins(forces, mu)) - 1e3 * residual
    return float(margin), forces


_SOLVERS: dict = {}


def _certificate_solver(nlp, key):
    if key not in _SOLVERS:
        _SOLVERS[key] = ca.nlpsol(
            "cone_certificate",
            "ipopt",
            nlp,
            {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.tol": 1e-10},
        )
    return _SOLVERS[key]
