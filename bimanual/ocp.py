"""Minimum torque-change optimal control by multiple shooting (paper eq. 6-14): the planar solve.

State ``x = [p, pd, tau]`` (12), control ``u = taudot`` (6), piecewise constant on ``N``
intervals of length ``h = T / N``. Each interval is integrated by fixed-step RK4 (``substeps``
steps), the running cost ``integral of L dt`` together with the state. The problem:

    min   sum_k  integral_{t_k}^{t_k+1} L(x, u_k) dt
    s.t.  x_{k+1} = F(x_k, u_k)                        (continuity)
          p, pd fixed at both ends;  pdd(x_0), pdd(x_N) given      (boundary state)
          fint, shear, twist at each end: given or free
          mu fn_i - sqrt(ft_i^2 + fz_i^2) >= 0,  fn_i >= fn_min       (exact friction cones)
          a fn_i -+ mz_i >= 0                            (centre of pressure on the palm)
          q_lower <= IK(p) <= q_upper                    (URDF joint limits)
          |tau| <= tau_max                                (optional)

When an end's squeeze, shear and twist are all given, its torques follow from the inverse
dynamics at ``(p, pd, pdd)`` and are fixed by bounds (at rest: the static grip). When one of them
is free, the end torques are variables and the end constraints
``[pdd(x), fint(x), shear(x), twist(x), path(x)]`` hold the acceleration, the given internal
forces and the friction and palm limits (the free rows get infinite bounds). Both enter as
bounds, so a new boundary state never rebuilds the NLP (`bimanual.boundary`).

The interval model and the NLP are `bimanual.planar_nlp.IntervalModel` and
`bimanual.planar_nlp.ShootingProblem` (on the transcription of `bimanual.transcription`). The
NLP is built once per arm *structure* (`BimanualSystem.structure_key`), cost terms and options,
and solves every subject, handle, friction, duration (of the same RK4 substeps,
`default_substeps`) and boundary state of that structure. With ``compile`` the interval's kernels
are C code compiled once and cached on disk under `ShootingProblem.cache_key`, one library for
every ``N``; ``compile="auto"`` solves without the library while a background process compiles
it (`bimanual.nlp_cache`).
"""

from __future__ import annotations

import logging
import math
import numbers
import shutil
from collections import OrderedDict
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from .boundary import (  # noqa: F401  (the names of the boundary state, as before)
    EndCondition,
    _check_end_grip,
    _end_condition,
    _guess_internal,
    _resampled_guess,
    check_unique,
    end_states,
    initial_guess,
)
from .choices import HESSIANS, INFEASIBLE_SOLVER_STATUSES, SOLVERS, Hessian, Solver
from .costs import parse_cost, with_regularization
from .errors import InputError
from .planar_nlp import NU, NX, IntervalModel, ShootingProblem  # noqa: F401
from .solution import Solution
from .system import BimanualSystem
from .task import Task
from .transcription import RawResult, cached_problem, gauss_newton_hessian  # noqa: F401

logger = logging.getLogger(__name__)

MAX_STEP = 0.01  # s: longest RK4 step chosen automatically (dynamics residual ~1e-8 at 0.01 s)
MAX_NODES = 2000  # the NLP of 2000 intervals takes about 1 GB to build
MAX_INTEGRATION_STEPS = 20_000  # nodes x substeps: RK4 steps over the whole movement
DURATION_RANGE_S = (0.05, 60.0)  # movement times the model is meant for
MAX_FINT_N = 5000.0  # interaction force at the ends: far above any human grip


