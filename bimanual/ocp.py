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
import shutil
from collections import OrderedDict
from dataclasses import replace
from typing import Any

import numpy as np

from . import grip_models
from .boundary import (  # noqa: F401  (the names of the boundary state, as before)
    EndCondition,
    _check_end_grip,
    _end_condition,
    _guess_internal,
    _resampled_guess,
    check_unique,
    end_states,
    initial_guess,
    with_grip_ends,
)
from .choices import Solver
from .costs import check_cost_options, parse_cost, with_regularization
from .errors import InputError
from .interrupts import watch_sigint
from .options import PLANAR, OcpOptions, default_substeps, gather_options  # noqa: F401
from .planar_nlp import (  # noqa: F401
    KERNEL_OPTIONS,
    NU,
    NX,
    IntervalModel,
    ShootingProblem,
    planar_options,
)
from .solution import Solution
from .system import BimanualSystem
from .task import Task
from .transcription import RawResult, cached_problem  # noqa: F401
from .transcription.solver import outcome

logger = logging.getLogger(__name__)

DURATION_RANGE_S = (0.05, 60.0)  # movement times the model is meant for
MAX_FINT_N = 5000.0  # interaction force at the ends: far above any human grip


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
    terms, the options (not the arm weights and viscosities: parameters) and fatrop's pattern.
    The boundary
    state enters as bounds: it never rebuilds the NLP (with fatrop, which fixes which
    constraints are equalities when it is built, a new pattern of free internal conditions
    does). Returns the problem and whether it was already built (a warm build).
    """
    # the arm weights and viscosities are parameters (`ShootingProblem.parameters`): one NLP
    # serves all of them
    options = replace(planar_options(options), viscosity=None, arm_weights=None)
    patterns = end_patterns if options.solver == "fatrop" else ((False,) * 3, (False,) * 3)
    # the grip model's numbers are parameters of the NLP: one problem serves all of them
    shape = replace(options, **dict.fromkeys(grip_models.PARAMETER_NAMES))
    key = (system.structure_key, tuple(weights), shape, patterns)
    return cached_problem(
        _PROBLEMS, key, lambda: ShootingProblem(system, weights, options, patterns), MAX_PROBLEMS
    )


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
    low, high = DURATION_RANGE_S
    if not low <= task.duration <= high:
        raise InputError(f"duration must lie in [{low:g}, {high:g}] s, got {task.duration:g} s")
    given_fint = [f for f in task.fint if f is not None]  # None: free, chosen by the solve
    if given_fint and max(given_fint) > MAX_FINT_N:
        raise InputError(f"fint must be <= {MAX_FINT_N:g} N, got {max(given_fint):g} N")
    if task.at_rest and np.allclose(task.start, task.goal, rtol=0.0, atol=1e-9):
        raise InputError(f"start and goal are the same pose {list(task.start)}: nothing to move")
    options = planar_options(gather_options(options, nodes=nodes, solver=solver, **option_values))
    if options.substeps is None:
        options = replace(options, substeps=default_substeps(task.duration, options.nodes))
    if options.compile == "auto" and not (shutil.which("gcc") or shutil.which("cc")):
        options = replace(options, compile=False)
    return options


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
    options = _checked_options(system, task, nodes, solver, options, option_values)
    given = parse_cost(cost)
    check_cost_options(given, options.viscosity, options.arm_weights)
    weights = with_regularization(given)
    task = with_grip_ends(system, task, options)
    check_unique(system, task)
    start, goal = end_states(system, task)
    if warm_start is not None:
        if not isinstance(warm_start, Solution):
            raise InputError(
                f"warm_start must be a Solution of this system, got {type(warm_start).__name__}"
            )
        guess = _resampled_guess(warm_start, options.nodes)
        guess[NX:] /= task.duration
    else:
        guess = initial_guess(system, task, options.nodes)
    with watch_sigint() as interrupted:  # a Ctrl-C that CasADi swallows while it builds, too
        problem, warm = shooting_problem(
            system, weights, options, (start.pattern(), goal.pattern())
        )
        multipliers = _warm_multipliers(warm_start, problem, weights)
        raw = problem.solve(
            start, goal, task.duration, guess, weights, system, options, multipliers
        )
    if interrupted():
        raise KeyboardInterrupt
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
            **PLANAR.recorded(options),
            "warm_build": warm,
            "cold_build_time_s": problem.build_time,
            "compiled": raw.compiled,
            "warm_start": _warm_kind(warm_start, raw),
        },
    )
    solution.multipliers = _multipliers_of(problem, weights, raw)
    if not np.all(np.isfinite(raw.w)):  # nothing to check on a diverged iterate
        solution.status = "failed"
        solution.message = (
            f"{options.solver}: {raw.return_status}; its last iterate is not finite (not checked)"
        )
        return solution
    solution.check(options, rate=problem.used_kernels.rate)  # compiled, if its kernels are
    failed = solution.failed_checks()
    binding = None if raw.success and not failed else _binding_constraints(problem, raw)
    solution.status, solution.message = outcome(
        options.solver, raw.success, raw.return_status, failed, binding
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


# -- warm starts -----------------------------------------------------------------------------


def _nlp_identity(problem: ShootingProblem, weights: dict[str, float]) -> tuple:
    """What two solves must share for one's multipliers to start the other: the arm
    structure, the cost terms, the kernels' options, ``N``, the RK4 substeps and the solver."""
    o = problem.options
    shape = tuple(getattr(o, name) for name in KERNEL_OPTIONS)
    solver = (o.nodes, o.substeps, o.solver, o.hessian)
    return (problem.system.structure_key, tuple(weights), shape, *solver)


def _multipliers_of(problem: ShootingProblem, weights: dict[str, float], raw: RawResult):
    """``Solution.multipliers`` of a solve: its NLP's identity and IPOPT's ``lam_x``,
    ``lam_g`` (``None`` when the solver gives no bound multipliers or they are not finite)."""
    lam_x, lam_g = raw.variable_multipliers, raw.constraint_multipliers
    if lam_x is None or not (np.all(np.isfinite(lam_x)) and np.all(np.isfinite(lam_g))):
        return None
    return {"nlp": _nlp_identity(problem, weights), "lam_x": lam_x, "lam_g": lam_g}


def _warm_multipliers(
    warm_start: Solution | None, problem: ShootingProblem, weights: dict[str, float]
) -> tuple[np.ndarray, np.ndarray] | None:
    """The multipliers of ``warm_start`` to start this solve from, when it solved this NLP
    (`_nlp_identity`) with IPOPT; else ``None`` (a primal warm start only)."""
    given = getattr(warm_start, "multipliers", None)
    if not given or not problem.takes_multipliers:
        return None
    if given["nlp"] != _nlp_identity(problem, weights):
        return None
    sizes = (problem.solver.size1_in("lbx"), problem.solver.size1_in("lbg"))
    if (given["lam_x"].size, given["lam_g"].size) != sizes:  # torque limits, say: another NLP
        return None
    return given["lam_x"], given["lam_g"]


def _warm_kind(warm_start: Solution | None, raw: RawResult) -> str:
    """How a solve started: ``"cold"`` (the quintic guess), ``"primal"`` (a previous
    solution's states and controls) or ``"primal-dual"`` (and its multipliers)."""
    if warm_start is None:
        return "cold"
    return "primal-dual" if raw.warm_started else "primal"
