"""The inner solves of an identification: every trial predicted at every weight of the grid.

For trial ``i`` and grid point ``g`` (weights ``w`` on the simplex, `bimanual.weight_simplex`)
the inner problem minimises ``sum_k max(w_k, MINIMUM_WEIGHT) J_k / J_k*(i)``; first the corners
(one term alone, which give the scales ``J_k*(i)``), then the other points in grid order.

**Warm starts** (``warm_start=True``, the default). The inner problems of one trial differ only
in their weights, which are parameters of one NLP: a solve starts from the solution of the
*nearest solved grid point of the same trial* (Euclidean distance of the weights; of equal
distances the first point in grid order), its states, controls and IPOPT's multipliers
(`bimanual.ocp.solve`), and the corners after the first start from the first corner of their
trial. The first corner of a trial starts from the first corner of the nearest trial before it
(`task_distance`: start and goal poses and duration), the first trial's from the quintic guess. The
order is fixed (trials in order within each grid point), so the starts, and the results, depend
on nothing but the inputs. A warm solve that does not end ``solved`` is solved again from the
quintic guess, and the cold result is kept (`bimanual.warm_starts.warm_or_cold`).
``warm_start_from[g][i]`` records where each solve started, ``[grid point, trial]`` (``None``:
the quintic guess); ``identify.json`` gives the grid point by its weights, since it records
only the usable points.

On the benchmark's ten trials (``benchmarks/predict.py``) warm and cold solves reach the same
optima: the same objectives to rounding (see the benchmark's ``--check-cold``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from .costs import cost_parameter_values
from .experiment.analysis import TrialResult
from .fit_metrics import fit_metrics
from .fit_profiles import model_profiles, trial_profiles
from .ocp import NX, solve
from .protocols import stacked
from .solution import Solution
from .system import BimanualSystem
from .task import Task
from .warm_starts import warm_or_cold  # noqa: F401 (re-exported)

MINIMUM_WEIGHT = 1e-3  # every term keeps this weight: each inner problem stays well posed


@dataclass
class GridSolves:
    """Every inner solve: ``solutions[g, i]``, ``errors[g, i]`` (``fit_error``, NaN when not
    solved), the per-trial ``scales`` ``{term: J_k*(i)}`` and ``warm_start_from[g][i]``."""

    solutions: dict[tuple[int, int], Solution]
    errors: np.ndarray
    scales: list[dict[str, float]]
    warm_start_from: list[list[list[int] | None]]


def mix_weights(point: np.ndarray, names: list[str], scale: dict[str, float]) -> dict[str, float]:
    """The inner problem's raw weights ``max(w_k, MINIMUM_WEIGHT) / J_k*`` at ``point``."""
    return {t: float(max(point[k], MINIMUM_WEIGHT) / scale[t]) for k, t in enumerate(names)}


def solve_mix(
    system: BimanualSystem,
    task: Task,
    weights: dict[str, float],
    nodes: int,
    options: dict[str, Any],
    warm: Solution | None,
) -> tuple[Solution, bool]:
    """One inner solve of ``task`` with the cost ``weights``, from ``warm`` (cold when it is
    ``None``, or when that start does not end solved: `warm_or_cold`); returns the solution and
    whether the warm start was kept."""
    return warm_or_cold(
        lambda guess: solve(system, task, cost=weights, nodes=nodes, warm_start=guess, **options),
        warm,
    )


