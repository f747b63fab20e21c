"""A predicted movement: trajectory, torques, palm forces, the checks it passed, and its files.

A `Solution` is plain data with its own checks (in the manner of qpsolvers' ``Solution``):
`Solution.check` re-integrates the piecewise-constant controls with SciPy's DOP853 and
evaluates the exact friction cones, centre-of-pressure limits, joint limits and boundary
conditions on the result. Files (contracts):

- ``solution.csv``: one row per node, columns `CSV_COLUMNS`;
- ``summary.json``: status, timings and the measures of the movement;
- ``system.json`` and the URDF copies, so that ``--system DIR/system.json`` reproduces it.
"""

from __future__ import annotations

import csv
import io
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from .checks import Check, checks_from_summary
from .contact import PALM_COLUMNS, ContactForces
from .errors import InputError
from .options import PLANAR, OcpOptions
from .output import json_text, jsonable, replace_dir
from .path_metrics import (
    SIGNIFICANT_AMPLITUDE,
    max_perpendicular_deviation,
    normalized_velocity,
    signed_radius_of_curvature,
    significant_components,
)
from .protocols import stacked
from .system import BimanualSystem
from .task import Task

POSE = ("x", "y", "phi")
CSV_COLUMNS = (
    ["t"]
    + list(POSE)
    + ["vx", "vy", "vphi", "ax", "ay", "aphi"]
    + [f"tau_{s}_{j}" for s in ("left", "right") for j in (1, 2, 3)]
    + [f"dtau_{s}_{j}" for s in ("left", "right") for j in (1, 2, 3)]
    + [f"q_{s}_{j}" for s in ("left", "right") for j in (1, 2, 3)]
    + list(PALM_COLUMNS)
)

TOLERANCES = {
    "dynamics_residual": 1e-6,  # max state defect after re-integration [m, m/s, N m]
    "boundary_error": 1e-6,  # ends: pose, velocity, acceleration, torques, internal forces
    "friction_margin": -1e-6,  # min over nodes of mu fn - |(ft, fz)| [N]
    "normal_force": -1e-6,  # min of fn - fn_min [N]
    "cop_margin": -1e-7,  # min of a fn - |mz| [N m]
    "joint_limit_margin": -1e-8,  # min distance inside the joint limits [rad or m]
    "torque_limit_margin": -1e-6,  # min of torque_limit - |tau| when one is set [N m]
}
REINTEGRATION_MAX_EVALUATIONS = 3000  # a converged solution needs fewer than 300 (0.03 s)
REINTEGRATION_MAX_SECONDS = 10.0


class _ReintegrationStopped(Exception):
    """The bounded re-integration of `Solution.dynamics_residual` ran out of its budget."""


