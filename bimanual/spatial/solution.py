"""A predicted movement of a 3-D system and its checks, by Pinocchio's numerics.

`SpatialSolution.check` does not use the CasADi graph of the optimal control; at every node it
measures, with Pinocchio:

- ``closure_position`` / ``closure_velocity``: the palm contact frame by
  ``pin.framesForwardKinematics`` (and its twist by ``pin.getFrameVelocity``) against the
  handle's contact frame, on the arm's active rows [m, rad; m/s, rad/s];
- ``equation_of_motion``: ``|pin.rnea(q, qd, qdd) + J^T w - tau|`` [N m], ``J`` by
  ``pin.getFrameJacobian``, with the solution's accelerations and palm wrenches ``w``;
- ``closure_acceleration``: ``pin.getFrameClassicalAcceleration`` against ``A pdd + b``;
- ``handle_dynamics``: in the plane ``M_obj pdd - sum A^T w``; free in SE(3), Pinocchio's RNEA
  of the handle as a free flyer (`motion.handle_model`) against the palms' wrenches about its
  centre, in its axes [N, N m];
- ``dynamics_residual``: the states re-integrated over each interval by SciPy's DOP853 with the
  closed-chain dynamics assembled from Pinocchio's ``crba``, ``nle`` and frame Jacobians, against
  the next node [state units];
- ``wrench_cone``: planar arms, ``mu fn - |(ft, fz)|`` and ``a fn - |mz|``; spatial arms, the
  margin of a corner-force certificate re-solved for the wrench (`cone_certificate`) [N];
- ``hold_level`` (spatial arms): vertical force and tilting moments of the palms on the handle
  minus its weight [N, N m];
- ``joint_limit_margin``, ``velocity_limit_margin``, ``torque_limit_margin``;
- ``boundary_error``: end poses, rest, and the end torques against the static grips.

``solved`` means IPOPT converged and every check holds.
"""

from __future__ import annotations

import io
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp

from ..checks import Check, checks_from_summary
from ..contact import palm_wrench_components
from ..options import OPTION_NAMES, SPATIAL, OcpOptions
from ..output import json_text
from ..task import Task
from .contact import cone_certificate
from .system import SIDES, SpatialSystem

TOLERANCES = {
    "closure_position": 1e-6,
    "closure_velocity": 1e-6,
    "closure_acceleration": 1e-6,
    "equation_of_motion": 1e-6,
    "handle_dynamics": 1e-6,
    "dynamics_residual": 1e-6,
    "wrench_cone": -1e-6,
    "normal_force": -1e-6,
    "hold_level": 1e-6,
    # IPOPT relaxes bounds by 1e-8 relative (bound_relax_factor): a few 1e-8 rad at 3 rad
    "joint_limit_margin": -1e-7,
    "velocity_limit_margin": -1e-7,
    "torque_limit_margin": -1e-7,
    "boundary_error": 1e-6,
}
LOWER_BOUNDS = {
    "wrench_cone",
    "normal_force",
    "joint_limit_margin",
    "velocity_limit_margin",
    "torque_limit_margin",
}


