"""A predicted movement of a 3-D system and its checks, by Pinocchio's numerics.

`SpatialSolution` holds the states, controls, accelerations and palm wrenches at the nodes.
`SpatialSolution.check` does not use the CasADi graph of the optimal control: it measures, with
Pinocchio, the closure, the equations of motion, the handle's dynamics, a re-integration of the
states, the wrench cones, the hold level, the limits and the boundary conditions
(`bimanual.spatial.checks`, with their units and tolerances). Its files and reading them back:
`bimanual.spatial.result_files`.

``solved`` means IPOPT converged and every check holds.
"""

from __future__ import annotations

import importlib
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..checks import Check
from ..contact import palm_wrench_components
from ..options import OPTION_NAMES, SPATIAL, OcpOptions
from ..protocols import PerArmQuantities
from ..task import Task
from . import checks as _checks
from . import result_files as _files
from .checks import LOWER_BOUNDS, TOLERANCES
from .system import SIDES, SpatialSystem

__all__ = ["LOWER_BOUNDS", "TOLERANCES", "SpatialSolution"]


@dataclass
class SpatialSolution(PerArmQuantities):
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
        _checks.add_check(self.checks, name, value, detail)

    def check(self, options: OcpOptions | None = None) -> dict[str, Check]:
        """Run every check (module docstring) for the options the solve kept (`OcpOptions`;
        default the 3-D model's); returns them by name, also kept in ``checks``."""
        started = time.perf_counter()
        options = options if options is not None else OcpOptions(**_known(self.options))
        options = SPATIAL.resolve(options)
        self.checks = {}
        _checks.run_checks(self, options)
        self.check_time = time.perf_counter() - started
        return self.checks

    def _free_handle_residual(self, k: int, world: dict[str, np.ndarray], handle) -> np.ndarray:
        """``pin.rnea`` of the handle as a free flyer minus the palms' wrenches about ``P`` in
        the handle's axes, at node ``k`` [N, N m] (`checks.free_handle_residual`)."""
        return _checks.free_handle_residual(self, k, world, handle)

    def boundary_error(self) -> float:
        """Largest error of the end poses, rest (velocities) and end torques against the static
        grips ``pin.computeGeneralizedGravity + J^T w`` [m, rad, m/s, N m]."""
        return _checks.boundary_error(self)

    def _rhs(self, x, u) -> np.ndarray:
        """Closed-chain dynamics by Pinocchio (``crba``, ``nle``, Jacobian, drift), NumPy."""
        return _checks.closed_chain_rhs(self.system, x, u)

    def dynamics_residual(self) -> float:
        """Largest defect after re-integrating each interval from its node (DOP853 at
        `checks.REINTEGRATION_TOLERANCE`) with the Pinocchio dynamics of `_rhs`."""
        return _checks.dynamics_residual(self)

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

    # -- files (bimanual.spatial.result_files) ------------------------------------------------

    def summary(self) -> dict[str, Any]:
        return _files.summary(self)

    def columns(self) -> dict[str, np.ndarray]:
        """``solution.csv`` columns: time, pose, joints, torques and palm wrench components."""
        return _files.columns(self)

    def files(self) -> dict[str, str | bytes]:
        """``solution.csv`` (the columns), ``nodes.npz`` (states, controls, contact variables
        and end wrenches, to reload the solution exactly), ``summary.json``, ``system.json``."""
        return _files.result_files(self)

    def save(self, out_dir: str | Path) -> Path:
        """Write `files` to ``out_dir`` (all or none, `bimanual.output.write_files`)."""
        self.write_into(out_dir)
        return Path(out_dir)

    def write_into(self, folder: str | Path) -> None:
        """Write `files` into ``folder`` (all or none, `bimanual.output.write_files`)."""
        from ..output import write_files

        write_files(folder, self.files())

    def animate(self, path: str | Path, trial: Any = None) -> Path:
        """Write a self-contained HTML replay of the movement to ``path`` and return it
        (`bimanual.replays.write_replay`; ``trial``: a trial CSV file, `Trial` or `TrialResult`
        whose handle path is drawn beside, aligned by normalised time ``t / T``).

        Example: ``bm.solve(system, bm.Task.between_targets(1, 3)).animate("motion.html")``.
        The replays sit above the results (results are data): they are looked up at call time.
        """
        return importlib.import_module("bimanual.replays").write_replay(self, path, trial)

    @classmethod
    def load(cls, result_dir: str | Path) -> SpatialSolution:
        """Read a result folder of a 3-D solve (`save`): the system rebuilt from
        ``system.json``, the nodes from ``nodes.npz``, status, checks and solver figures from
        ``summary.json`` (the checks are not re-run)."""
        return _files.load_result(cls, result_dir)


def _known(recorded: dict[str, Any]) -> dict[str, Any]:
    """The option values of a summary's ``options`` (the solve's extra records left out)."""
    return {k: v for k, v in recorded.items() if k in OPTION_NAMES and v is not None}