@dataclass
class Solution:
    """A solved (or attempted) movement, sampled at the ``N + 1`` nodes.

    Arrays (rows are nodes): ``t`` [s]; ``p, pd, pdd`` object pose, velocity, acceleration
    (``[x, y, phi]``, SI); per arm (mappings ``"left"`` / ``"right"`` -> rows by node, as in
    `bimanual.spatial.SpatialSolution`): ``tau`` joint torques [N m], ``taudot`` their rates,
    piecewise constant (the last node repeats the last interval) [N m/s], ``q`` joint angles
    [rad]; ``forces`` the palm forces.
    """

    t: np.ndarray
    p: np.ndarray
    pd: np.ndarray
    pdd: np.ndarray
    tau: dict[str, np.ndarray]
    taudot: dict[str, np.ndarray]
    q: dict[str, np.ndarray]
    forces: ContactForces
    system: BimanualSystem
    task: Task
    cost: dict[str, float]
    solver: str = "ipopt"
    objective: float = math.nan
    iterations: int = -1
    build_time: float = math.nan
    solve_time: float = math.nan
    status: str = "failed"
    message: str = ""
    solver_status: str = ""
    options: dict[str, Any] = field(default_factory=dict)
    checks: dict[str, Check] = field(default_factory=dict)

    # -- construction --------------------------------------------------------------------------

    @classmethod
    def from_nodes(
        cls,
        system: BimanualSystem,
        task: Task,
        states: np.ndarray,
        controls: np.ndarray,
        **info: Any,
    ) -> Solution:
        """From node states ``(N + 1) x 12`` and interval controls ``N x 6``."""
        n = controls.shape[0]
        t = np.linspace(0.0, task.duration, n + 1)
        p, pd, tau = states[:, :3], states[:, 3:6], states[:, 6:12]
        taudot = np.vstack([controls, controls[-1:]])
        mapped = system.functions.motion.map(n + 1)
        pdd, palm = (np.array(v).T for v in mapped(p.T, pd.T, tau.T)[:2])
        q_left, q_right = (np.array(v).T for v in system.functions.ik.map(n + 1)(p.T))
        forces = ContactForces.from_columns(palm, system.mu, system.handle.palm_half_width)
        return cls(
            t,
            p,
            pd,
            pdd,
            per_arm(tau),
            per_arm(taudot),
            {"left": q_left, "right": q_right},
            forces,
            system,
            task,
            **info,
        )

    @property
    def nodes(self) -> int:
        return len(self.t) - 1

    @property
    def q_left(self) -> np.ndarray:
        """The left arm's joint angles by node [rad] (``q["left"]``)."""
        return self.q["left"]

    @property
    def q_right(self) -> np.ndarray:
        """The right arm's joint angles by node [rad] (``q["right"]``)."""
        return self.q["right"]

    @property
    def joint_positions(self) -> dict[str, np.ndarray]:
        return self.q

    @property
    def joint_torques(self) -> dict[str, np.ndarray]:
        return self.tau

    # -- checks ----------------------------------------------------------------------------

    def dynamics_residual(self) -> float:
        """Max defect ``|x(t_k+1) - x_k+1|`` when each interval is re-integrated by DOP853.

        All intervals are integrated at once from their node states, with ``rtol = 1e-11``.
        The re-integration is bounded (`REINTEGRATION_MAX_EVALUATIONS` evaluations of the
        dynamics, `REINTEGRATION_MAX_SECONDS`): a diverged iterate ends it early, and the
        residual is then infinite (see `reintegration_detail`).
        """
        return self._reintegrate()[0]

    def _reintegrate(self) -> tuple[float, str]:
        """The dynamics residual and, when it could not be computed, why."""
        n = self.nodes
        h = self.t[1] - self.t[0]
        states = np.hstack([self.p, self.pd, stacked(self.tau)])
        controls = stacked(self.taudot)[:n]
        if not (np.all(np.isfinite(states)) and np.all(np.isfinite(controls))):
            return math.inf, "the states or controls are not finite"
        motion = self.system.functions.motion.map(n)
        started, evaluations = time.perf_counter(), [0]

        def rate(_t: float, flat: np.ndarray) -> np.ndarray:
            evaluations[0] += 1
            if (
                evaluations[0] > REINTEGRATION_MAX_EVALUATIONS
                or time.perf_counter() - started > REINTEGRATION_MAX_SECONDS
            ):
                raise _ReintegrationStopped
            x = flat.reshape(n, 12)
            pdd = np.array(motion(x[:, :3].T, x[:, 3:6].T, x[:, 6:].T)[0]).T
            if not np.all(np.isfinite(pdd)):
                raise _ReintegrationStopped
            return np.hstack([x[:, 3:6], pdd, controls]).ravel()

        try:
            result = solve_ivp(
                rate, (0.0, h), states[:-1].ravel(), method="DOP853", rtol=1e-11, atol=1e-12
            )
        except _ReintegrationStopped:
            return math.inf, (
                f"re-integration stopped after {evaluations[0]} evaluations, "
                f"{time.perf_counter() - started:.1f} s (the trajectory diverges)"
            )
        if not result.success:
            return math.inf, f"re-integration failed: {result.message}"
        end = result.y[:, -1].reshape(n, 12)
        return float(np.abs(end - states[1:]).max()), ""

    def boundary_errors(self) -> dict[str, float]:
        """Error of every given boundary value, by name (``"velocity@start"``, ...): pose,
        velocity and acceleration at both ends, and ``fint``, ``shear``, ``twist`` where given
        (a free one has no entry) [SI units of each]."""
        task, f = self.task, self.forces
        internal = {"fint": f.fint, "shear": f.shear, "twist": f.twist}
        errors = {}
        for k, where, index in ((0, "start", 0), (1, "goal", -1)):
            end = task.end_state(k)
            for name, values in (
                ("pose", self.p),
                ("velocity", self.pd),
                ("acceleration", self.pdd),
            ):
                errors[f"{name}@{where}"] = float(np.abs(values[index] - end[name]).max())
            for name, values in internal.items():
                if end[name] is not None:
                    errors[f"{name}@{where}"] = float(abs(values[index] - end[name]))
        return errors

    def boundary_error(self) -> float:
        """Largest error of the given boundary values (see `boundary_errors`)."""
        return max(self.boundary_errors().values())

    def joint_limit_margin(self) -> float:
        margins = [
            self.system.arms[side].limit_margin(q).min()
            for side, q in (("left", self.q_left), ("right", self.q_right))
        ]
        return float(min(margins))

    def check(self, options: OcpOptions | None = None) -> dict[str, Check]:
        """Evaluate every check of `TOLERANCES` for the options the solve kept (`OcpOptions`:
        ``fn_min``, ``cop_limit``, ``torque_limit``; default the planar model's); returns them
        by name, also kept in ``checks``."""
        options = PLANAR.resolve(options)
        f = self.forces
        residual, detail = self._reintegrate()
        values = {
            "dynamics_residual": residual,
            "boundary_error": self.boundary_error(),
            "friction_margin": f.min_friction_margin,
            "normal_force": f.min_normal_force - options.fn_min,
            "cop_margin": f.min_cop_margin if options.cop_limit else math.inf,
            "joint_limit_margin": self.joint_limit_margin(),
        }
        if options.torque_limit is not None:
            values["torque_limit_margin"] = options.torque_limit - float(
                np.abs(stacked(self.tau)).max()
            )
        checks = {}
        for name, value in values.items():
            upper_bound = name in ("dynamics_residual", "boundary_error")
            checks[name] = Check.of(
                name,
                value,
                TOLERANCES[name],
                not upper_bound,
                detail if name == "dynamics_residual" else "",
            )
        worst = max(self.boundary_errors().items(), key=lambda item: item[1])
        checks["boundary_error"].detail = f"largest at {worst[0]}"
        self.checks = checks
        return checks

    def failed_checks(self) -> list[Check]:
        """The checks of the last `check` that did not pass, in the order of `TOLERANCES`."""
        return [c for c in self.checks.values() if not c.passed]

    # -- measures ------------------------------------------------------------------------------

    def significant_components(self, threshold: float = SIGNIFICANT_AMPLITUDE) -> list[int]:
        """Pose components whose prescribed amplitude is non-zero (paper section 2)."""
        return significant_components(self.task.start, self.task.goal, threshold)

    def normalized_velocities(self) -> dict[str, np.ndarray]:
        """Paper eq. 5 for each significant component, over normalised time ``t / T``."""
        amplitude = np.array(self.task.goal) - np.array(self.task.start)
        return {
            POSE[j]: normalized_velocity(self.pd[:, j], self.task.duration, amplitude[j])
            for j in self.significant_components()
        }

    def summary(self) -> dict[str, Any]:
        """The ``summary.json`` dictionary."""
        f = self.forces
        path = self.p[:, :2]
        normalized = self.normalized_velocities()
        radius = signed_radius_of_curvature(path)
        checks = {name: vars(check) for name, check in self.checks.items()}
        return {
            "status": self.status,
            "message": self.message,
            "motion": self.task.name,
            "cost": self.cost,
            "solver": self.solver,
            "solver_status": self.solver_status,
            "nodes": self.nodes,
            "duration_s": self.task.duration,
            "objective": self.objective,
            "iterations": self.iterations,
            "build_time_s": self.build_time,
            "solve_time_s": self.solve_time,
            "max_dynamics_residual": _get(self.checks, "dynamics_residual"),
            "max_boundary_error": _get(self.checks, "boundary_error"),
            "min_friction_margin_N": f.min_friction_margin,
            "min_normal_force_N": f.min_normal_force,
            "min_cop_margin_Nm": f.min_cop_margin,
            "min_joint_limit_margin": _get(self.checks, "joint_limit_margin"),
            "path_deviation_max_m": max_perpendicular_deviation(path),
            "peak_speed_mps": float(np.max(np.hypot(self.pd[:, 0], self.pd[:, 1]))),
            "normalized_peak_velocity": max(
                (float(np.max(np.abs(v))) for v in normalized.values()), default=None
            ),
            "normalized_peak_velocity_by_component": {
                k: float(np.max(np.abs(v))) for k, v in normalized.items()
            },
            "radius_of_curvature_m": radius,
            "fint_N": {
                "start": float(f.fint[0]),
                "end": float(f.fint[-1]),
                "min": float(np.min(f.fint)),
                "max": float(np.max(f.fint)),
            },
            "peak_torque_Nm": float(np.max(np.abs(stacked(self.tau)))),
            "task": self.task.to_dict(),
            "options": self.options,
            "checks": checks,
        }

    # -- files ---------------------------------------------------------------------------------

    def table(self) -> np.ndarray:
        """The ``solution.csv`` rows as an array (columns `CSV_COLUMNS`)."""
        palm = np.column_stack([c for c in self.forces.columns().values()])
        return np.column_stack(
            [
                self.t,
                self.p,
                self.pd,
                self.pdd,
                stacked(self.tau),
                stacked(self.taudot),
                self.q["left"],
                self.q["right"],
                palm,
            ]
        )

    def save(self, out_dir: str | Path) -> Path:
        """Write ``solution.csv``, ``summary.json`` and ``system.json`` with the URDFs (the
        figures: `bimanual.figures.save`, or `bimanual.plots.plot_solution`).

        The files are written into a temporary sibling folder that replaces ``out_dir`` at the end
        (`bimanual.output.replace_dir`): a run that stops half-way leaves the earlier result as it
        was, and an existing ``out_dir`` is replaced only if the toolkit wrote it.
        """
        with replace_dir(out_dir) as folder:
            self.write_into(folder)
        return Path(out_dir)

    def write_into(self, folder: str | Path) -> None:
        """Write the result files into an existing ``folder`` (no checks, not atomic)."""
        folder = Path(folder)
        write_csv(folder / "solution.csv", CSV_COLUMNS, self.table())
        self.system.save(folder)
        (folder / "summary.json").write_text(json_text(self.summary()))

    @classmethod
    def load(cls, result_dir: str | Path) -> Solution:
        """Read a result folder written by `save` (``solution.csv`` and ``system.json``)."""
        result_dir = Path(result_dir)
        for name in ("solution.csv", "system.json"):
            if not (result_dir / name).is_file():
                raise InputError(
                    f"{result_dir}: {name} not found (not a result folder of bimanual solve)"
                )
        system = BimanualSystem.from_json(result_dir / "system.json")
        columns = read_csv(result_dir / "solution.csv", CSV_COLUMNS)
        if len(columns["t"]) < 2:
            raise InputError(
                f"{result_dir / 'solution.csv'}: {len(columns['t'])} rows; a solution has "
                "at least two nodes"
            )
        summary = {}
        if (result_dir / "summary.json").is_file():
            summary = _read_summary(result_dir / "summary.json")
        t = columns["t"]
        task_info = summary.get("task", {})
        stack = lambda names: np.column_stack([columns[n] for n in names])  # noqa: E731
        task = Task(
            start=stack(POSE)[0],
            goal=stack(POSE)[-1],
            duration=float(t[-1] - t[0]),
            fint=tuple(task_info.get("fint", (columns["fint"][0], columns["fint"][-1]))),
            shear=tuple(task_info.get("shear", (0.0, 0.0))),
            twist=tuple(task_info.get("twist", (0.0, 0.0))),
            name=summary.get("motion", result_dir.name),
            **{
                key: tuple(task_info.get(key, (0.0, 0.0, 0.0)))
                for key in (
                    "start_velocity",
                    "goal_velocity",
                    "start_acceleration",
                    "goal_acceleration",
                )
            },
        )
        joints = lambda prefix, side: stack([f"{prefix}_{side}_{j}" for j in (1, 2, 3)])  # noqa: E731
        palm = np.column_stack([columns[c] for c in PALM_COLUMNS])
        return cls(
            t=t - t[0],
            p=stack(POSE),
            pd=stack(("vx", "vy", "vphi")),
            pdd=stack(("ax", "ay", "aphi")),
            tau={side: joints("tau", side) for side in ("left", "right")},
            taudot={side: joints("dtau", side) for side in ("left", "right")},
            q={side: joints("q", side) for side in ("left", "right")},
            forces=ContactForces.from_columns(palm, system.mu, system.handle.palm_half_width),
            system=system,
            task=task,
            cost=summary.get("cost", {}),
            solver=summary.get("solver", ""),
            objective=summary.get("objective", math.nan),
            status=summary.get("status", "failed"),
            message=summary.get("message", ""),
            solver_status=summary.get("solver_status", ""),
            iterations=summary.get("iterations", -1),
            options=summary.get("options", {}),
            checks=checks_from_summary(summary.get("checks", {}), str(result_dir / "summary.json")),
        )


