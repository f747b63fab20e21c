"""Per-instant force distribution: a small QP at each instant of a given trajectory (ProxSuite).

The point-wise load sharing that the paper's introduction contrasts with the global optimum. At
each instant of a trajectory ``(t, p, pd, pdd)`` the unknowns are the palm components
``z = [fn_l, ft_l, mz_l, fn_r, ft_r, mz_r]`` (``fz`` is the palm's share of the weight):

- equality, the object's equation of motion: ``W_l z_l + W_r z_r = M_obj pdd``, where
  ``W_i(phi)`` maps palm components to the generalised force at ``P``;
- friction, a conservative polyhedron of ``k`` facets inscribed in the exact cone, one vertex on
  the pure-weight direction (so a static hold meets the exact limit ``fn = fz / mu``):
  ``ft cos(a_j) + fz sin(a_j) <= mu cos(pi / k) fn``, ``a_j = pi/2 + (2 j + 1) pi / k``. With
  ``fz >= 0`` fixed, the facets below the ft axis are implied by their mirror images and are left
  out (``k / 2`` rows per palm);
- ``fn >= fn_min`` and the centre of pressure on the palm, ``|mz| <= a fn``;
- every joint torque within its URDF effort limit (optional, on by default).

Joint torques follow affinely, ``tau_i = M_i qdd_i + h_i + Gamma_i^T W_i z_i``. Objectives:
``min_torque`` ``1/2 |D tau|^2``, ``min_fint`` ``fint`` (with a tiny ``1/2 eps |z|^2``), and
``min_torque_fint`` ``1/2 |D tau|^2 + 1/2 lambda fint^2``. Every instant is solved by
ProxSuite's dense solver, warm started from the previous one. An instant is ``"solved"`` only
when its result passes, computed here from ProxSuite's primal and dual results:

- primal: equality residual ``|A z - b|_inf <= EQUALITY_TOLERANCE`` and every inequality row
  (facets, ``fn_min``, centre of pressure, torque limits) within ``INEQUALITY_TOLERANCE``;
- dual: ``|H z + g + A'y + C'w|_inf <= DUAL_TOLERANCE``;
- duality gap ``|z'Hz + g'z + b'y + u'w+ + l'w-| <= GAP_TOLERANCE`` (as qpsolvers'
  ``Solution.is_optimal``).

An instant the cones cannot hold is reported with its time and the missing margin, found by a
second QP with a slack on the friction facets.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import proxsuite

from .choices import OBJECTIVES, Objective
from .contact import PALM_COLUMNS, ContactForces, wrench_map
from .errors import InputError, UnreachablePoseError
from .system import BimanualSystem

EQUALITY_TOLERANCE = 1e-8  # N, N m
INEQUALITY_TOLERANCE = 1e-8
DUAL_TOLERANCE = 1e-7  # |H z + g + A'y + C'w|_inf; ProxSuite's results reach about 1e-9
GAP_TOLERANCE = 1e-6  # duality gap; about 3e-8 at most on the default motions
REGULARIZATION = 1e-7
BIG = 1e20
FAST_MAX_ITER = 50  # outer iterations of a fast-pass solve; a cold start needs about 10
RETRY_MAX_ITER = 200
MAX_FACETS = 1024  # a 1024-facet polygon is within 5e-6 mu fn of the exact cone
NEARLY_FEASIBLE = 1e-6  # N: a relaxed QP's slack below this is checked by a full solve


@dataclass(frozen=True)
class Trajectory:
    """Object kinematics at instants ``t`` [s]: pose, velocity, acceleration (n x 3 each)."""

    t: np.ndarray
    p: np.ndarray
    pd: np.ndarray
    pdd: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.t)
        for name in ("p", "pd", "pdd"):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != (n, 3):
                raise InputError(f"trajectory.{name} must have shape ({n}, 3), got {value.shape}")
            if not np.all(np.isfinite(value)):
                raise InputError(f"trajectory.{name} contains NaN or infinity")
            object.__setattr__(self, name, value)
        object.__setattr__(self, "t", np.asarray(self.t, dtype=float))


def as_trajectory(source: Any) -> Trajectory:
    """A `Trajectory` from a Solution, a trial's kinematics, a dict or a Trajectory."""
    if isinstance(source, Trajectory):
        return source
    if isinstance(source, dict):
        return Trajectory(*(source[k] for k in ("t", "p", "pd", "pdd")))
    if all(hasattr(source, k) for k in ("t", "p", "pd", "pdd")):
        return Trajectory(source.t, source.p, source.pd, source.pdd)
    raise InputError("trajectory must be a Solution, a Trajectory or a dict with t, p, pd, pdd")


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
    n = len(trajectory.t)
    check_reach(system, trajectory)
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
    weights = np.ones(6) if torque_weights is None else np.asarray(torque_weights, dtype=float)
    if weights.shape != (6,) or np.any(weights <= 0):
        raise InputError("torque_weights must be 6 positive numbers")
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
    C, lower, upper, friction = inequality_rows(system, facets, fn_min, cop_limit)
    constant_rows = C.shape[0]
    C = np.broadcast_to(C, (n, *C.shape))
    lower, upper = np.broadcast_to(lower, (n, lower.size)), np.broadcast_to(upper, (n, upper.size))
    if torque_limits:
        effort = np.concatenate([system.arms[side].model.effortLimit for side in ("left", "right")])
        limited = np.flatnonzero((effort > 0) & np.isfinite(effort))
        C = np.concatenate([C, torque_map[:, limited, :]], axis=1)
        lower = np.concatenate([lower, -effort[limited] - tau_free[:, limited]], axis=1)
        upper = np.concatenate([upper, effort[limited] - tau_free[:, limited]], axis=1)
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


