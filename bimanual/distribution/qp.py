"""The QPs of every instant, assembled in a few vectorised operations (see the package docstring):
the equality of the object's motion, the friction facets, ``fn_min``, the centre of pressure and
the joint torque limits, and the objectives."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..choices import OBJECTIVES, Objective
from ..contact import wrench_map
from ..errors import InputError, UnreachablePoseError
from ..system import BimanualSystem
from .trajectory import Trajectory

REGULARIZATION = 1e-7
BIG = 1e20
MAX_FACETS = 1024  # a 1024-facet polygon is within 5e-6 mu fn of the exact cone


def friction_facets(k: int) -> np.ndarray:
    """Angles ``a_j`` of the facet normals in the ``(ft, fz)`` plane."""
    return math.pi / 2 + (2 * np.arange(k) + 1) * math.pi / k


@dataclass
class QPData:
    """The QPs of all instants: ``min 1/2 z'Hz + g'z, A z = b, l <= C z <= u``."""

    H: np.ndarray  # (n, 6, 6)
    g: np.ndarray  # (n, 6)
    A: np.ndarray  # (n, 3, 6)
    b: np.ndarray  # (n, 3)
    C: np.ndarray  # (n, m, 6)
    l: np.ndarray  # (n, m)  # noqa: E741 (ProxSuite's name)
    u: np.ndarray  # (n, m)
    tau_free: np.ndarray  # (n, 6)
    torque_map: np.ndarray  # (n, 6, 6): tau = tau_free + torque_map z
    friction_rows: np.ndarray  # indices of the facet rows in C
    constant_rows: int  # the first rows of C, l, u are the same at every instant


def wrench_maps(phi: np.ndarray, width: float) -> tuple[np.ndarray, np.ndarray]:
    """``W_left``, ``W_right`` (n x 3 x 3): ``[fx, fy, m_P] = W_i [fn, ft, mz]`` (`wrench_map`)."""
    return wrench_map(phi, width, "left"), wrench_map(phi, width, "right")


def inequality_rows(system: BimanualSystem, facets: int, fn_min: float, cop_limit: bool):
    """Rows ``l <= C z <= u`` of friction facets, normal force bound and centre of pressure."""
    mu, a = system.mu, system.handle.palm_half_width
    rows, lower, upper, friction = [], [], [], []
    angles = friction_facets(facets)
    for block, fz in zip((0, 3), system.fz):
        for angle in angles:
            if fz >= 0 and math.sin(angle) < -1e-12:
                continue  # implied by its mirror image across the ft axis, since fz >= 0
            row = np.zeros(6)
            row[block], row[block + 1] = -mu * math.cos(math.pi / facets), math.cos(angle)
            friction.append(len(rows))
            rows.append(row), lower.append(-BIG), upper.append(-fz * math.sin(angle))
        if not (fz > 0 and mu > 0 and fn_min <= fz / mu):  # else the facets imply fn >= fz / mu
            row = np.zeros(6)
            row[block] = 1.0
            rows.append(row), lower.append(fn_min), upper.append(BIG)
        if cop_limit:
            for sign in (1.0, -1.0):
                row = np.zeros(6)
                row[block], row[block + 2] = -a, sign
                rows.append(row), lower.append(-BIG), upper.append(0.0)
    return np.array(rows), np.array(lower), np.array(upper), np.array(friction)


def check_reach(system: BimanualSystem, trajectory: Trajectory) -> None:
    """Raise `UnreachablePoseError` for the first instant out of an arm's reach or joint limits.

    The joint angles of every instant come from one mapped call of the system's IK; the first
    instant that fails is checked again numerically, which names the arm and the excess.
    """
    n = len(trajectory.t)
    angles = system.functions.ik.map(n)(trajectory.p.T)
    bad = np.zeros(n, dtype=bool)
    for side, q in zip(("left", "right"), angles):
        arm, q = system.arms[side], np.array(q)
        bad |= ~np.all(np.isfinite(q), axis=0)
        with np.errstate(invalid="ignore"):
            bad |= np.any((q < arm.lower[:, None] - 1e-9) | (q > arm.upper[:, None] + 1e-9), axis=0)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        what = f"trajectory pose at t = {trajectory.t[k]:.3f} s (instant {k})"
        system.ik(trajectory.p[k], what)  # raises with the arm and the excess
        raise UnreachablePoseError(f"{what} is out of reach of the arms", "both", math.nan)


def build_qps(
    system: BimanualSystem,
    trajectory: Trajectory,
    objective: Objective = "min_torque",
    facets: int = 16,
    fn_min: float = 0.0,
    cop_limit: bool = True,
    torque_weights: np.ndarray | None = None,
    fint_weight: float = 0.01,
    torque_limits: bool = True,
) -> QPData:
    """The QP data of every instant, built in a few vectorised operations."""
    weights = _checked_options(objective, facets, fn_min, fint_weight, torque_weights)
    check_reach(system, trajectory)
    tau_free, torque_map, A, b = _motion_terms(system, trajectory)
    H, g = _objective(objective, torque_map, tau_free, weights, fint_weight)
    C, lower, upper, friction = inequality_rows(system, facets, fn_min, cop_limit)
    constant_rows = C.shape[0]
    n = len(trajectory.t)
    C = np.broadcast_to(C, (n, *C.shape))
    lower, upper = np.broadcast_to(lower, (n, lower.size)), np.broadcast_to(upper, (n, upper.size))
    if torque_limits:
        C, lower, upper = _with_torque_limits(system, torque_map, tau_free, C, lower, upper)
    return QPData(
        H,
        g,
        A,
        b,
        np.ascontiguousarray(C),
        np.ascontiguousarray(lower),
        np.ascontiguousarray(upper),
        tau_free,
        torque_map,
        friction,
        constant_rows,
    )


def _checked_options(objective, facets, fn_min, fint_weight, torque_weights) -> np.ndarray:
    """Check the options of `build_qps`; returns the torque weights ``D`` (6)."""
    if objective not in OBJECTIVES:
        raise InputError(f"objective must be one of {OBJECTIVES}, got {objective!r}")
    if (
        isinstance(facets, bool)
        or not isinstance(facets, int | np.integer)
        or not 4 <= facets <= MAX_FACETS
    ):
        raise InputError(f"facets must be an integer >= 4 and <= {MAX_FACETS}, got {facets!r}")
    for name, value in (("fn_min", fn_min), ("fint_weight", fint_weight)):
        if isinstance(value, bool) or not (
            isinstance(value, int | float | np.integer | np.floating)
            and math.isfinite(value)
            and value >= 0
        ):
            raise InputError(f"{name} must be a finite number >= 0, got {value!r}")
    weights = np.ones(6) if torque_weights is None else np.asarray(torque_weights, dtype=float)
    if weights.shape != (6,) or np.any(weights <= 0):
        raise InputError("torque_weights must be 6 positive numbers")
    return weights


def _motion_terms(system: BimanualSystem, trajectory: Trajectory):
    """``tau_free`` (n x 6), the torque map ``tau = tau_free + T z`` (n x 6 x 6) and the
    equality ``A z = b`` of the object's motion, ``b = M_obj pdd``."""
    n = len(trajectory.t)
    mapped = system.functions.inverse_dynamics.map(n)
    tau_free, gamma_t_left, gamma_t_right = mapped(
        trajectory.p.T, trajectory.pd.T, trajectory.pdd.T
    )
    tau_free = np.array(tau_free).T
    # a mapped 3 x 3 output comes as 3 x 3n, block k in columns 3k..3k+2
    gamma_t = [
        np.array(g).reshape(3, 3, n, order="F").transpose(2, 0, 1)
        for g in (gamma_t_left, gamma_t_right)
    ]
    w_left, w_right = wrench_maps(trajectory.p[:, 2], system.handle.width)
    torque_map = np.zeros((n, 6, 6))
    torque_map[:, :3, :3] = gamma_t[0] @ w_left
    torque_map[:, 3:, 3:] = gamma_t[1] @ w_right
    mass = np.array([system.handle.mass, system.handle.mass, system.handle.inertia_zz])
    A = np.concatenate([w_left, w_right], axis=2)
    b = trajectory.pdd * mass
    return tau_free, torque_map, A, b


