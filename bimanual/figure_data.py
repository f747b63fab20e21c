"""What the figures of a planar solution draw, as plain arrays: `SolutionFigureData`.

The figures (`bimanual.plots`) are a function of a few arrays of the solution: its time grid,
poses, torques, palm forces, normalised velocities and the arms' joint positions. Gathered here,
without the system's models, they can be pickled and sent to a process of their own, which
draws the figures while the command line writes the replay (`bimanual.figure_worker`). This
module imports neither matplotlib nor the solvers.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from .path_metrics import signed_radius_of_curvature
from .protocols import SIDES
from .targets import resolve_targets


@dataclass(frozen=True)
class ForceCurves:
    """The palm force curves the figures draw [N] (`bimanual.contact.ContactForces`' names)."""

    fint: np.ndarray
    fn_left: np.ndarray
    fn_right: np.ndarray
    slip_limit_left: np.ndarray
    slip_limit_right: np.ndarray
    min_friction_margin: float


@dataclass(frozen=True)
class SolutionFigureData:
    """The figures' view of a planar solution (the attribute names of `bimanual.Solution`).

    Attributes:
        name: the motion's name (``"1-3"``).
        start, goal: the task's end poses ``[x, y, phi]`` [m, m, rad].
        duration: the movement's duration ``T`` [s].
        t: the time grid [s]; p: the poses at its nodes; tau: each arm's joint torques [N m].
        joint_points: each arm's joint and palm positions ``(x, y)`` [m] at the first and the
            last node (``{side: (points at node 0, points at the last node)}``).
        handle_width: the distance between the palms [m]; mu: the friction coefficient.
        forces: the palm force curves; velocities: paper eq. 5 per significant component.
        radius: the signed radius of curvature of the handle's path [m] (None: straight).
        targets: the target poses the path figure draws, by id ``[x, y, phi]`` [m, m, rad]:
            those of the set the motion was named in (`figure_data`'s ``targets``).
    """

    name: str
    start: np.ndarray
    goal: np.ndarray
    duration: float
    t: np.ndarray
    p: np.ndarray
    tau: dict[str, np.ndarray]
    joint_points: dict[str, tuple[np.ndarray, np.ndarray]]
    handle_width: float
    mu: float
    forces: ForceCurves
    velocities: dict[str, np.ndarray]
    radius: float | None
    targets: dict[str, tuple[float, float, float]]

    def normalized_velocities(self) -> dict[str, np.ndarray]:
        """Paper eq. 5 for each significant component (as `bimanual.Solution`'s)."""
        return self.velocities


def figure_data(solution: Any, targets: Any = None) -> SolutionFigureData:
    """The `SolutionFigureData` of a planar ``solution`` (itself if it is one already), with
    the targets of ``targets`` (a `bimanual.targets.TargetSet` or a target file; default the
    shipped set, or those ``solution`` holds already if it is a `SolutionFigureData`)."""
    if isinstance(solution, SolutionFigureData):
        if targets is None:
            return solution
        return replace(solution, targets=dict(resolve_targets(targets).targets))
    f = solution.forces
    arms = solution.system.arms
    qs = {"left": solution.q_left, "right": solution.q_right}
    return SolutionFigureData(
        name=solution.task.name,
        start=np.array(solution.task.start, dtype=float),
        goal=np.array(solution.task.goal, dtype=float),
        duration=float(solution.task.duration),
        t=np.asarray(solution.t),
        p=np.asarray(solution.p),
        tau={side: np.asarray(solution.tau[side]) for side in SIDES},
        joint_points={
            side: (
                arms[side].joint_positions(qs[side][0]),
                arms[side].joint_positions(qs[side][-1]),
            )
            for side in SIDES
        },
        handle_width=float(solution.system.handle.width),
        mu=float(solution.system.mu),
        forces=ForceCurves(
            fint=np.asarray(f.fint),
            fn_left=np.asarray(f.fn_left),
            fn_right=np.asarray(f.fn_right),
            slip_limit_left=np.asarray(f.slip_limit_left),
            slip_limit_right=np.asarray(f.slip_limit_right),
            min_friction_margin=float(f.min_friction_margin),
        ),
        velocities=dict(solution.normalized_velocities()),
        radius=signed_radius_of_curvature(np.asarray(solution.p)[:, :2]),
        targets=dict(resolve_targets(targets).targets),
    )