@dataclass
class Distribution:
    """Per-instant palm forces and joint torques along a trajectory.

    ``status_per_instant`` is ``"solved"``, ``"infeasible"`` or ``"failed"`` (ProxSuite did not
    converge on a feasible instant). ``missing_margin`` [N] is how much the friction facets must
    be relaxed to hold the required forces: 0 where solved, NaN where no margin would do (the
    torque limits, ``fn_min`` or the centre of pressure cannot be met). Forces and torques are
    those of the relaxed problem at an instant missing friction margin, NaN where none exists.
    ``iterations`` counts ProxSuite's iterations at each instant (retries included): about 3 for
    an instant warm started from the one before, about 12 for one started cold.
    """

    t: np.ndarray
    forces: ContactForces
    tau: np.ndarray
    status_per_instant: np.ndarray
    missing_margin: np.ndarray
    objective: str
    facets: int
    solve_time: float
    build_time: float
    equality_residual: np.ndarray
    iterations: np.ndarray
    system: BimanualSystem
    settings: dict[str, Any] = field(default_factory=dict)
    dual_residual: np.ndarray | None = None  # per instant, NaN where not solved
    duality_gap: np.ndarray | None = None

    @property
    def infeasible_instants(self) -> list[dict[str, Any]]:
        """Every instant not solved: its time, status, missing margin (None if none) and cause."""
        rows = []
        for i in np.flatnonzero(self.status_per_instant != "solved"):
            margin = float(self.missing_margin[i])
            if self.status_per_instant[i] == "failed":
                cause = "ProxSuite did not converge on a feasible QP"
            elif math.isnan(margin):
                cause = "torque limits, fn_min or centre of pressure cannot be met, whatever the friction"
            else:
                cause = "friction"
            rows.append(
                {
                    "t": float(self.t[i]),
                    "status": str(self.status_per_instant[i]),
                    "missing_margin_N": None if math.isnan(margin) else margin,
                    "cause": cause,
                }
            )
        return rows

    def summary(self) -> dict[str, Any]:
        solved = self.status_per_instant == "solved"
        forces = self.forces
        margins = np.minimum(forces.friction_margin_left, forces.friction_margin_right)
        qps = len(self.t)
        total = self.solve_time + self.build_time
        return {
            "objective": self.objective,
            "facets": self.facets,
            "qps": qps,
            "infeasible": int(np.sum(self.status_per_instant == "infeasible")),
            "failed": int(np.sum(self.status_per_instant == "failed")),
            "infeasible_instants": self.infeasible_instants,
            "build_time_s": self.build_time,
            "solve_time_s": self.solve_time,
            "qps_per_s": qps / total if total > 0 else None,
            "max_equality_residual_N": float(np.max(self.equality_residual[solved], initial=0.0)),
            "max_dual_residual": _largest(self.dual_residual, solved),
            "max_duality_gap": _largest(self.duality_gap, solved),
            "min_friction_margin_N": float(np.min(margins[solved])) if solved.any() else None,
            "min_cop_margin_Nm": float(
                np.min(np.minimum(forces.cop_margin_left, forces.cop_margin_right)[solved])
            )
            if solved.any()
            else None,
            "fint_N": {  # over the solved instants
                "min": float(np.min(forces.fint[solved])) if solved.any() else None,
                "max": float(np.max(forces.fint[solved])) if solved.any() else None,
            },
            "proxsuite_iterations": {
                "mean": float(np.mean(self.iterations)),
                "max": int(np.max(self.iterations)),
            },
            "settings": self.settings,
        }

    def save(self, out_dir: str | Path) -> Path:
        """Write ``distribution.csv`` and ``dist_summary.json`` (and ``system.json`` if absent).

        ``out_dir`` is a new folder or one the toolkit wrote (a solve's result folder, say); the
        files are written all or none (`bimanual.output.write_files`), so a failure leaves the
        earlier files as they were.
        """
        from .output import check_output_dir, json_text, write_files
        from .solution import csv_text

        out_dir = check_output_dir(out_dir, "--out", replace=False)
        columns = (
            ["t"]
            + list(PALM_COLUMNS)
            + [f"tau_{s}_{j}" for s in ("left", "right") for j in (1, 2, 3)]
        )
        columns.append("missing_margin_N")
        palm = np.column_stack(list(self.forces.columns().values()))
        table = np.column_stack([self.t, palm, self.tau, self.missing_margin])
        files = {
            "distribution.csv": csv_text(
                columns, table, extra={"status": list(self.status_per_instant)}
            ),
            "dist_summary.json": json_text(self.summary()),
        }
        if not (out_dir / "system.json").exists():
            files.update(self.system.files())
        write_files(out_dir, files)
        return out_dir


