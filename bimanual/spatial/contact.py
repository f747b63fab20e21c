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
``tau_max = mu (a + b) f_x - |b f_y + mu m_y| - |a f_z + mu m_z|`` (their closed form, with
``X = a``, ``Y = b`` in our axes: their ``x, y, z`` are our ``y, z, x``; `pyramid_wrench_cone`).
**The cone the optimal control uses**: each corner's Coulomb cone is replaced by the pyramid
over the regular ``k``-gon inscribed in it with a vertex on the vertical (``k = 8``: every
friction direction keeps at least ``cos(pi/8) = 92.4 %`` of ``mu``, the pure vertical and pure
horizontal ones all of it). The wrench cone those ``4 k`` corner rays generate enters either in
span form, ``w = V l`` with ``l >= 0`` (`pyramid_rays`, ``contact="rays"``, the default), or in
face form ``C w >= 0``, found numerically (`polyhedral_wrench_cone`, ``contact="polyhedral"``:
Qhull through SciPy on the rays' section ``f_x = 1``; 108 rows for ``k = 8``).
For ``k = 4`` with the square's vertices on the diagonals (pyramids of ``mu / sqrt(2)``) that face
form is Caron et al.'s closed form, 16 rows (tests/test_spatial.py), which ``contact="closed-form"``
keeps: it loses up to 29 % of the friction, so a static hold needs ``fn >= sqrt(2) fz`` and the
default 10 N grip of the 0.85 kg handle fails it. Either way every admitted wrench lies in the
exact cone. Keeping the exact circular corner cones, with the corner forces as variables at each
node (``contact="corners"``), made IPOPT stall (measured on the human arms). The check
(`cone_certificate`) proves exact-cone membership of the wrench Pinocchio's numbers give.

**The planar model** keeps ``sqrt(ft^2 + fz^2) <= mu fn`` and ``|mz| <= a fn`` and leaves
``m_x``, ``m_y`` free. That set is the projection of the exact cone onto ``(fn, ft, fz, mz)``:
a uniform pressure in ``z`` split in ``y`` to put the centre of pressure at ``-mz / fn``, with the
same tangential ratio everywhere, reaches every such point (and the total tangential force of
any distribution is at most ``mu fn``, its centre of pressure on the palm). So the planar model
is the 3-D model whose palm moments ``m_x``, ``m_y`` are carried by the joints' bearings.
"""

from __future__ import annotations

import functools
import math

import casadi as ca
import numpy as np
from scipy.spatial import ConvexHull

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


def corner_cone_margins(corner_forces, mu: float, smoothing: float = SMOOTHING_N):
    """``mu n_k - sqrt(t_k1^2 + t_k2^2)`` for each corner [N] (NumPy or CasADi, 12-vector in);
    CasADi: ``sqrt(t^2 + smoothing^2)``, differentiable, a cone shrunk by ``smoothing``."""
    margins = []
    for k in range(4):
        n, t1, t2 = corner_forces[3 * k], corner_forces[3 * k + 1], corner_forces[3 * k + 2]
        if isinstance(corner_forces, np.ndarray):
            margins.append(mu * n - np.hypot(t1, t2))
        else:
            margins.append(mu * n - ca.sqrt(t1**2 + t2**2 + smoothing**2))
    return margins if isinstance(corner_forces, np.ndarray) else ca.vertcat(*margins)


def pyramid_wrench_cone(wrench_palm, mu: float, half_width: float, half_height: float):
    """Caron, Pham and Nakamura's closed form (16 linear rows, each ``>= 0``) of the wrench cone
    of the rectangle with friction pyramids ``|f_y|, |f_z| <= mu f_x`` at every point, in our
    axes (their ``x, y, z`` are our ``y, z, x``; ``X = a``, ``Y = b``):

    ``mu f_x -+ f_y``, ``mu f_x -+ f_z``, ``b f_x -+ m_y``, ``a f_x -+ m_z``, and for the
    four sign pairs ``(s1, s2)``: ``mu (a + b) f_x - m_x - s1 (b f_y + mu m_y) - s2 (a f_z + mu m_z)``
    and ``mu (a + b) f_x + m_x - s1 (b f_y - mu m_y) - s2 (a f_z - mu m_z)``.
    """
    fx, fy, fz, mx, my, mz = (wrench_palm[i] for i in range(6))
    a, b = half_width, half_height
    rows = [mu * fx - fy, mu * fx + fy, mu * fx - fz, mu * fx + fz]
    rows += [b * fx - my, b * fx + my, a * fx - mz, a * fx + mz]
    for s1 in (1.0, -1.0):
        for s2 in (1.0, -1.0):
            rows.append(mu * (a + b) * fx - mx - s1 * (b * fy + mu * my) - s2 * (a * fz + mu * mz))
            rows.append(mu * (a + b) * fx + mx - s1 * (b * fy - mu * my) - s2 * (a * fz - mu * mz))
    return ca.vertcat(*rows) if isinstance(fx, (ca.SX, ca.MX)) else np.array(rows)


def pyramid_rays(mu: float, half_width: float, half_height: float, facets: int = 8) -> np.ndarray:
    """``V`` (6 x 4 facets): the palm wrenches (palm axes, contact centre) of the unit rays
    ``(1, mu cos t_j, mu sin t_j)``, ``t_j = 2 pi j / facets``, at the four corners: the edges of
    the ``facets``-gon pyramids inscribed in the corners' Coulomb cones. The wrench cone of those
    pyramids is ``{V l : l >= 0}`` (its span form)."""
    if not (isinstance(facets, int) and facets >= 3):
        raise ValueError(f"facets must be an integer >= 3, got {facets!r}")
    g = corner_map(half_width, half_height)
    angles = 2 * np.pi * np.arange(facets) / facets
    rays = []
    for k in range(4):
        for angle in angles:
            force = np.zeros(12)
            force[3 * k : 3 * k + 3] = 1.0, mu * math.cos(angle), mu * math.sin(angle)
            rays.append(g @ force)
    return np.array(rays).T


@functools.lru_cache(maxsize=32)
def polyhedral_wrench_cone(
    mu: float, half_width: float, half_height: float, facets: int = 8
) -> np.ndarray:
    """The face form ``C`` (rows x 6, unit rows) of the rectangle's wrench cone with the regular
    ``facets``-gon pyramid inscribed in each corner's Coulomb cone (a vertex at angle 0, the palm's
    ``y``, and for ``facets`` divisible by 4 one on the vertical ``z``): ``w`` is in the cone iff
    ``C w >= 0`` (palm axes, at the contact centre).

    The cone is generated by the ``4 facets`` rays ``G_k (1, mu cos t_j, mu sin t_j)``; each has
    ``f_x = 1``, so the cone's section ``f_x = 1`` is the convex hull of the rays' other five
    components, whose facets ``e . y + d <= 0`` (Qhull) are the cone's faces
    ``-(d f_x + e . w_(2..6)) >= 0``. Qhull splits a face into simplices: rows equal to 1e-9 are
    merged.
    """
    section = pyramid_rays(mu, half_width, half_height, facets).T[:, 1:]  # f_x = 1 for every ray
    equations = ConvexHull(section).equations  # [e, d]: e . y + d <= 0 inside
    rows = -np.c_[equations[:, -1], equations[:, :-1]]
    rows /= np.linalg.norm(rows, axis=1, keepdims=True)
    kept: list[np.ndarray] = []
    for row in rows:
        if all(np.abs(row - other).max() > 1e-9 for other in kept):
            kept.append(row)
    return np.array(kept)


def closed_form_cone_matrix(mu: float, half_width: float, half_height: float) -> np.ndarray:
    """`pyramid_wrench_cone` as a matrix (16 x 6): its rows are linear in the wrench."""
    return np.array([pyramid_wrench_cone(e, mu, half_width, half_height) for e in np.eye(6)]).T


def wrench_cone_matrix(
    mu: float, half_width: float, half_height: float, contact: str = "rays", facets: int = 8
) -> np.ndarray:
    """The face form ``C`` (rows x 6, palm axes) of the cone a ``contact`` model admits:
    Caron et al.'s closed form with pyramids of ``mu / sqrt(2)`` (``"closed-form"``) or the
    ``facets``-gon pyramids' (``"rays"``, ``"polyhedral"``: one set, in span and in face form;
    also for ``"corners"``, whose exact circular cones contain it)."""
    if contact == "closed-form":
        return closed_form_cone_matrix(mu / math.sqrt(2), half_width, half_height)
    return polyhedral_wrench_cone(mu, half_width, half_height, facets)


def corner_cone_constraints(corner_forces, mu: float):
    """Smooth form of the corner cones for the optimiser (CasADi, 12-vector in): per corner
    ``mu^2 n^2 - t1^2 - t2^2 >= 0`` and ``n >= 0`` [N^2, N]; the same set as
    `corner_cone_margins` without the kink of the square root at ``t = 0``."""
    rows = []
    for k in range(4):
        n, t1, t2 = corner_forces[3 * k], corner_forces[3 * k + 1], corner_forces[3 * k + 2]
        rows += [mu**2 * n**2 - t1**2 - t2**2, n]
    return ca.vertcat(*rows)


def cone_certificate(wrench_palm: np.ndarray, mu: float, half_width: float, half_height: float):
    """Corner forces for a palm wrench and the cone margin they prove: `cone_certificates` of
    one wrench. Returns ``(margin [N], corner forces (12,))``."""
    margins, forces = cone_certificates(
        np.reshape(wrench_palm, (1, 6)), mu, half_width, half_height
    )
    return float(margins[0]), forces[0]


CERTIFICATE_SIDES = 32  # the regular polygon inscribed in each corner's friction circle


def _certificate_rows(mu: float) -> np.ndarray:
    """The polygon rows of one wrench's LP, ``e_j . t_k - mu cos(pi/32) n_k + s <= 0`` (128 x
    13: the 12 corner forces, then ``s``)."""
    sides = CERTIFICATE_SIDES
    angles = (np.arange(sides) + 0.5) * 2 * np.pi / sides
    rows = np.zeros((4 * sides, 13))
    for k in range(4):
        block = slice(k * sides, (k + 1) * sides)
        rows[block, 3 * k] = -mu * math.cos(math.pi / sides)
        rows[block, 3 * k + 1], rows[block, 3 * k + 2] = np.cos(angles), np.sin(angles)
        rows[block, 12] = 1.0
    return rows


def cone_certificates(wrenches: np.ndarray, mu: float, half_width: float, half_height: float):
    """Corner forces for each palm wrench (rows of ``wrenches``, m x 6) and the cone margins
    they prove.

    A linear program per wrench (SciPy's HiGHS, independent of the optimal control's graph):
    ``max s`` s.t. ``G f = w`` and, at each corner, ``t_k`` inside the regular 32-gon inscribed
    in the circle of radius ``mu n_k`` (vertices at multiples of 11.25 deg) by at least ``s``:
    ``e_j . t_k <= mu cos(pi/32) n_k - s`` for its 32 facet normals ``e_j``. The polygon lies
    inside the circle (at most 0.5 % short of it), so ``s >= 0`` proves the wrench is in the exact
    cone; it contains the inscribed square, so every wrench of the closed-form cone with pyramids of
    ``mu / sqrt(2)`` (`pyramid_wrench_cone`) passes. The m programs are independent, so they are
    solved as one (block-diagonal, maximising the sum of the ``s``: each block at its own
    optimum); if that one fails, each is solved alone. Returns ``(margins [N] (m,), corner
    forces (m x 12))`` with each margin ``min_k mu n_k - |t_k|`` of the forces found (``>= s``),
    ``-inf`` where the program has no solution.
    """
    w = np.atleast_2d(np.asarray(wrenches, dtype=float))
    g = corner_map(half_width, half_height)
    solved = _certificate_lp(w, g, mu, failed=np.nan if len(w) == 1 else None)
    if solved is None:  # each alone: only the wrenches without a solution fail
        solved = np.vstack([_certificate_lp(wk[None], g, mu, failed=np.nan) for wk in w])
    forces = solved + (w - solved @ g.T) @ np.linalg.pinv(g).T  # onto G f = w exactly
    margins = np.array([min(corner_cone_margins(f, mu)) for f in forces])
    failed = np.isnan(solved).any(axis=1)
    margins[failed], forces[failed] = -np.inf, 0.0
    return margins, forces


def _certificate_lp(w: np.ndarray, g: np.ndarray, mu: float, failed=None) -> np.ndarray | None:
    """The corner forces of `cone_certificates`' program for the wrenches ``w`` (m x 6) at once
    (m x 12); if HiGHS finds no optimum, ``None``, or forces of the value ``failed`` if given."""
    from scipy import sparse
    from scipy.optimize import linprog

    m = len(w)
    blocks = sparse.identity(m, format="csr")
    rows = _certificate_rows(mu)
    scale = np.maximum(1.0, np.abs(w[:, :3]).max(axis=1))
    result = linprog(
        c=np.tile(np.r_[np.zeros(12), -1.0], m),
        A_ub=sparse.kron(blocks, sparse.csr_matrix(rows), format="csr"),
        b_ub=np.zeros(m * len(rows)),
        A_eq=sparse.kron(blocks, sparse.csr_matrix(np.hstack([g, np.zeros((6, 1))])), format="csr"),
        b_eq=w.ravel(),
        bounds=np.repeat(np.c_[-100 * scale, 100 * scale], 13, axis=0),
        method="highs",
    )
    if result.status == 0:
        return result.x.reshape(m, 13)[:, :12]
    return None if failed is None else np.full((m, 12), failed)