def per_arm(columns: np.ndarray) -> dict[str, np.ndarray]:
    """The planar arms' six joint columns (left 1-3, right 1-3) as a mapping by arm."""
    return {"left": columns[:, :3], "right": columns[:, 3:6]}


def _read_summary(path: Path) -> dict[str, Any]:
    """A ``summary.json`` as a dict; malformed JSON or another type is an `InputError`."""
    try:
        summary = json.loads(path.read_bytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise InputError(f"{path}: malformed JSON ({error})") from None
    if not isinstance(summary, dict) or not isinstance(summary.get("task", {}), dict):
        raise InputError(f"{path}: not a summary of bimanual solve (expected a JSON object)")
    return summary


def _get(checks: dict[str, Check], name: str) -> float | None:
    return checks[name].value if name in checks else None


_jsonable = jsonable  # the one JSON sanitiser lives in bimanual.output


def csv_text(columns: list[str] | tuple[str, ...], rows: np.ndarray, extra=None) -> str:
    """A numeric table with a header line as CSV text (full double precision)."""
    stream = io.StringIO(newline="")
    writer = csv.writer(stream)
    writer.writerow(list(columns) + list((extra or {}).keys()))
    extra_values = list(zip(*(extra or {}).values())) if extra else None
    for i, row in enumerate(np.asarray(rows)):
        values = [repr(float(v)) for v in row]
        writer.writerow(values + (list(extra_values[i]) if extra_values else []))
    return stream.getvalue()


def write_csv(
    path: Path, columns: list[str] | tuple[str, ...], rows: np.ndarray, extra=None
) -> None:
    """Write a numeric table with a header line (full double precision)."""
    Path(path).write_text(csv_text(columns, rows, extra), newline="")


def read_csv(path: Path, required: list[str] | tuple[str, ...]) -> dict[str, np.ndarray]:
    """Read a numeric CSV with a header into columns; a missing column names the file."""
    try:
        with path.open(newline="", encoding="utf-8") as stream:
            reader = csv.reader(stream)
            header = next(reader, None)
            if header is None:
                raise InputError(f"{path}: empty file")
            rows = list(reader)
    except (UnicodeDecodeError, csv.Error) as error:
        raise InputError(f"{path}: not a CSV text file ({error})") from None
    missing = [c for c in required if c not in header]
    if missing:
        raise InputError(f"{path}: missing column(s) {', '.join(missing)}")
    columns = {}
    for j, name in enumerate(header):
        try:
            columns[name] = np.array([float(row[j]) for row in rows])
        except (ValueError, IndexError):
            if name in required:
                raise InputError(
                    f"{path}: column {name!r} holds a value that is not a number"
                ) from None
    return columns