@dataclass(frozen=True)
class OcpOptions:
    """Options of the optimal control problem.

    Attributes:
        nodes: number of shooting intervals ``N`` (>= 10).
        solver: ``"ipopt"`` or ``"fatrop"``.
        substeps: RK4 steps per interval; ``None`` picks the fewest that keep each step at
            most `MAX_STEP` seconds long.
        fn_min: lower bound of each palm's normal force [N].
        cop_limit: keep the centre of pressure on the palm, ``|mz| <= a fn``.
        joint_limits: keep the URDF joint limits.
        torque_limit: optional bound ``|tau_j| <= torque_limit`` [N m].
        tolerance: IPOPT's convergence tolerance.
        max_iterations: iteration limit of the solver.
        hessian: ``"gauss-newton"`` (``J_r^T J_r`` of the least-squares cost residuals; the
            constraints' curvature is left out), ``"exact"`` or ``"limited-memory"`` (L-BFGS).
        compile: evaluate the NLP as compiled C code, a library cached on disk per arm
            structure, cost terms and graph options (see `ShootingProblem.cache_key`).
            ``True``: compile now when the library is missing (some 60 s of gcc) and wait.
            ``"auto"`` (the first-solve policy): use the library when it exists; else solve
            without it now and compile it in a background process for the next solves (of
            any subject, handle, ``mu`` or duration of that structure), in this process or
            another. ``False``: never. Without a C compiler ``"auto"`` is ``False``.
        print_level: IPOPT's print level (0 silent).
    """

    nodes: int = 100
    solver: Solver = "ipopt"
    substeps: int | None = None
    fn_min: float = 0.0
    cop_limit: bool = True
    joint_limits: bool = True
    torque_limit: float | None = None
    tolerance: float = 1e-8
    max_iterations: int = 500
    hessian: Hessian = "gauss-newton"
    compile: bool | str = "auto"
    print_level: int = 0

    def __post_init__(self) -> None:
        if not _is_integer(self.nodes) or not 10 <= self.nodes <= MAX_NODES:
            raise InputError(
                f"nodes must be an integer >= 10 and <= {MAX_NODES}, got {self.nodes!r}"
            )
        object.__setattr__(self, "nodes", int(self.nodes))
        if self.solver not in SOLVERS:
            raise InputError(f"solver must be one of {SOLVERS}, got {self.solver!r}")
        if self.substeps is not None:
            if not _is_integer(self.substeps) or self.substeps < 1:
                raise InputError(f"substeps must be a positive integer, got {self.substeps!r}")
            object.__setattr__(self, "substeps", int(self.substeps))
            if self.nodes * self.substeps > MAX_INTEGRATION_STEPS:
                raise InputError(
                    f"nodes x substeps = {self.nodes * self.substeps} RK4 steps is more than "
                    f"{MAX_INTEGRATION_STEPS}; use fewer nodes or a shorter duration"
                )
        if not np.isfinite(self.fn_min) or self.fn_min < 0:
            raise InputError(f"fn_min must be >= 0 N, got {self.fn_min!r}")
        if self.torque_limit is not None and not self.torque_limit > 0:
            raise InputError(f"torque_limit must be positive, got {self.torque_limit!r}")
        if self.compile not in (True, False, "auto"):
            raise InputError(f"compile must be True, False or 'auto', got {self.compile!r}")
        if self.hessian not in HESSIANS:
            raise InputError(f"hessian must be one of {HESSIANS}, got {self.hessian!r}")


def _is_integer(value: Any) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_))


# -- the main entry point ----------------------------------------------------------------------

_PROBLEMS: OrderedDict[tuple, ShootingProblem] = OrderedDict()
MAX_PROBLEMS = 4  # built NLPs kept alive per process, least recently used dropped first


def shooting_problem(
    system: BimanualSystem,
    weights: dict[str, float],
    options: OcpOptions,
    end_patterns: tuple = ((False,) * 3, (False,) * 3),
) -> tuple[ShootingProblem, bool]:
    """The NLP for this system, cost terms and options, built once per process.

    The in-process cache holds the `MAX_PROBLEMS` most recently used problems, keyed by the
    system's `BimanualSystem.structure_key` (not the system: another subject, handle, ``mu``
    or gravity of the same structure reuses the problem with its own ``theta``), the cost
    terms, the options and fatrop's pattern. The boundary
    state enters as bounds: it never rebuilds the NLP (with fatrop, which fixes which
    constraints are equalities when it is built, a new pattern of free internal conditions
    does). Returns the problem and whether it was already built (a warm build).
    """
    patterns = end_patterns if options.solver == "fatrop" else ((False,) * 3, (False,) * 3)
    key = (system.structure_key, tuple(weights), options, patterns)
    return cached_problem(
        _PROBLEMS, key, lambda: ShootingProblem(system, weights, options, patterns), MAX_PROBLEMS
    )


