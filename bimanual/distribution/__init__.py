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

Modules: `trajectory` (the instants' kinematics), `qp` (assembly of every instant's QP),
`checks` (what "solved" means), `proxsuite_backend` (the solver), `instants` (fast pass and
retry policy), `result` (`Distribution`, its summary and files); `distribute` strings them
together. Every name is importable from ``bimanual.distribution`` as before.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..choices import OBJECTIVES, Objective
from ..contact import ContactForces
from ..errors import InputError
from ..system import BimanualSystem
from .checks import (
    DUAL_TOLERANCE,
    EQUALITY_TOLERANCE,
    GAP_TOLERANCE,
    INEQUALITY_TOLERANCE,
    _accepted,
    _optimal,
    _optimality,
    _violations,
)
from .instants import NEARLY_FEASIBLE, InstantSolutions, _retry, solve_qps
from .proxsuite_backend import (
    FAST_MAX_ITER,
    RETRY_MAX_ITER,
    _configure,
    _continuing,
    _from_feasible_point,
    _relaxed,
)
from .qp import (
    BIG,
    MAX_FACETS,
    REGULARIZATION,
    QPData,
    build_qps,
    check_reach,
    friction_facets,
    inequality_rows,
    wrench_maps,
)
from .result import Distribution, _largest
from .trajectory import Trajectory, as_trajectory

__all__ = [
    "BIG",
    "DUAL_TOLERANCE",
    "EQUALITY_TOLERANCE",
    "FAST_MAX_ITER",
    "GAP_TOLERANCE",
    "INEQUALITY_TOLERANCE",
    "MAX_FACETS",
    "NEARLY_FEASIBLE",
    "OBJECTIVES",
    "REGULARIZATION",
    "RETRY_MAX_ITER",
    "Distribution",
    "InstantSolutions",
    "QPData",
    "Trajectory",
    "as_trajectory",
    "build_qps",
    "check_reach",
    "distribute",
    "friction_facets",
    "inequality_rows",
    "solve_qps",
    "wrench_maps",
]
# private helpers kept importable from here, as before the split (benchmarks use some)
_PRIVATE = (
    _accepted,
    _configure,
    _continuing,
    _from_feasible_point,
    _largest,
    _optimal,
    _optimality,
    _relaxed,
    _retry,
    _violations,
)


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

    3-D systems: `bimanual.distribute` hands them to
    `bimanual.spatial.distribution.distribute_spatial`.
    """
    if not isinstance(system, BimanualSystem):
        raise InputError(
            f"system must be a BimanualSystem, got {type(system).__name__} (bimanual.distribute "
            "takes either model)"
        )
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
    tau = data.tau_free + np.einsum("nij,nj->ni", data.torque_map, solved.z)
    forces = palm_forces_of(system, solved.z)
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


def palm_forces_of(system: BimanualSystem, z: np.ndarray) -> ContactForces:
    """The palm forces of the QPs' unknowns ``z = [fn, ft, mz]`` (left, right; n x 6), with each
    palm's share of the weight as ``fz`` and ``fint = fn_left + fn_right``."""
    fz_left, fz_right = system.fz
    n = len(z)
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
    return ContactForces.from_columns(palm, system.mu, system.handle.palm_half_width)