def _largest(values: np.ndarray | None, solved: np.ndarray) -> float | None:
    if values is None or not solved.any():
        return None
    return float(np.max(values[solved]))


def _configure(qp, max_iter: int = RETRY_MAX_ITER) -> None:
    """Tight tolerances; a primal-infeasibility test strict enough not to reject feasible QPs.

    With ProxSuite's default ``eps_primal_inf`` some feasible instants of the default 1-3
    motion (cone and centre-of-pressure limits active together) came back as infeasible, so an
    infeasible QP runs to ``max_iter`` outer iterations instead (about 25 inner ones each).
    """
    qp.settings.eps_abs, qp.settings.eps_rel = 1e-9, 0.0  # the checks ask for 1e-8
    qp.settings.eps_primal_inf = 1e-12
    qp.settings.max_iter = max_iter


def _violations(z: np.ndarray, data: QPData, rows) -> tuple[np.ndarray, np.ndarray]:
    """Equality residual and largest inequality violation of ``z`` at instants ``rows``."""
    residual = np.abs(np.einsum("nij,nj->ni", data.A[rows], z) - data.b[rows]).max(axis=1)
    values = np.einsum("nij,nj->ni", data.C[rows], z)
    violation = np.maximum(data.l[rows] - values, values - data.u[rows]).max(axis=1)
    return residual, violation


def _accepted(residual, violation):
    return (residual <= EQUALITY_TOLERANCE) & (violation <= INEQUALITY_TOLERANCE)


def _optimal(dual, gap):
    return (dual <= DUAL_TOLERANCE) & (gap <= GAP_TOLERANCE)


