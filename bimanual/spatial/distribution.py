"""Per-instant force distribution of two spatial arms: at each node of a 3-D movement, the palm
wrenches that carry the handle with the least joint torque, one QP per instant (ProxSuite).

Unknowns ``z = [w_l, w_r]``: each palm's wrench on the handle (world axes, at its contact
centre, 6 components). With the movement's ``q, qd, qdd`` and ``pdd`` given:

    tau_i = M_i qdd_i + h_i + J_i^T w_i                      (arm i: pin.rnea, frame Jacobian)
    sum_i A_i^T w_i = M_obj pdd                               (the handle in the plane)
    sum_i f_z,i = m g,  sum_i (m_i + r_i x f_i)_{x,y} = 0     (the palms hold it level)

    C_i R_i^T w_i >= 0                                        (palm i's wrench cone, palm axes)
    f_n,i >= fn_min,  |tau_i| <= the URDF effort limits

    min  1/2 sum_i |tau_i|^2 + 1/2 eps |z|^2                  (eps = `REGULARIZATION`)

For the handle free in SE(3) (``object_motion="se3"``) its six Newton-Euler rows
``sum_i A_i^T w_i = M(p) pdd + bias(p, pd)`` (`bimanual.spatial.motion`) replace the planar and
hold rows.

The cone ``C`` is the optimal control's, in face form (`bimanual.spatial.contact.wrench_cone_matrix`:
by default the wrench cone of 8-gon friction pyramids inscribed in the corners' Coulomb cones),
so the per-instant optimum and the globally optimal movement share one feasible set of wrenches.
Every result is checked (equalities, cone rows, limits) before it is returned.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import proxsuite

from ..contact import contact_point_in_object, palm_wrench_components
from ..errors import InputError, OptionError
from .contact import wrench_cone_matrix
from .system import SIDES, SpatialSystem

REGULARIZATION = 1e-8  # [N m / N]^2: keeps the Hessian positive definite on the null space
TOLERANCE = 1e-7  # equality residual and row violation accepted [N, N m]
BIG = 1e20


@dataclass
class SpatialDistribution:
    """Palm wrenches (palm axes, as `SpatialSolution.wrench`) and joint torques per instant."""

    t: np.ndarray
    wrench: dict[str, np.ndarray]
    tau: dict[str, np.ndarray]
    status_per_instant: np.ndarray
    equality_residual: np.ndarray
    cone_margin: np.ndarray  # smallest cone row per instant [N or N m], >= 0 inside
    objective: str
    solve_time: float
    system: SpatialSystem
    settings: dict[str, Any] = field(default_factory=dict)

    @property
    def fint(self) -> np.ndarray:
        """Interaction force ``fn_left + fn_right`` [N]."""
        return self.wrench["left"][:, 0] + self.wrench["right"][:, 0]

    @property
    def solved(self) -> bool:
        return bool(np.all(self.status_per_instant == "solved"))

    def torque_squared(self) -> np.ndarray:
        """``|tau|^2`` per instant, both arms [N^2 m^2]."""
        return np.sum(self.tau["left"] ** 2, axis=1) + np.sum(self.tau["right"] ** 2, axis=1)

    def summary(self) -> dict[str, Any]:
        """Counts, times and the extremes over the solved instants (``dist_summary.json``)."""
        solved = self.status_per_instant == "solved"
        qps = len(self.t)
        extreme = lambda values, pick: float(pick(values[solved])) if solved.any() else None  # noqa: E731
        return {
            "kind": "spatial",
            "objective": self.objective,
            "qps": qps,
            "infeasible": int(np.sum(self.status_per_instant == "infeasible")),
            "failed": int(np.sum(self.status_per_instant == "failed")),
            "solve_time_s": self.solve_time,
            "qps_per_s": qps / self.solve_time if self.solve_time > 0 else None,
            "max_equality_residual_N": extreme(self.equality_residual, np.max),
            "min_cone_margin": extreme(self.cone_margin, np.min),
            "fint_N": {"min": extreme(self.fint, np.min), "max": extreme(self.fint, np.max)},
            "settings": self.settings,
        }

    def columns(self) -> dict[str, np.ndarray]:
        """``distribution.csv`` columns: time, each palm's wrench components (palm axes, as
        `SpatialSolution.columns`), the interaction force and every joint torque."""
        out = {"t": self.t}
        for side in SIDES:
            for key, values in palm_wrench_components(self.wrench[side].T, side).items():
                out[f"{key}_{side}"] = np.asarray(values)
        out["fint"] = self.fint
        for side in SIDES:
            for j, joint in enumerate(self.system.arms[side].joint_names):
                out[f"tau_{side}_{joint}"] = self.tau[side][:, j]
        out["cone_margin"] = self.cone_margin
        return out

    def save(self, out_dir) -> Path:
        """Write ``distribution.csv`` and ``dist_summary.json`` into ``out_dir`` (a new folder
        or one the toolkit wrote, such as the solve's; all or none)."""
        from ..json_text import json_text
        from ..output import check_output_dir, write_files
        from ..solution import csv_text

        out_dir = check_output_dir(out_dir, "--out", replace=False)
        columns = self.columns()
        table = np.column_stack(list(columns.values()))
        files = {
            "distribution.csv": csv_text(
                list(columns), table, extra={"status": list(self.status_per_instant)}
            ),
            "dist_summary.json": json_text(self.summary()),
        }
        write_files(out_dir, files)
        return Path(out_dir)


def _arm_terms(arm, q, qd, qdd):
    """``tau_free = M qdd + h`` and ``J`` (LOCAL_WORLD_ALIGNED palm Jacobian) by Pinocchio."""
    model, data = arm.model, arm.data
    tau_free = pin.rnea(model, data, q, qd, qdd)
    jacobian = pin.computeFrameJacobian(
        model, data, q, arm.palm_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    )
    return tau_free, jacobian


def _handle_rows(system: SpatialSystem, p) -> tuple[np.ndarray, np.ndarray]:
    """Equality rows on ``z`` (12) and their right-hand sides without the motion: the planar
    Newton-Euler rows ``sum A_i^T w_i`` and the hold rows ``[sum f_z, sum moments_x,y]``."""
    rows = np.zeros((6, 12))
    for k, side in enumerate(SIDES):
        lever = contact_point_in_object(side, system.handle.width)[0]
        rx, ry = lever * math.cos(p[2]), lever * math.sin(p[2])
        block = slice(6 * k, 6 * k + 6)
        a = np.zeros((6, 3))
        a[0], a[1], a[5] = [1, 0, -ry], [0, 1, rx], [0, 0, 1]
        rows[:3, block] = a.T
        rows[3, 6 * k + 2] = 1.0
        # (m + r x f)_x = m_x + ry f_z, (m + r x f)_y = m_y - rx f_z  (r = [rx, ry, 0])
        rows[4, 6 * k + 3], rows[4, 6 * k + 2] = 1.0, ry
        rows[5, 6 * k + 4], rows[5, 6 * k + 2] = 1.0, -rx
    return rows, np.array([0.0, 0.0, 0.0, system.weight, 0.0, 0.0])


def _cone_rows(cone: np.ndarray, rotations: dict[str, np.ndarray]) -> np.ndarray:
    """``C R^T`` of both palms (2 r x 12): the cone rows ``cone`` (r x 6, palm axes) on the
    world wrenches, ``R`` each palm's axes in the world."""
    r = len(cone)
    rows = np.zeros((2 * r, 12))
    for k, side in enumerate(SIDES):
        to_palm = np.kron(np.eye(2), rotations[side].T)
        rows[r * k : r * (k + 1), 6 * k : 6 * k + 6] = cone @ to_palm
    return rows


def distribute_spatial(
    system: SpatialSystem,
    solution,
    objective: str = "min_torque",
    fn_min: float = 0.0,
    torque_limits: bool = True,
) -> SpatialDistribution:
    """The per-instant distribution along a `SpatialSolution` (its nodes' motion)."""
    if objective != "min_torque":
        raise OptionError("objective", objective, "3-D model's distribute", "min_torque only")
    if solution.system is not system:
        raise InputError("the solution is of another system: distribute it with its own")
    if system.planar:
        raise InputError("planar arms: use bm.distribute on the BimanualSystem")
    started = time.perf_counter()
    n = len(solution.t)
    nl, nr = system.sizes
    wrench = {side: np.zeros((n, 6)) for side in SIDES}
    tau = {side: np.zeros((n, size)) for side, size in zip(SIDES, (nl, nr))}
    status = np.full(n, "solved", dtype=object)
    residual, margin = np.zeros(n), np.zeros(n)
    handle = system.handle
    mass_matrix = np.diag([handle.mass, handle.mass, handle.inertia_zz])
    kinematics = system.function("handle_kinematics")
    a, b = handle.palm_half_width, system.palm_half_height
    contact = solution.options.get("contact", "rays")
    cone = wrench_cone_matrix(system.mu, a, b, contact, solution.options.get("friction_facets", 8))
    for i in range(n):
        p = solution.p[i]
        rotations = {
            side: system.palm_target(np.asarray(p, dtype=float), side)[0] for side in SIDES
        }
        free, maps, limits = [], [], []
        for side in SIDES:
            arm = system.arms[side]
            tau_free, jacobian = _arm_terms(
                arm, solution.q[side][i], solution.qd[side][i], solution.qdd[side][i]
            )
            free.append(tau_free), maps.append(jacobian.T)
            limits.append(np.where(arm.effort_limit > 0, arm.effort_limit, BIG))
        tau_free = np.concatenate(free)
        torque_map = np.zeros((nl + nr, 12))
        torque_map[:nl, :6], torque_map[nl:, 6:] = maps
        if system.motion.name == "plane":
            equality, rhs = _handle_rows(system, p)
            rhs[:3] = mass_matrix @ solution.pdd[i]
        else:
            a_l, _, a_r, _, mass, bias = (np.array(v) for v in kinematics(p, solution.pd[i]))
            equality = np.hstack([a_l.T, a_r.T])
            rhs = mass @ solution.pdd[i] + bias.ravel()
        cone_rows = _cone_rows(cone, rotations)
        normal = np.zeros((2, 12))
        for k, side in enumerate(SIDES):
            normal[k, 6 * k : 6 * k + 3] = rotations[side][:, 0]  # f_n = e_x(palm) . f
        cones = len(cone_rows)
        rows, lower, upper = [cone_rows, normal], [np.zeros(cones), np.full(2, fn_min)], []
        upper += [np.full(cones, BIG), np.full(2, BIG)]
        if torque_limits:
            limit = np.concatenate(limits)
            rows.append(torque_map), lower.append(-limit - tau_free), upper.append(limit - tau_free)
        c, lo, up = np.vstack(rows), np.concatenate(lower), np.concatenate(upper)
        hessian = torque_map.T @ torque_map + REGULARIZATION * np.eye(12)
        gradient = torque_map.T @ tau_free
        qp = proxsuite.proxqp.dense.QP(12, 6, c.shape[0])
        qp.settings.eps_abs, qp.settings.eps_rel = 1e-10, 0.0
        qp.settings.max_iter = 1000
        qp.init(hessian, gradient, equality, rhs, c, lo, up)
        qp.solve()
        z = qp.results.x.copy()
        residual[i] = np.abs(equality @ z - rhs).max()
        violation = max(np.max(lo - c @ z), np.max(c @ z - up))
        margin[i] = np.min(cone_rows @ z)
        if qp.results.info.status != proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED:
            status[i] = "infeasible" if violation > TOLERANCE else "failed"
        elif residual[i] > TOLERANCE or violation > TOLERANCE:
            status[i] = "failed"
        for k, side in enumerate(SIDES):
            w, rotation = z[6 * k : 6 * k + 6], rotations[side]
            wrench[side][i] = np.r_[rotation.T @ w[:3], rotation.T @ w[3:]]
        torques = tau_free + torque_map @ z
        tau["left"][i], tau["right"][i] = torques[:nl], torques[nl:]
    return SpatialDistribution(
        t=np.asarray(solution.t),
        wrench=wrench,
        tau=tau,
        status_per_instant=status,
        equality_residual=residual,
        cone_margin=margin,
        objective=objective,
        solve_time=time.perf_counter() - started,
        system=system,
        settings={
            "fn_min": fn_min,
            "torque_limits": torque_limits,
            "contact": contact,
            "cone_rows": len(cone),
        },
    )