def _objective(objective, torque_map, tau_free, weights, fint_weight):
    """``H`` (n x 6 x 6) and ``g`` (n x 6) of the objective (see the package docstring)."""
    n = len(tau_free)
    selector = np.array([1.0, 0, 0, 1.0, 0, 0])
    if objective == "min_fint":
        H = np.broadcast_to(REGULARIZATION * np.eye(6), (n, 6, 6)).copy()
        g = np.broadcast_to(selector, (n, 6)).copy()
    else:
        weighted = torque_map * weights[None, :, None] ** 2
        H = np.einsum("nji,njk->nik", torque_map, weighted)
        g = np.einsum("nji,nj->ni", weighted, tau_free)
        if objective == "min_torque_fint":
            H = H + fint_weight * np.outer(selector, selector)
    return H, g


def _with_torque_limits(system, torque_map, tau_free, C, lower, upper):
    """The rows ``-effort <= tau_free + T z <= effort`` of every joint with an effort limit."""
    effort = np.concatenate([system.arms[side].model.effortLimit for side in ("left", "right")])
    limited = np.flatnonzero((effort > 0) & np.isfinite(effort))
    C = np.concatenate([C, torque_map[:, limited, :]], axis=1)
    lower = np.concatenate([lower, -effort[limited] - tau_free[:, limited]], axis=1)
    upper = np.concatenate([upper, effort[limited] - tau_free[:, limited]], axis=1)
    return C, lower, upper
