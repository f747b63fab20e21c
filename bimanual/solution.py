"""A predicted movement: trajectory, torques, palm forces, the checks it passed, and its files.

A `Solution` is plain data with its own checks (in the manner of qpsolvers' ``Solution``):
`Solution.check` re-integrates the piecewise-constant controls with CVODES (adaptive) and
evaluates the exact friction cones, centre-of-pressure limits, joint limits and boundary
conditions on the result (`bimanual.solution_checks`). Files (contracts,
`bimanual.solution_files`):

- ``solution.csv``: one row per node, columns `CSV_COLUMNS`;
- ``summary.json``: status, timings and the measures of the movement;
- ``system.json`` and the URDF copies, so that ``--system DIR/system.json`` reproduces it.
"""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .checks import Check
from .contact import ContactForces
from .csv_table import csv_text, read_csv, write_csv
from .json_text import jsonable
from .options import OcpOptions
from .output import replace_dir
from .path_metrics import (
    SIGNIFICANT_AMPLITUDE,
    max_perpendicular_deviation,
    normalized_velocity,
    signed_radius_of_curvature,
    significant_components,
)
from .protocols import PerArmQuantities, stacked
from .solution_checks import (
    TOLERANCES,
    boundary_errors,
    check_values,
    joint_limit_margin,
    reintegrate,
)
from .solution_files import (
    CSV_COLUMNS,
    POSE,
    read_solution,
    solution_table,
    write_solution_files,
)
from .system import BimanualSystem
from .task import Task

__all__ = [
    "CSV_COLUMNS",
    "POSE",
    "TOLERANCES",
    "Solution",
    "csv_text",
    "per_arm",
    "read_csv",
    "write_csv",
]


@dataclass
class Solution(PerArmQuantities):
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
    # the NLP's identity and IPOPT's multipliers, for a warm start of a later solve
    # (`bimanual.ocp.solve`); not written to files
    multipliers: dict[str, Any] | None = field(default=None, repr=False, compare=False)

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

    # -- checks (bimanual.solution_checks) ---------------------------------------------------

    def dynamics_residual(self) -> float:
        """Max defect ``|x(t_k+1) - x_k+1|`` when each interval is re-integrated by CVODES.

        All intervals are integrated at once from their node states, with ``rtol = 1e-11``
        (`bimanual.interval_flow`). The re-integration is bounded
        (`bimanual.interval_flow.max_steps`): a diverged iterate ends it early, and the
        residual is then infinite (`bimanual.solution_checks.reintegrate` says why).
        """
        return reintegrate(self)[0]

    def boundary_errors(self) -> dict[str, float]:
        """Error of every given boundary value, by name (``"velocity@start"``, ...): pose,
        velocity and acceleration at both ends, and ``fint``, ``shear``, ``twist`` where given
        (a free one has no entry) [SI units of each]."""
        return boundary_errors(self)

    def boundary_error(self) -> float:
        """Largest error of the given boundary values (see `boundary_errors`)."""
        return max(self.boundary_errors().values())

    def joint_limit_margin(self) -> float:
        """Smallest distance of any joint inside its limits over the nodes [rad or m]."""
        return joint_limit_margin(self)

    def check(self, options: OcpOptions | None = None, rate: Any = None) -> dict[str, Check]:
        """Evaluate every check of `TOLERANCES` for the options the solve kept (`OcpOptions`:
        ``fn_min``, ``cop_limit``, ``torque_limit``; default the planar model's); returns them
        by name, also kept in ``checks``. ``rate``: the node dynamics the dynamics residual
        integrates (the solve gives its library's compiled ``interval_rate``; default the
        system's SX one: `bimanual.interval_flow`)."""
        self.checks = check_values(self, options, rate)
        return self.checks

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

    # -- files (bimanual.solution_files) -----------------------------------------------------

    def table(self) -> np.ndarray:
        """The ``solution.csv`` rows as an array (columns `CSV_COLUMNS`)."""
        return solution_table(self)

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
        write_solution_files(self, folder)

    def animate(self, path: str | Path, trial: Any = None) -> Path:
        """Write a self-contained HTML replay of the movement to ``path`` and return it
        (`bimanual.replays.write_replay`; ``trial``: a trial CSV file, `Trial` or `TrialResult`
        whose handle path is drawn beside, aligned by normalised time ``t / T``).

        Example: ``bm.solve(system, bm.Task.between_targets(1, 3)).animate("motion.html")``.
        The replays sit above the results (results are data): they are looked up at call time.
        """
        return importlib.import_module("bimanual.replays").write_replay(self, path, trial)

    @classmethod
    def load(cls, result_dir: str | Path) -> Solution:
        """Read a result folder written by `save` (``solution.csv`` and ``system.json``)."""
        return read_solution(cls, result_dir)


def per_arm(columns: np.ndarray) -> dict[str, np.ndarray]:
    """The planar arms' six joint columns (left 1-3, right 1-3) as a mapping by arm."""
    return {"left": columns[:, :3], "right": columns[:, 3:6]}


def _get(checks: dict[str, Check], name: str) -> float | None:
    return checks[name].value if name in checks else None


_jsonable = jsonable  # the one JSON sanitiser lives in bimanual.output