@dataclass
class SpatialSolution:
    """States, controls, accelerations and palm wrenches at the ``N + 1`` nodes.

    Arrays are by node (rows). ``wrench`` holds each palm's wrench on the handle in palm axes
    ``[f_x (= fn), f_y, f_z, m_x (torsion), m_y (tilt), m_z]`` [N, N m].
    """

    system: SpatialSystem
    task: Task
    t: np.ndarray
    p: np.ndarray
    pd: np.ndarray
    pdd: np.ndarray
    q: dict[str, np.ndarray]
    qd: dict[str, np.ndarray]
    qdd: dict[str, np.ndarray]
    tau: dict[str, np.ndarray]
    taudot: dict[str, np.ndarray]
    wrench_world: dict[str, np.ndarray]
    wrench: dict[str, np.ndarray]
    corner_forces: np.ndarray
    objective: float
    iterations: int
    solver_status: str
    build_time: float
    solve_time: float
    options: dict[str, Any]
    wrenches_at_ends: tuple
    status: str = "unchecked"
    message: str = ""
    checks: dict[str, Check] = field(default_factory=dict)
    check_time: float = 0.0

    @classmethod
    def from_nodes(cls, system, task, states, controls, corners, **kwargs) -> SpatialSolution:
        n = controls.shape[1]
        t = np.linspace(0.0, task.duration, n + 1)
        parts = system.split(states)
        accelerations = system.function("accelerations")
        palm = system.function("palm_wrenches")
        pdd, qdd = [], {s: [] for s in SIDES}
        world, local = {s: [] for s in SIDES}, {s: [] for s in SIDES}
        for k in range(n + 1):
            out = [np.array(v).ravel() for v in accelerations(states[:, k])]
            pdd.append(out[0])
            qdd["left"].append(out[1])
            qdd["right"].append(out[2])
            world["left"].append(out[3])
            world["right"].append(out[4])
            for side, w in zip(SIDES, palm(states[:, k])):
                local[side].append(np.array(w).ravel())
        nl = system.sizes[0]
        return cls(
            system=system,
            task=task,
            t=t,
            p=parts[0].T,
            pd=parts[3].T,
            pdd=np.array(pdd),
            q={"left": parts[1].T, "right": parts[2].T},
            qd={"left": parts[4].T, "right": parts[5].T},
            qdd={s: np.array(v) for s, v in qdd.items()},
            tau={"left": parts[6].T, "right": parts[7].T},
            taudot={"left": controls[:nl].T, "right": controls[nl:].T},
            wrench_world={s: np.array(v) for s, v in world.items()},
            wrench={s: np.array(v) for s, v in local.items()},
            corner_forces=corners.T,
            **kwargs,
        )

    # -- derived -------------------------------------------------------------------------------

    @property
    def nodes(self) -> int:
        return len(self.t) - 1

    @property
    def joint_positions(self) -> dict[str, np.ndarray]:
        return self.q

    @property
    def joint_torques(self) -> dict[str, np.ndarray]:
        return self.tau

    def palm_components(self, side: str) -> dict[str, np.ndarray]:
        """``fn, ft, fz, mz, torsion, tilt`` of a palm along the movement (`palm_components`)."""
        w = self.wrench[side]
        return {k: np.asarray(v) for k, v in palm_wrench_components(w.T, side).items()}

    @property
    def fint(self) -> np.ndarray:
        """Interaction force ``fn_left + fn_right`` [N]."""
        return self.wrench["left"][:, 0] + self.wrench["right"][:, 0]

    @property
    def torque_change_cost(self) -> float:
        """``1/2 sum_k h |u_k|^2`` recomputed from the controls."""
        h = self.t[1] - self.t[0]
        u = np.hstack([self.taudot["left"], self.taudot["right"]])
        return 0.5 * h * float(np.sum(u**2))

    # -- checks --------------------------------------------------------------------------------

    def failed_checks(self) -> list[Check]:
        """The checks of the last `check` that did not pass, in the order they ran."""
        return [c for c in self.checks.values() if not c.passed]

    def _add(self, name: str, value: float, detail: str = "") -> None:
        self.checks[name] = Check.of(name, value, TOLERANCES[name], name in LOWER_BOUNDS, detail)

    def check(self, options: OcpOptions | None = None) -> dict[str, Check]:
        """Run every check (module docstring) for the options the solve kept (`OcpOptions`;
        default the 3-D model's); returns them by name, also kept in ``checks``."""
        started = time.perf_counter()
        options = options if options is not None else OcpOptions(**_known(self.options))
        options = SPATIAL.resolve(options)
        system = self.system
        self.checks = {}
        worst = {k: 0.0 for k in ("pos", "vel", "acc", "eom", "obj", "hold", "bound")}
        margins = {"cone": np.inf, "joint": np.inf, "velocity": np.inf, "torque": np.inf}
        kinematics = system.function("handle_kinematics")
        if system.motion.name != "plane":  # the handle as a Pinocchio free flyer, and its data
            from .motion import handle_model

            model = handle_model(system.handle, system.gravity)
            handle = (model, model.createData())
        for k in range(self.nodes + 1):
            a_l, b_l, a_r, b_r, mass, bias = (
                np.array(v) for v in kinematics(self.p[k], self.pd[k])
            )
            maps = {"left": (a_l, b_l.ravel()), "right": (a_r, b_r.ravel())}
            generalized = np.zeros(system.dof)
            world_sum = {}
            for side in SIDES:
                arm = system.arms[side]
                rows = arm.active_rows
                model, data = arm.model, arm.data
                q, qd, qdd = self.q[side][k], self.qd[side][k], self.qdd[side][k]
                pin.forwardKinematics(model, data, q, qd, qdd)
                pin.updateFramePlacements(model, data)
                placement = data.oMf[arm.palm_id]
                target = system.palm_target_se3(self.p[k], side)
                # the true rotation angle (pin.log3), not the OCP's rotation_error, which also
                # vanishes at half turns
                angle = pin.log3(target.rotation.T @ placement.rotation)
                pose_error = np.r_[
                    placement.translation - target.translation, target.rotation @ angle
                ][rows]
                worst["pos"] = max(worst["pos"], np.abs(pose_error).max())
                frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
                twist = pin.getFrameVelocity(model, data, arm.palm_id, frame).vector
                a6, drift = maps[side]
                worst["vel"] = max(worst["vel"], np.abs((twist - a6 @ self.pd[k])[rows]).max())
                acc = pin.getFrameClassicalAcceleration(model, data, arm.palm_id, frame).vector
                worst["acc"] = max(
                    worst["acc"], np.abs((acc - a6 @ self.pdd[k] - drift)[rows]).max()
                )
                jacobian = arm.jacobian(q)
                w = self.wrench_world[side][k]
                residual = pin.rnea(model, data, q, qd, qdd) + jacobian.T @ w - self.tau[side][k]
                worst["eom"] = max(worst["eom"], np.abs(residual).max())
                generalized += a6.T @ w
                world_sum[side] = w
                margins["joint"] = min(
                    margins["joint"], np.min(np.minimum(q - arm.lower, arm.upper - q))
                )
                vlim = np.where(arm.velocity_limit > 0, arm.velocity_limit, np.inf)
                margins["velocity"] = min(margins["velocity"], np.min(vlim - np.abs(qd)))
                elim = np.full(arm.nq, np.inf)
                if options.torque_limits:
                    elim = np.where(arm.effort_limit > 0, arm.effort_limit, np.inf)
                if options.torque_limit is not None:
                    elim = np.minimum(elim, options.torque_limit)
                margins["torque"] = min(margins["torque"], np.min(elim - np.abs(self.tau[side][k])))
                margins["cone"] = min(margins["cone"], self._cone_margin(side, k))
            if system.motion.name == "plane":
                residual = mass @ self.pdd[k] - generalized
            else:
                residual = self._free_handle_residual(k, world_sum, handle)
            worst["obj"] = max(worst["obj"], np.abs(residual).max())
            if not system.planar and system.motion.name == "plane" and 0 < k < self.nodes:
                hold = _hold(system, self.p[k], world_sum)
                worst["hold"] = max(worst["hold"], np.abs(hold).max())
        self._add("closure_position", worst["pos"])
        self._add("closure_velocity", worst["vel"])
        self._add("closure_acceleration", worst["acc"])
        self._add("equation_of_motion", worst["eom"])
        self._add("handle_dynamics", worst["obj"])
        self._add("dynamics_residual", self.dynamics_residual())
        self._add("wrench_cone", margins["cone"])
        fn = np.minimum(self.wrench["left"][:, 0], self.wrench["right"][:, 0])
        self._add(
            "normal_force", float(fn.min()) - options.fn_min, f"fn_min = {options.fn_min:g} N"
        )
        if not system.planar and system.motion.name == "plane":
            self._add("hold_level", worst["hold"])
        if options.joint_limits:
            self._add("joint_limit_margin", margins["joint"])
        if options.velocity_limits:
            self._add("velocity_limit_margin", margins["velocity"])
        if options.torque_limits or options.torque_limit is not None:
            self._add("torque_limit_margin", margins["torque"])
        self._add("boundary_error", self.boundary_error())
        self.check_time = time.perf_counter() - started
        return self.checks

    def _free_handle_residual(self, k: int, world: dict[str, np.ndarray], handle) -> np.ndarray:
        """``pin.rnea`` of the handle as a free flyer (``handle``: `motion.handle_model` and its
        data) minus the palms' wrenches about ``P`` in the handle's axes, at node ``k`` [N, N m].
        The free flyer's
        velocity is ``[R^T v_P, R^T omega]`` and its acceleration
        ``[R^T a_P - (R^T omega) x (R^T v_P), R^T alpha]`` (Pinocchio's local spatial terms)."""
        system = self.system
        p, pd, pdd = self.p[k], self.pd[k], self.pdd[k]
        twist, acceleration, rotation, centre = system.function("handle_motion")(p, pd, pdd)
        twist, acceleration, centre = (np.array(v).ravel() for v in (twist, acceleration, centre))
        rotation = np.array(rotation)
        v_local = np.r_[rotation.T @ twist[:3], rotation.T @ twist[3:]]
        a_local = np.r_[
            rotation.T @ acceleration[:3] - np.cross(v_local[3:], v_local[:3]),
            rotation.T @ acceleration[3:],
        ]
        q = np.r_[centre, pin.Quaternion(rotation).coeffs()]
        needed = pin.rnea(*handle, q, v_local, a_local)
        total = np.zeros(6)
        for side in SIDES:
            w = world[side]
            _, contact = system.palm_target(p, side)
            moment = w[3:] + np.cross(contact - centre, w[:3])
            total += np.r_[rotation.T @ w[:3], rotation.T @ moment]
        return needed - total

    def _cone_margin(self, side: str, k: int) -> float:
        system = self.system
        w = self.wrench[side][k]
        if system.planar:
            parts = {"fn": w[0], "ft": w[1], "fz": w[2], "mz": w[5]}
            friction = system.mu * parts["fn"] - math.hypot(parts["ft"], parts["fz"])
            cop = system.handle.palm_half_width * parts["fn"] - abs(parts["mz"])
            return min(friction, cop)
        margin, _ = cone_certificate(
            w, system.mu, system.handle.palm_half_width, system.palm_half_height
        )
        return margin

    def boundary_error(self) -> float:
        """Largest error of the end poses, rest (velocities) and end torques against the static
        grips ``pin.computeGeneralizedGravity + J^T w`` [m, rad, m/s, N m]."""
        embed = self.system.motion.embed
        errors = [
            np.abs(self.p[0] - embed(self.task.start)).max(),
            np.abs(self.p[-1] - embed(self.task.goal)).max(),
            np.abs(self.pd[[0, -1]]).max(),
        ]
        for k, wrenches in ((0, self.wrenches_at_ends[0]), (-1, self.wrenches_at_ends[1])):
            for j, side in enumerate(SIDES):
                arm = self.system.arms[side]
                q = self.q[side][k]
                errors.append(np.abs(self.qd[side][k]).max())
                gravity = pin.computeGeneralizedGravity(arm.model, arm.data, q)
                grip = gravity + arm.jacobian(q).T @ wrenches[6 * j : 6 * j + 6]
                errors.append(np.abs(grip - self.tau[side][k]).max())
        return float(max(errors))

    def _rhs(self, x, u) -> np.ndarray:
        """Closed-chain dynamics by Pinocchio (``crba``, ``nle``, Jacobian, drift), NumPy."""
        system = self.system
        p, q_l, q_r, pd, qd_l, qd_r, *_ = system.split(x)
        q, qd = {"left": q_l, "right": q_r}, {"left": qd_l, "right": qd_r}
        tau = dict(zip(SIDES, system.split(x)[6:]))
        a_l, b_l, a_r, b_r, lhs, bias = (
            np.array(v) for v in system.function("handle_kinematics")(p, pd)
        )
        maps = {"left": (a_l, b_l.ravel()), "right": (a_r, b_r.ravel())}
        rhs = -bias.ravel()
        per = {}
        for side in SIDES:
            arm = system.arms[side]
            rows = arm.active_rows
            model, data = arm.model, arm.data
            mass = pin.crba(model, data, q[side])
            mass = np.triu(mass) + np.triu(mass, 1).T
            bias = pin.nle(model, data, q[side], qd[side])
            pin.forwardKinematics(model, data, q[side], qd[side], np.zeros(arm.nq))
            pin.updateFramePlacements(model, data)
            frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            drift = pin.getFrameClassicalAcceleration(model, data, arm.palm_id, frame).vector[rows]
            jacobian = arm.jacobian(q[side])[rows]
            a6, b6 = maps[side]
            a, b = a6[rows], b6[rows]
            free = np.linalg.solve(mass, tau[side] - bias)
            minv_jt = np.linalg.solve(mass, jacobian.T)
            k = jacobian @ minv_jt
            lambda0 = np.linalg.solve(k, jacobian @ free + drift - b)
            kinv_a = np.linalg.solve(k, a)
            lhs += a.T @ kinv_a
            rhs += a.T @ lambda0
            per[side] = (lambda0, kinv_a, free, minv_jt)
        pdd = np.linalg.solve(lhs, rhs)
        qdd = {}
        for side, (lambda0, kinv_a, free, minv_jt) in per.items():
            qdd[side] = free - minv_jt @ (lambda0 - kinv_a @ pdd)
        n = system.positions
        return np.r_[x[n : 2 * n], pdd, qdd["left"], qdd["right"], u]

    def dynamics_residual(self) -> float:
        """Largest defect after re-integrating each interval from its node (DOP853, tight
        tolerances) with the Pinocchio dynamics of `_rhs`."""
        states = self.state_matrix()
        controls = np.hstack([self.taudot["left"], self.taudot["right"]])
        worst = 0.0
        for k in range(self.nodes):
            result = solve_ivp(
                lambda _t, x, u=controls[k]: self._rhs(x, u),
                (self.t[k], self.t[k + 1]),
                states[k],
                method="DOP853",
                rtol=1e-11,
                atol=1e-11,
            )
            worst = max(worst, float(np.abs(result.y[:, -1] - states[k + 1]).max()))
        return worst

    def state_matrix(self) -> np.ndarray:
        return np.hstack(
            [
                self.p,
                self.q["left"],
                self.q["right"],
                self.pd,
                self.qd["left"],
                self.qd["right"],
                self.tau["left"],
                self.tau["right"],
            ]
        )

    # -- files ---------------------------------------------------------------------------------

    def summary(self) -> dict[str, Any]:
        return {
            "status": self.status,
            "message": self.message,
            "kind": "spatial",
            "object_motion": self.system.motion.name,
            "task": self.task.to_dict(),
            "objective": self.objective,
            "iterations": self.iterations,
            "solver_status": self.solver_status,
            "build_time_s": self.build_time,
            "solve_time_s": self.solve_time,
            "check_time_s": self.check_time,
            "nodes": self.nodes,
            "joints": {side: self.system.arms[side].joint_names for side in SIDES},
            "fint_max_N": float(self.fint.max()),
            "checks": {name: vars(check) for name, check in self.checks.items()},
            "options": self.options,
        }

    def columns(self) -> dict[str, np.ndarray]:
        """``solution.csv`` columns: time, pose, joints, torques and palm wrench components."""
        out = {"t": self.t}
        for j, name in enumerate(self.system.motion.coordinates):
            out[name] = self.p[:, j]
        for side in SIDES:
            for j, joint in enumerate(self.system.arms[side].joint_names):
                out[f"q_{side}_{joint}"] = self.q[side][:, j]
                out[f"tau_{side}_{joint}"] = self.tau[side][:, j]
            for key, values in self.palm_components(side).items():
                out[f"{key}_{side}"] = values
        out["fint"] = self.fint
        return out

    def files(self) -> dict[str, str | bytes]:
        """``solution.csv`` (the columns), ``nodes.npz`` (states, controls, contact variables
        and end wrenches, to reload the solution exactly), ``summary.json``, ``system.json``."""
        columns = self.columns()
        names = list(columns)
        rows = np.column_stack([columns[n] for n in names])
        table = io.StringIO()
        np.savetxt(table, rows, delimiter=",", header=",".join(names), comments="")
        nodes = io.BytesIO()
        np.savez(
            nodes,
            states=self.state_matrix().T,
            controls=np.hstack([self.taudot["left"], self.taudot["right"]]).T,
            corners=self.corner_forces.T,
            wrench_start=self.wrenches_at_ends[0],
            wrench_goal=self.wrenches_at_ends[1],
        )
        return {
            "solution.csv": table.getvalue(),
            "nodes.npz": nodes.getvalue(),
            "summary.json": json_text(self.summary()),
            "system.json": json_text(self.system.describe()),
        }

    def save(self, out_dir: str | Path) -> Path:
        """Write `files` to ``out_dir`` (all or none, `bimanual.output.write_files`)."""
        from ..output import write_files

        write_files(out_dir, self.files())
        return Path(out_dir)

    @classmethod
    def load(cls, result_dir: str | Path) -> SpatialSolution:
        """Read a result folder of a 3-D solve (`save`): the system rebuilt from
        ``system.json``, the nodes from ``nodes.npz``, status, checks and solver figures from
        ``summary.json`` (the checks are not re-run)."""
        from ..errors import InputError
        from .system import SpatialSystem

        result_dir = Path(result_dir)
        for name in ("system.json", "summary.json", "nodes.npz"):
            if not (result_dir / name).is_file():
                raise InputError(
                    f"{result_dir}: {name} not found (not a result folder of bimanual solve "
                    "--robot)"
                )
        system = SpatialSystem.from_description(
            json.loads((result_dir / "system.json").read_text()), result_dir
        )
        summary = json.loads((result_dir / "summary.json").read_text())
        nodes = np.load(result_dir / "nodes.npz")
        states = nodes["states"]
        if states.shape[0] != system.nx:
            raise InputError(
                f"{result_dir}: nodes.npz holds {states.shape[0]} states per node, the system "
                f"of system.json has {system.nx}"
            )
        solution = cls.from_nodes(
            system,
            Task(**summary["task"]),
            states,
            nodes["controls"],
            nodes["corners"],
            objective=summary["objective"],
            iterations=summary["iterations"],
            solver_status=summary["solver_status"],
            build_time=summary["build_time_s"],
            solve_time=summary["solve_time_s"],
            options=summary["options"],
            wrenches_at_ends=(nodes["wrench_start"], nodes["wrench_goal"]),
        )
        solution.status, solution.message = summary["status"], summary["message"]
        solution.check_time = summary.get("check_time_s", 0.0)
        solution.checks = checks_from_summary(summary.get("checks", {}))
        return solution


def _known(recorded: dict[str, Any]) -> dict[str, Any]:
    """The option values of a summary's ``options`` (the solve's extra records left out)."""
    return {k: v for k, v in recorded.items() if k in OPTION_NAMES and v is not None}


def _hold(system: SpatialSystem, p, wrenches: dict[str, np.ndarray]) -> np.ndarray:
    """Vertical force minus weight and tilting moments about ``P`` of both palms (NumPy)."""
    from ..contact import contact_point_in_object

    total = np.array([-system.weight, 0.0, 0.0])
    for side in SIDES:
        w = wrenches[side]
        lever = contact_point_in_object(side, system.handle.width)[0]
        r = np.array([lever * math.cos(p[2]), lever * math.sin(p[2]), 0.0])
        about_p = w[3:] + np.cross(r, w[:3])
        total += np.r_[w[2], about_p[:2]]
    return total