def default_substeps(duration: float, nodes: int) -> int:
    """RK4 steps per interval when ``substeps`` is not given: the fewest that keep each step at
    most `MAX_STEP` long, ``ceil(T / (N MAX_STEP))``.

    The substeps shape the NLP's graph (they are in its cache key), the duration does not (it
    is the parameter ``h = T / N``): one NLP serves every duration of the same count, e.g. with
    ``N = 100`` all durations up to 1 s (1 step), those in (1, 2] s (2 steps), and so on.
    """
    return max(1, math.ceil(duration / nodes / MAX_STEP - 1e-9))


def _checked_options(
    system: Any,
    task: Any,
    nodes: int | None,
    solver: str | None,
    options: OcpOptions | None,
    option_values: dict[str, Any],
) -> OcpOptions:
    """The options of a solve, after checking the arguments (all before any build or solve).

    ``nodes``, ``solver`` and ``option_values`` set single fields; given with ``options`` they
    must agree with it (a conflict is an `InputError` naming both).
    """
    if not isinstance(system, BimanualSystem):
        raise InputError(f"system must be a BimanualSystem, got {type(system).__name__}")
    if not isinstance(task, Task):
        raise InputError(
            f"task must be a Task (e.g. Task.parse_motion('1-3')), got {type(task).__name__}"
        )
    if options is not None and not isinstance(options, OcpOptions):
        raise InputError(f"options must be an OcpOptions, got {type(options).__name__}")
    low, high = DURATION_RANGE_S
    if not low <= task.duration <= high:
        raise InputError(f"duration must lie in [{low:g}, {high:g}] s, got {task.duration:g} s")
    given_fint = [f for f in task.fint if f is not None]  # None: free, chosen by the solve
    if given_fint and max(given_fint) > MAX_FINT_N:
        raise InputError(f"fint must be <= {MAX_FINT_N:g} N, got {max(given_fint):g} N")
    if task.at_rest and np.allclose(task.start, task.goal, rtol=0.0, atol=1e-9):
        raise InputError(f"start and goal are the same pose {list(task.start)}: nothing to move")
    unknown = sorted(set(option_values) - set(OcpOptions.__dataclass_fields__))
    if unknown:
        raise InputError(
            f"unknown option(s) {', '.join(unknown)}; options: "
            f"{', '.join(OcpOptions.__dataclass_fields__)}"
        )
    given = dict(option_values)
    for name, value in (("nodes", nodes), ("solver", solver)):
        if value is not None:
            given[name] = value
    if options is None:
        values = {**asdict(OcpOptions()), **given}
    else:
        values = asdict(options)
        for name, value in given.items():
            if value != values[name]:
                raise InputError(
                    f"{name}={value!r} conflicts with options.{name}={values[name]!r}; "
                    "give it in one place"
                )
    if values["solver"] == "fatrop" and values["hessian"] == "gauss-newton":
        values["hessian"] = "exact"  # fatrop takes no custom Hessian; it uses the exact one
    nodes = values["nodes"]
    if not _is_integer(nodes) or nodes < 10:
        OcpOptions(**{**values, "substeps": None})  # raises the message on nodes
    if values.get("substeps") is None:
        values["substeps"] = default_substeps(task.duration, nodes)
    if values.get("compile") == "auto" and not (shutil.which("gcc") or shutil.which("cc")):
        values["compile"] = False
    return OcpOptions(**values)