def _optimality(
    data: QPData, rows, z: np.ndarray, y: np.ndarray, w: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Dual residual and duality gap of ``z`` with multipliers ``y`` (equality), ``w``
    (inequality rows, in ProxSuite's sign: positive at an upper bound, negative at a lower one).

    ``|H z + g + A'y + C'w|_inf`` and ``|z'Hz + g'z + b'y + u'max(w, 0) + l'min(w, 0)|`` (as
    qpsolvers' ``Solution.dual_residual`` and ``duality_gap``); ``w`` may cover only the first
    rows of ``C`` (the others' multipliers are zero). Infinite bounds (`BIG`) add nothing.
    """
    count = w.shape[1]
    H, g, A, b = data.H[rows], data.g[rows], data.A[rows], data.b[rows]
    C, lower, upper = data.C[rows][:, :count], data.l[rows][:, :count], data.u[rows][:, :count]
    stationarity = (
        np.einsum("nij,nj->ni", H, z)
        + g
        + np.einsum("nji,nj->ni", A, y)
        + np.einsum("nji,nj->ni", C, w)
    )
    finite_upper = np.where(upper < BIG / 2, upper, 0.0)
    finite_lower = np.where(lower > -BIG / 2, lower, 0.0)
    gap = (
        np.einsum("ni,nij,nj->n", z, H, z)
        + np.einsum("ni,ni->n", g, z)
        + np.einsum("ni,ni->n", b, y)
        + np.einsum("ni,ni->n", finite_upper, np.maximum(w, 0.0))
        + np.einsum("ni,ni->n", finite_lower, np.minimum(w, 0.0))
    )
    return np.abs(stationarity).max(axis=1), np.abs(gap)


def _from_feasible_point(
    data: QPData, k: int, start: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Instant ``k`` solved with every row, started at a feasible point: ``z``, the equality and
    inequality multipliers, and the iterations.

    The relaxed problem has shown the QP feasible, or all but (``start`` is its point, slack
    below `NEARLY_FEASIBLE`), so ProxSuite's primal-infeasibility test is off: on the static
    holds of a recorded trial (accelerations of 1e-8 m/s^2 left by the filter, the optimum at
    the polyhedron's vertex with the centre of pressure on its limit) it declared feasible QPs
    infeasible from any cold start. Small initial penalties keep the start.
    """
    qp = proxsuite.proxqp.dense.QP(6, 3, data.C.shape[1])
    _configure(qp)
    qp.settings.eps_primal_inf = 0.0
    qp.settings.default_mu_eq, qp.settings.default_mu_in = 1e-9, 1e-8
    qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START
    qp.init(data.H[k], data.g[k], data.A[k], data.b[k], data.C[k], data.l[k], data.u[k])
    qp.solve(start, np.zeros(3), np.zeros(data.C.shape[1]))
    results = qp.results
    return results.x.copy(), results.y.copy(), results.z.copy(), results.info.iter


def _relaxed(data: QPData, k: int) -> tuple[float, np.ndarray, int]:
    """Smallest slack ``s`` [N] on every friction facet that makes instant ``k`` feasible.

    ``min 1/2 s^2`` subject to the equality, every other row as it is, the facets relaxed to
    ``... <= u + s`` and ``s >= 0``. Returns ``s``, the palm components and ProxSuite's
    iterations; ``s`` is NaN when no slack makes the instant feasible (the torque limits,
    ``fn_min`` or the centre of pressure cannot be met, whatever the friction), checked on the
    result rather than taken from the solver's status.
    """
    n_in = data.C.shape[1]
    C = np.hstack([data.C[k], np.zeros((n_in, 1))])
    C[data.friction_rows, 6] = -1.0
    H = 1e-12 * np.eye(7)  # keeps z unique without biasing the slack
    H[6, 6] = 1.0
    qp = proxsuite.proxqp.dense.QP(7, 3, n_in + 1)
    _configure(qp)
    qp.init(
        H,
        np.zeros(7),
        np.hstack([data.A[k], np.zeros((3, 1))]),
        data.b[k],
        np.vstack([C, np.eye(7)[6]]),
        np.r_[data.l[k], 0.0],
        np.r_[data.u[k], BIG],
    )
    qp.solve()
    x = qp.results.x
    values = C @ x
    violation = np.max(np.maximum(data.l[k] - values, values - data.u[k]))
    residual = np.max(np.abs(data.A[k] @ x[:6] - data.b[k]))
    holds = _accepted(residual, violation) and x[6] >= -INEQUALITY_TOLERANCE
    return (max(x[6], 0.0) if holds else math.nan), x[:6].copy(), qp.results.info.iter


def _continuing(data: QPData) -> np.ndarray:
    """Which instants are close to the one before (a trajectory), so that warm starting helps."""
    continuing = np.zeros(len(data.b), dtype=bool)
    if len(data.b) > 1:
        db = np.abs(np.diff(data.b, axis=0)).max(axis=1)
        dg = np.abs(np.diff(data.g, axis=0)).max(axis=1)
        continuing[1:] = (db < 0.5) & (dg < 0.5 * (1.0 + np.abs(data.g[:-1]).max(axis=1)))
    return continuing


@dataclass
class InstantSolutions:
    """What `solve_qps` found at each instant."""

    z: np.ndarray  # (n, 6) palm components
    status: np.ndarray  # "solved", "infeasible" or "failed"
    missing_margin: np.ndarray  # [N], 0 where solved, NaN where no friction margin would do
    equality_residual: np.ndarray  # [N, N m]
    iterations: np.ndarray  # ProxSuite iterations, retries included
    dual_residual: np.ndarray  # NaN where not solved
    duality_gap: np.ndarray  # NaN where not solved


def solve_qps(data: QPData) -> InstantSolutions:
    """Solve every instant with one ProxSuite QP object, updated and warm started.

    Consecutive instants of a trajectory start from the previous solution; an instant far from
    the previous one (or after one the solver did not finish) starts from the
    equality-constrained guess. This fast pass leaves out the rows that change from instant to
    instant (torque limits) and stops at `FAST_MAX_ITER`. Every result is then checked
    (equality residual, every inequality, torque limits included); an instant that fails goes
    to `_retry`.

    Instants are solved in the order given: pass a trajectory in time order, since an instant
    started cold costs about four times as many iterations as one warm started.
    """
    n, m = data.H.shape[0], data.constant_rows
    guesses = proxsuite.proxqp.InitialGuess
    finished = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
    qp = proxsuite.proxqp.dense.QP(6, 3, m)
    _configure(qp, FAST_MAX_ITER)
    qp.init(data.H[0], data.g[0], data.A[0], data.b[0], data.C[0, :m], data.l[0, :m], data.u[0, :m])
    z, iterations = np.zeros((n, 6)), np.zeros(n, dtype=int)
    y, w = np.zeros((n, 3)), np.zeros((n, m))
    warm, cold = guesses.WARM_START_WITH_PREVIOUS_RESULT, guesses.EQUALITY_CONSTRAINED_INITIAL_GUESS
    settings, results = qp.settings, qp.results
    previous_finished = False
    for k, continuing in enumerate(_continuing(data)):
        if k > 0:
            qp.update(H=data.H[k], g=data.g[k], A=data.A[k], b=data.b[k])
        settings.initial_guess = warm if continuing and previous_finished else cold
        qp.solve()
        info = results.info
        z[k], iterations[k] = results.x, info.iter
        y[k], w[k] = results.y, results.z
        previous_finished = info.status == finished
    residuals, violations = _violations(z, data, np.arange(n))
    dual, gap = _optimality(data, np.arange(n), z, y, w)
    status = np.full(n, "solved", dtype=object)
    missing = np.zeros(n)
    for k in np.flatnonzero(~(_accepted(residuals, violations) & _optimal(dual, gap))):
        status[k], z[k], missing[k], extra, (dual[k], gap[k]) = _retry(data, k)
        iterations[k] += extra
        residuals[k] = _violations(z[[k]], data, [k])[0][0]
    return InstantSolutions(z, status, missing, residuals, iterations, dual, gap)


def _retry(data: QPData, k: int) -> tuple[str, np.ndarray, float, int, tuple[float, float]]:
    """An instant the fast pass did not solve: ``status, z, missing margin [N], iterations`` and
    the dual residual and duality gap (NaN unless solved).

    The relaxed QP says first whether the friction facets can hold the instant at all:

    - a positive slack: ``"infeasible"``, the slack is the missing margin and ``z`` the forces
      that would hold with it;
    - no slack makes it feasible: ``"infeasible"``, margin and ``z`` NaN (a limit other than
      friction cannot be met);
    - zero slack, or one below `NEARLY_FEASIBLE` (the relaxed QP is not more accurate than
      that where the feasible set shrinks to a point): the instant is solved again with every
      row from the relaxed point (`_from_feasible_point`); ``"solved"`` if the result passes
      the checks (primal and optimality), else ``"infeasible"`` with the slack if it exceeds the
      tolerance, else ``"failed"`` (the solver did not converge on a feasible QP) with ``z`` NaN.
    """
    none = (math.nan, math.nan)
    slack, relaxed, iterations = _relaxed(data, k)
    if math.isnan(slack):
        return "infeasible", np.full(6, math.nan), math.nan, iterations, none
    if slack > NEARLY_FEASIBLE:
        return "infeasible", relaxed, slack, iterations, none
    z, y, w, more = _from_feasible_point(data, k, relaxed)
    dual, gap = (float(v[0]) for v in _optimality(data, [k], z[None], y[None], w[None]))
    if _accepted(*_violations(z[None], data, [k]))[0] and _optimal(dual, gap):
        return "solved", z, 0.0, iterations + more, (dual, gap)
    if slack > INEQUALITY_TOLERANCE:
        return "infeasible", relaxed, slack, iterations + more, none
    return "failed", np.full(6, math.nan), 0.0, iterations + more, none


def distribute(
    system: BimanualSystem,
    trajectory: Any,
    objective: Objective = "min_torque",
    facets: int = 16,
    fn_min: float = 0.0,
    cop_limit: bool = True,
    torque_weights: np.ndarray | None = None,
    fint_weight: float = 0.01,
    torque_limits: bool = True,
) -> Distribution:
    """Palm forces and joint torques at every instant of ``trajectory``, by per-instant QPs.

    Args:
        system: the arms and the object.
        trajectory: a `Solution`, a `Trajectory`, a trial's
            kinematics or a dict of ``t, p, pd, pdd``.
        objective: ``"min_torque"``, ``"min_fint"`` or ``"min_torque_fint"``.
        facets: number ``k`` of facets of each friction polyhedron (>= 4; default 16).
        fn_min: lower bound of each normal force [N].
        cop_limit: keep the centre of pressure on the palm.
        torque_weights: weights ``D`` of the joint torques (6, default ones).
        fint_weight: ``lambda`` of ``min_torque_fint`` [(N m / N)^2].
        torque_limits: keep every joint torque within the URDF effort limit (where one is set);
            without a bound on the forces a friction cone can always be met by squeezing harder.
    """
    trajectory = as_trajectory(trajectory)
    settings = {
        "fn_min": fn_min,
        "cop_limit": cop_limit,
        "fint_weight": fint_weight,
        "torque_limits": torque_limits,
        "torque_weights": torque_weights,
    }
    started = time.perf_counter()
    data = build_qps(system, trajectory, objective, facets, **settings)
    build_time = time.perf_counter() - started
    started = time.perf_counter()
    solved = solve_qps(data)
    solve_time = time.perf_counter() - started
    z = solved.z
    tau = data.tau_free + np.einsum("nij,nj->ni", data.torque_map, z)
    fz_left, fz_right = system.fz
    n = len(trajectory.t)
    palm = np.column_stack(
        [
            z[:, 0],
            z[:, 1],
            np.full(n, fz_left),
            z[:, 2],
            z[:, 3],
            z[:, 4],
            np.full(n, fz_right),
            z[:, 5],
            z[:, 0] + z[:, 3],
        ]
    )
    forces = ContactForces.from_columns(palm, system.mu, system.handle.palm_half_width)
    if torque_weights is not None:
        settings["torque_weights"] = list(map(float, torque_weights))
    return Distribution(
        t=trajectory.t,
        forces=forces,
        tau=tau,
        status_per_instant=solved.status,
        missing_margin=solved.missing_margin,
        objective=objective,
        facets=facets,
        solve_time=solve_time,
        build_time=build_time,
        equality_residual=solved.equality_residual,
        iterations=solved.iterations,
        system=system,
        settings=settings,
        dual_residual=solved.dual_residual,
        duality_gap=solved.duality_gap,
    )
