"""Local versus global in 3-D: the per-instant least-torque wrenches (`distribute_spatial`) on
the movement of the full-coordinate optimal control (`bimanual.spatial.ocp.solve`), as
`bimanual.compare` for planar arms."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..comparison import comparison_summary
from ..errors import OptionError
from ..task import Task
from .distribution import SpatialDistribution, distribute_spatial
from .ocp import solve
from .solution import SpatialSolution
from .system import SpatialSystem


@dataclass
class SpatialComparison:
    """The global 3-D solution and the per-instant distribution on its movement."""

    global_solution: SpatialSolution
    local: SpatialDistribution

    @property
    def fint_difference(self) -> np.ndarray:
        return self.local.fint - self.global_solution.fint

    def summary(self) -> dict[str, Any]:
        """`bimanual.compare.comparison_summary` over both arms' joints."""
        sol, local = self.global_solution, self.local
        return comparison_summary(
            sol,
            local,
            self.fint_difference,
            np.hstack([sol.tau["left"], sol.tau["right"]]),
            np.hstack([local.tau["left"], local.tau["right"]]),
        )

    def save(self, out_dir) -> Path:
        """``global/`` (the solve's files), ``local/`` (the distribution's) and ``compare.json``
        (the figure: `bimanual.figures.save`), written into a temporary sibling that replaces
        ``out_dir`` at the end (`bimanual.output.replace_dir`)."""
        from ..json_text import json_text
        from ..output import replace_dir

        with replace_dir(out_dir) as folder:
            self.global_solution.save(folder / "global")
            self.local.save(folder / "local")
            (folder / "compare.json").write_text(json_text(self.summary()))
        return Path(out_dir)


def compare_spatial(
    system: SpatialSystem,
    task: Task,
    objective: str = "min_torque",
    distribution_options: dict[str, Any] | None = None,
    **solve_options: Any,
) -> SpatialComparison:
    """Solve ``task`` globally in 3-D (`bimanual.spatial.ocp.solve` with ``solve_options``),
    then the least-torque wrenches per instant on its movement (`distribute_spatial` with
    ``objective`` and ``distribution_options``: ``fn_min``, ``torque_limits``)."""
    distribution_options = dict(distribution_options or {})
    unknown = sorted(set(distribution_options) - {"fn_min", "torque_limits"})
    if unknown:
        raise OptionError(
            unknown[0],
            distribution_options[unknown[0]],
            "3-D model's distribute",
            "its options: fn_min, torque_limits",
        )
    if objective != "min_torque":
        raise OptionError("objective", objective, "3-D model's distribute", "min_torque only")
    solution = solve(system, task, **solve_options)
    local = distribute_spatial(system, solution, objective, **distribution_options)
    return SpatialComparison(solution, local)