def solve(
    system: BimanualSystem,
    task: Task,
    cost: str | dict[str, float] = "torque_change",
    nodes: int | None = None,
    solver: Solver | None = None,
    warm_start: Solution | None = None,
    options: OcpOptions | None = None,
    **option_values: Any,
) -> Solution:
    """Predict the movement and palm forces of ``task`` with the optimal control model.

    Args:
        system: the two arms and the object.
        task: the boundary state at both ends (pose, velocity, acceleration, internal forces,
            each internal force given or free) and the duration.
        cost: a cost name, a weighted sum such as ``"torque_change+0.1*min_jerk"``, or a dict
            (see `bimanual.costs`); default the paper's minimum torque-change.
        nodes: number of shooting intervals ``N`` (default 100).
        solver: ``"ipopt"`` (default) or ``"fatrop"``.
        warm_start: a previous solution to start from (resampled to ``nodes``).
        options: all options at once; ``nodes``, ``solver`` and ``option_values`` set single
            fields instead, and given together with ``options`` they must agree with it.

    Returns:
        A checked `Solution`; ``status`` is ``"solved"`` only when the
        solver converged and every check of `TOLERANCES` holds.

    Raises:
        InputError: bad task or options, unreachable start or goal (before any solve).
        InputError: free internal conditions that leave the optimum non-unique.
        InfeasibleProblemError: the end grips violate friction or centre-of-pressure limits.
    """
    if type(system).__name__ == "SpatialSystem":  # arms in 3-D: the full-coordinate problem
        from .spatial.ocp import solve as solve_spatial

        return solve_spatial(system, task, cost=cost, nodes=nodes, options=options, **option_values)
    options = _checked_options(system, task, nodes, solver, options, option_values)
    weights = with_regularization(parse_cost(cost))
    check_unique(system, task)
    start, goal = end_states(system, task)
    if warm_start is not None:
        guess = _resampled_guess(warm_start, options.nodes)
        guess[NX:] /= task.duration
    else:
        guess = initial_guess(system, task, options.nodes)
    problem, warm = shooting_problem(system, weights, options, (start.pattern(), goal.pattern()))
    raw = problem.solve(start, goal, task.duration, guess, weights, system)
    states, controls = raw.w[:NX].T, raw.w[NX:, :-1].T
    solution = Solution.from_nodes(
        system,
        task,
        states,
        controls,
        cost=weights,
        solver=options.solver,
        objective=raw.objective,
        iterations=raw.iterations,
        build_time=0.0 if warm else problem.build_time,
        solve_time=raw.solve_time,
        solver_status=raw.return_status,
        options={
            **asdict(options),
            "warm_build": warm,
            "cold_build_time_s": problem.build_time,
            "compiled": raw.compiled,
        },
    )
    if not np.all(np.isfinite(raw.w)):  # nothing to check on a diverged iterate
        solution.status = "failed"
        solution.message = (
            f"{options.solver}: {raw.return_status}; its last iterate is not finite (not checked)"
        )
        return solution
    solution.check(options.fn_min, options.cop_limit)
    failed = solution.failed_checks()
    if raw.success and not failed:
        solution.status, solution.message = "solved", f"{options.solver}: {raw.return_status}"
        return solution
    infeasible = raw.return_status in INFEASIBLE_SOLVER_STATUSES
    solution.status = "infeasible" if infeasible else "failed"
    worst = failed[0] if failed else None
    binding = _binding_constraints(problem, raw)
    detail = (
        f"; failed check {worst.name} = {worst.value:.3g} (tolerance {worst.tolerance:g})"
        + (f" ({worst.detail})" if worst.detail else "")
        if worst
        else ""
    )
    solution.message = (
        f"{options.solver}: {raw.return_status}{detail}; binding constraints: {binding}"
    )
    return solution


def _binding_constraints(problem: ShootingProblem, raw: RawResult) -> str:
    """Names of the path-constraint families with the largest multipliers."""
    n, names = problem.options.nodes, problem.path_constraint_names()
    first = NX + problem.interval.end_size  # defect 0 and the start's end constraints
    stages = np.abs(raw.constraint_multipliers[first : first + (n - 1) * (NX + len(names))])
    multipliers = stages.reshape(n - 1, NX + len(names))[:, NX:]
    families: dict[str, float] = {}
    for j, name in enumerate(names):
        family = name.rsplit("_", 1)[0] if name.startswith("joint_limit") else name
        families[family] = max(families.get(family, 0.0), float(multipliers[:, j].max()))
    active = [k for k, v in sorted(families.items(), key=lambda kv: -kv[1]) if v > 1e-6]
    return ", ".join(active[:3]) or "none"
