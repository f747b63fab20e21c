"""Local versus global: per-instant QPs on the trajectory of the optimal control solution.

The global solution (`bimanual.ocp.solve`) fixes the object's trajectory; the per-instant
QPs (`bimanual.distribution.distribute`) then pick the palm forces instant by instant on
that same trajectory. Their difference in interaction force, and the torque-change cost
``1/2 integral |taudot|^2 dt`` of the local torques (forward differences between instants)
beside the global optimum, show what point-wise load sharing gives up.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .distribution import Distribution, distribute
from .json_text import json_text
from .ocp import solve
from .output import replace_dir
from .protocols import stacked
from .solution import Solution
from .system import BimanualSystem
from .task import Task


def torque_change_cost(t: np.ndarray, tau: np.ndarray) -> float:
    """``1/2 sum_k |(tau_k+1 - tau_k) / dt_k|^2 dt_k`` [(N m)^2 / s]."""
    dt = np.diff(t)
    rates = np.diff(tau, axis=0) / dt[:, None]
    return float(0.5 * np.sum(np.sum(rates**2, axis=1) * dt))


def comparison_summary(
    global_solution, local, fint_difference: np.ndarray, tau_global, tau_local
) -> dict[str, Any]:
    """What every local-versus-global comparison reports: statuses, the interaction-force
    differences over the instants the local QPs solved, and both torque-change costs by the
    same forward differences (`torque_change_cost`; the local one only if every instant
    solved, else None)."""
    solved = local.status_per_instant == "solved"
    difference = fint_difference[solved]
    return {
        "motion": global_solution.task.name,
        "global_status": global_solution.status,
        "local_objective": local.objective,
        "local_infeasible": int(np.sum(~solved)),
        "fint_rmse_N": float(np.sqrt(np.mean(difference**2))) if solved.any() else None,
        "fint_max_abs_diff_N": float(np.max(np.abs(difference))) if solved.any() else None,
        "torque_change_cost_local": torque_change_cost(local.t, tau_local)
        if solved.all()
        else None,
        "torque_change_cost_global": torque_change_cost(global_solution.t, tau_global),
        "global_objective": global_solution.objective,
    }


@dataclass
class Comparison:
    """The global optimal control solution and the local QP distribution on its trajectory."""

    global_solution: Solution
    local: Distribution

    @property
    def fint_difference(self) -> np.ndarray:
        return self.local.forces.fint - self.global_solution.forces.fint

    def summary(self) -> dict[str, Any]:
        """Differences over the instants the local QPs solved (`comparison_summary`), and each
        palm's largest normal-force difference."""
        sol, local = self.global_solution, self.local
        solved = local.status_per_instant == "solved"

        def largest(difference: np.ndarray) -> float | None:
            return float(np.max(np.abs(difference[solved]))) if solved.any() else None

        return {
            **comparison_summary(sol, local, self.fint_difference, stacked(sol.tau), local.tau),
            "fn_left_max_abs_diff_N": largest(local.forces.fn_left - sol.forces.fn_left),
            "fn_right_max_abs_diff_N": largest(local.forces.fn_right - sol.forces.fn_right),
        }

    def save(self, out_dir: str | Path) -> Path:
        """``global/`` (solve files), ``local/`` (distribution files), ``compare.json`` and
        ``system.json`` (the figures: `bimanual.figures.save`, `bimanual.plots.plot_comparison`).

        Written into a temporary sibling that replaces ``out_dir`` at the end
        (`bimanual.output.replace_dir`); an existing ``out_dir`` is replaced only if the toolkit
        wrote it.
        """
        with replace_dir(out_dir) as folder:
            (folder / "global").mkdir()
            self.global_solution.write_into(folder / "global")
            self.local.save(folder / "local")
            self.global_solution.system.save(folder)
            (folder / "compare.json").write_text(json_text(self.summary()))
        return Path(out_dir)


def compare(
    system: BimanualSystem,
    task: Task,
    objective: str = "min_torque",
    distribution_options: dict[str, Any] | None = None,
    **solve_options: Any,
) -> Comparison:
    """Solve ``task`` globally (`bimanual.ocp.solve` with ``solve_options``), then distribute
    the forces per instant on its trajectory (`bimanual.distribution.distribute` with
    ``objective`` and ``distribution_options``)."""
    solution = solve(system, task, **solve_options)
    local = distribute(system, solution, objective=objective, **(distribution_options or {}))
    return Comparison(solution, local)