def solve_grid(
    system: BimanualSystem,
    tasks: list[Task],
    trials: list[TrialResult],
    names: list[str],
    points: np.ndarray,
    corners: list[int],
    nodes: int,
    options: dict[str, Any],
    warm_start: bool = True,
    report: Callable[[str], None] = lambda what: None,
) -> GridSolves:
    """Solve every trial at every grid point (see the module); ``report(what)`` after each."""
    solutions: dict[tuple[int, int], Solution] = {}
    origin: list[list[list[int] | None]] = [[None] * len(trials) for _ in points]

    def solve_at(g: int, i: int, weights: dict[str, float], start: tuple | None) -> Solution:
        warm = solutions[start] if warm_start and start is not None else None
        solution, kept = solve_mix(system, tasks[i], weights, nodes, options, warm)
        origin[g][i] = list(start) if kept else None
        solutions[g, i] = solution
        return solution

    scales: list[dict[str, float]] = [{} for _ in trials]
    term_values = None
    for k, name in enumerate(names):  # the corners: one term alone, and each term's scale
        for i in range(len(trials)):
            unit = {t: (1.0 if t == name else MINIMUM_WEIGHT) for t in names}
            start = (corners[0], i) if k else nearest_trial(tasks, i, corners[0], solutions)
            solution = solve_at(corners[k], i, unit, start)
            if term_values is None:
                term_values = TermValues(system, names, solved_options(solution))
            scales[i][name] = term_values(solution)[name]
            report(f"trial {i + 1}: {name} alone")
    errors = np.full((len(points), len(trials)), np.nan)
    observed = [trial_profiles(t) for t in trials]
    for (g, i), solution in solutions.items():
        errors[g, i] = fit_error(solution, trials[i], observed[i])
    for g, point in enumerate(points):
        if g in corners:
            continue
        for i in range(len(trials)):
            start = nearest_solved(points, g, i, solutions)
            source = None if start is None else (start, i)
            solution = solve_at(g, i, mix_weights(point, names, scales[i]), source)
            errors[g, i] = fit_error(solution, trials[i], observed[i])
            report(f"trial {i + 1}: weights {np.round(point, 3).tolist()}")
    return GridSolves(solutions, errors, scales, origin)


class TermValues:
    """Each cost term's integral over a solution, with the NLP's own quadrature."""

    def __init__(self, system: BimanualSystem, terms: list[str], options):
        from .planar_nlp import IntervalModel, grip_numbers

        self.terms = terms
        self.interval = IntervalModel(system, {t: 1.0 for t in terms}, options)
        # the system's numbers, then the grip model's: the parameters of the interval functions
        self.theta = np.r_[system.theta, grip_numbers(options)]
        # after the term weights: the arm weights and viscosities (`bimanual.costs`)
        self.cost_parameters = cost_parameter_values(
            getattr(options, "viscosity", None), getattr(options, "arm_weights", None)
        )

    def __call__(self, solution: Solution) -> dict[str, float]:
        n = solution.nodes
        states = np.hstack([solution.p, solution.pd, stacked(solution.tau)]).T
        controls = stacked(solution.taudot)[:n].T
        h = solution.t[1] - solution.t[0]
        mapped = self.interval.cost_residual.map(n)
        out = {}
        for k, term in enumerate(self.terms):
            unit = np.r_[np.eye(len(self.terms))[k], self.cost_parameters]
            residual = np.array(mapped(states[:NX, :n], controls, h, ca.DM(unit), self.theta))
            out[term] = float(0.5 * np.sum(residual**2))
        return out


def solved_options(solution: Solution):
    """The `bimanual.OcpOptions` a solution was solved with (its recorded fields)."""
    from .ocp import OcpOptions

    values = {k: v for k, v in solution.options.items() if k in OcpOptions.__dataclass_fields__}
    return OcpOptions(**values)


def fit_error(solution: Solution, trial: TrialResult, observed) -> float:
    """The ``fit_error`` of a solution to a trial whose profiles are ``observed``."""
    return float(fit_metrics(model_profiles(solution, trial), observed)["fit_error"])


def nearest_solved(points: np.ndarray, g: int, i: int, solutions) -> int | None:
    """The grid point nearest to ``points[g]`` (Euclidean) whose solve for trial ``i`` ended
    ``solved``; of equal distances the first in grid order; ``None`` when there is none."""
    solved = [
        (float(np.linalg.norm(points[h] - points[g])), h)
        for (h, j), solution in solutions.items()
        if j == i and solution.status == "solved"
    ]
    return min(solved)[1] if solved else None


def task_distance(a: Task, b: Task) -> float:
    """How far apart two trials' tasks are: the Euclidean norm of the differences of their start
    and goal poses ``[x, y, phi]`` (m, rad) and durations (s), one vector."""
    difference = np.r_[np.subtract(a.start, b.start), np.subtract(a.goal, b.goal)]
    return float(np.linalg.norm(np.r_[difference, a.duration - b.duration]))


def nearest_trial(tasks: list[Task], i: int, g: int, solutions) -> tuple[int, int] | None:
    """``(g, j)``: of the trials before ``i`` whose grid point ``g`` ended ``solved``, the one
    whose task is nearest to trial ``i``'s (`task_distance`; of equal distances the first)."""
    solved = [
        (task_distance(tasks[i], tasks[j]), j)
        for j in range(i)
        if (g, j) in solutions and solutions[g, j].status == "solved"
    ]
    return (g, min(solved)[1]) if solved else None
