"""Minimum torque change of two spatial arms in full coordinates, by multiple shooting.

State ``x = [p, q_l, q_r, pd, qd_l, qd_r, tau_l, tau_r]`` (`SpatialSystem`), control
``u = taudot`` piecewise constant on ``N`` intervals of ``h = T / N``, each integrated by RK4
(``substeps`` steps) of the closed-chain dynamics. The problem:

    min   1/2 sum_k h (w_l |u_k,l|^2 + w_r |u_k,r|^2)   (= 1/2 integral |taudot|^2 dt, exact;
                                                         arm weights w_l, w_r default 1)
    s.t.  x_{k+1} = F(x_k, u_k)                         (continuity)
          closure(x_0) = 0                              (both palms on the handle)
          p fixed at both ends, pd_0 = 0, qd = 0 at both ends (rest)
          tau(x_0) = g(q_0) + J(q_0)^T w_start,  tau(x_N) = g(q_N) + J(q_N)^T w_goal  (end grips)
          at nodes 1..N-1, planar arms: mu fn - |(ft, fz)| >= 0, fn >= fn_min, a fn -+ mz >= 0;
          spatial arms: the palm rectangle's wrench cone with the corners' Coulomb cones
          replaced by inscribed 8-gon pyramids, w = V l with l >= 0 (a subset of the exact cone,
          `bimanual.spatial.contact`), fn >= fn_min, and the palms hold the handle level
          (the handle free in SE(3), ``object_motion="se3"``: no hold rows, its Newton-Euler
          equation is part of the dynamics; p fixed level at z = 0 at both ends)
          q, qd, tau inside the URDF's position, velocity and effort limits

**Closure at every node.** The dynamics keeps the closure's acceleration ``J qdd + d = A pdd + b``
exactly, so a state that closes at node 0 closes along the whole RK4 trajectory up to the
integration error. Imposing the closure again at nodes 1..N as equalities would repeat (up to
that error) what continuity already imposes, which makes the constraint Jacobian rank deficient;
it is therefore imposed at node 0 and *checked* at every node by Pinocchio's forward
kinematics (`SpatialSolution.check`, drift below 1e-8 m at the default step).

**Derivatives.** For spatial arms the constraint Jacobian is assembled by the transcription
(`bimanual.transcription.shooting`) from the 3-D interval model's kernels
(`bimanual.spatial.interval`): each interval's RK4 step and each node's palm wrenches
come with their Jacobians by the implicit function theorem (`bimanual.spatial.step`), the step,
the path and their Jacobians compiled to C (`bimanual.spatial.kernels`); the Hessian is
Gauss-Newton's (the cost's, constant). ``derivatives="ad"`` differentiates the explicit ODE by
CasADi instead (needed by the exact Hessian; the same Jacobian to rounding,
tests/test_spatial_step.py).

The planar model is the special case: for planar arms this problem has the same unknowns after
elimination of ``q`` (the closure fixes it), the same dynamics, cost, discretisation and
constraints as `bimanual.ocp`, so it has the same optimum (tests/test_spatial.py).
"""

from __future__ import annotations

import logging
from dataclasses import replace
from typing import Any

import numpy as np

from .. import grip_models
from ..contact import palm_wrench_components
from ..costs import check_cost_options, cost_parameter_values, parse_cost
from ..errors import InfeasibleProblemError, InputError, OptionError
from ..options import SPATIAL, OcpOptions, gather_options
from ..task import END_DERIVATIVES, Task
from ..transcription.solver import outcome, run_solver
from .guess import end_wrenches, initial_guess, null_directions, resampled_guess
from .problem import (  # noqa: F401  (the names of the 3-D NLP, as before)
    CONE_SMOOTHING_N,
    HESSIAN_REGULARIZATION,
    STATE_REGULARIZATION,
    SpatialProblem,
    corner_variables,
    ray_matrix,
    spatial_problem,
    wrench_cone_matrix,
)
from .system import SIDES, SpatialSystem

logger = logging.getLogger(__name__)


def spatial_options(options: OcpOptions | None = None) -> OcpOptions:
    """``options`` with every option of the 3-D model set (`bimanual.options.SPATIAL`).

    ``compile="auto"`` is ``True`` here (the closed-chain kernels take seconds of gcc); the
    derivatives not given are ``"ad"`` with the exact Hessian, else ``"implicit"``; the exact
    Hessian with ``derivatives="implicit"`` is refused (it needs second derivatives).
    """
    given = (options or OcpOptions()).given()
    if given.get("grip") == "chance":  # no load rate in the 3-D path constraints
        if given.get("timing_error", 0.0) != 0.0:
            raise OptionError(
                "timing_error",
                given["timing_error"],
                "3-D model",
                "its path constraints carry no rate of the palms' load; give timing_error=0",
            )
        options = replace(options, timing_error=0.0)
    options = SPATIAL.resolve(options)
    if options.compile == "auto":
        options = replace(options, compile=True)
    if options.derivatives is None:
        options = replace(options, derivatives="ad" if options.hessian == "exact" else "implicit")
    if options.derivatives == "implicit" and options.hessian == "exact":
        raise OptionError(
            "hessian",
            "exact",
            "3-D model with derivatives='implicit'",
            "the exact Hessian needs derivatives='ad' (second derivatives)",
        )
    return options


def SpatialOptions(**values: Any) -> OcpOptions:  # noqa: N802 - the former class's name
    """`OcpOptions` with the 3-D model's defaults filled in (`spatial_options`)."""
    return spatial_options(OcpOptions(**values))


def check_cost(cost) -> None:
    """Refuse every cost but the torque change (`OptionError` naming the cost and why).

    ``commanded_torque_change`` needs the joint accelerations ``qdd(x)`` of the closed chain in
    the cost residual; the 3-D cost kernels are those of a control-only residual ``sqrt(h) u``
    (exact, constant Gauss-Newton Hessian), and the closed chain's ``qdd`` would need the
    implicit-function derivatives in the cost as well: solve it with the planar model.
    """
    weights = parse_cost(cost)
    if weights == {"torque_change": 1.0}:  # per-arm weights: the option arm_weights
        return
    if "commanded_torque_change" in weights:
        raise OptionError(
            "cost",
            cost,
            "3-D model",
            "commanded_torque_change needs the closed chain's joint accelerations in the cost, "
            "which the 3-D cost kernels (sqrt(h) u only) do not have; use the planar model",
        )
    raise OptionError(
        "cost", cost, "3-D model", "it minimises the torque change only, cost='torque_change'"
    )


def check_task(system: SpatialSystem, task: Task) -> None:
    """Refuse what the 3-D model does not solve: a task that does not start and end at rest, or
    an internal force left free (`OptionError` naming the task's field)."""
    if not isinstance(task, Task):
        raise InputError(f"task must be a Task, got {type(task).__name__}")
    for name in END_DERIVATIVES:
        value = [float(v) for v in getattr(task, name)]
        if any(v != 0.0 for v in value):
            raise OptionError(name, value, "3-D model", "it solves tasks at rest at both ends")
    for key in ("fint", "shear", "twist"):
        if any(v is None for v in getattr(task, key)):
            raise OptionError(key, "free", "3-D model", f"{key} must be given at both ends")


def _cone_name(options: OcpOptions) -> str:
    if options.contact == "closed-form":
        return "friction pyramids of mu / sqrt(2) inscribed in the corners' Coulomb cones"
    return f"{options.friction_facets}-gon pyramids inscribed in the corners' Coulomb cones"


def _grip_rows_at_end(system: SpatialSystem, pose, fint, shear, twist, options) -> float:
    """The least of the grip model's rows [N] for both palms holding the handle at rest at
    ``pose`` with the internal components ``fint, shear, twist`` (`SpatialSystem.end_wrenches`)."""
    values = grip_models.values_of(options)
    world = system.end_wrenches(pose, fint, shear, twist)
    palms = {}
    for side in SIDES:
        rotation, _ = system.palm_target(system.motion.embed(pose), side)
        palm = np.r_[rotation.T @ world[side][:3], rotation.T @ world[side][3:]]
        parts = palm_wrench_components(palm, side)
        palms[side] = (parts["fn"], parts["ft"], parts["fz"])
    return grip_models.grip_margin(options.grip, values, palms, system.mu, system.handle.mass)


def least_end_squeeze(system: SpatialSystem, pose, shear, twist, options: OcpOptions) -> float:
    """The least ``fint`` [N] holding the handle at rest at ``pose`` with the given shear and
    twist inside the grip model's rows (Brent's method: they rise with the squeeze), inside the
    cone the problem uses (`cone_least_squeeze`) and with ``fn_min``."""
    from scipy.optimize import brentq

    high = 5000.0
    rows = lambda fint: _grip_rows_at_end(system, pose, fint, shear, twist, options)  # noqa: E731
    if rows(high) < 0:
        raise InfeasibleProblemError(
            f"grip model {options.grip}: no squeeze up to {high:g} N holds the handle at {pose}"
        )
    least = 0.0 if rows(0.0) >= 0 else float(brentq(rows, 0.0, high, xtol=1e-12))
    return max(least, cone_least_squeeze(system, pose, shear, twist, options), 2 * options.fn_min)


def with_spatial_grip_ends(system: SpatialSystem, task: Task, options: OcpOptions) -> Task:
    """``task`` with the grip model's ends (as the planar `bimanual.boundary.with_grip_ends`):
    the default end squeezes become the least the model and the problem's cone admit there
    (`least_end_squeeze`); given end grips must keep the model's rows (`InfeasibleProblemError`
    naming the least)."""
    grip = options.grip
    if grip == "coulomb":
        return task
    ends = [
        ((task.start, task.goal)[k], *(getattr(task, key)[k] for key in ("shear", "twist")))
        for k in (0, 1)
    ]
    if task.fint_is_default:
        task = task.with_default_fint(*(least_end_squeeze(system, *end, options) for end in ends))
    for k, where in enumerate(("start", "goal")):
        pose, shear, twist = ends[k]
        fint = task.fint[k]
        margin = _grip_rows_at_end(system, pose, fint, shear, twist, options)
        if margin < -1e-9:
            needed = least_end_squeeze(system, pose, shear, twist, options)
            raise InfeasibleProblemError(
                f"grip model {grip}: the grip at the {where} (fint = {fint:g} N) is outside the "
                f"model's limit by {-margin:.3g} N; it needs fint >= {needed:.4g} N there "
                "(leave fint out to get it)"
            )
    return task


def cone_least_squeeze(system: SpatialSystem, pose, shear, twist, options: OcpOptions) -> float:
    """The least ``fint`` [N] whose end grip at ``pose`` lies in the cone the problem uses (0
    for planar arms and the ``corners`` contact, whose cones `check_end_grips` does not test):
    the wrench is affine in ``fint``, ``w = w_0 + fint w_1``, so each row ``c`` of the cone asks
    ``fint >= -c w_0 / c w_1`` where ``c w_1 > 0``."""
    if system.planar or options.contact == "corners":
        return 0.0
    cone = wrench_cone_matrix(system, options)
    least = 0.0
    grips = [system.end_wrenches(pose, f, shear, twist) for f in (0.0, 1.0)]
    for side in SIDES:
        rotation, _ = system.palm_target(system.motion.embed(pose), side)
        palm = [np.r_[rotation.T @ g[side][:3], rotation.T @ g[side][3:]] for g in grips]
        base, slope = cone @ palm[0], cone @ (palm[1] - palm[0])
        rising = slope > 1e-12
        if rising.any():
            least = max(least, float(np.max(-base[rising] / slope[rising])))
    return least


def check_end_grips(system: SpatialSystem, task: Task, options: OcpOptions) -> None:
    """Refuse end grips outside the cone the problem uses (`InfeasibleProblemError`, naming the
    interaction force the grip needs). A grip's wrench is affine in ``fint``,
    ``w = w_0 + fint w_1``, so each cone row gives the least ``fint`` in closed form."""
    if system.planar or options.contact == "corners":
        return
    cone = wrench_cone_matrix(system, options)
    for k, where in enumerate(("start", "goal")):
        pose = (task.start, task.goal)[k]
        fint, shear, twist = (getattr(task, key)[k] for key in ("fint", "shear", "twist"))
        grips = [system.end_wrenches(pose, f, shear, twist) for f in (fint, 0.0, 1.0)]
        for side in SIDES:
            rotation, _ = system.palm_target(system.motion.embed(pose), side)
            palm = [np.r_[rotation.T @ g[side][:3], rotation.T @ g[side][3:]] for g in grips]
            if (cone @ palm[0]).min() >= -1e-9:
                continue
            base, slope = cone @ palm[1], cone @ (palm[2] - palm[1])
            rising = slope > 1e-12
            needed = np.max(-base[rising] / slope[rising]) if rising.any() else np.inf
            raise InfeasibleProblemError(
                f"wrench cone: with mu = {system.mu:g} the {side} palm's grip at the {where} "
                f"(fint = {fint:g} N) is outside its cone ({_cone_name(options)}); it needs "
                f"fint >= {needed:.2f} N (or a larger mu)"
            )


def solve(
    system: SpatialSystem,
    task: Task,
    cost: str | dict[str, float] = "torque_change",
    nodes: int | None = None,
    solver: str | None = None,
    warm_start: Any = None,
    options: OcpOptions | None = None,
    **option_values: Any,
):
    """Predict the movement of a 3-D system (`bimanual.solve` hands 3-D systems here).

    Only the minimum torque-change cost and tasks at rest with given internal forces are
    supported in 3-D; every option of `bimanual.options.SPATIAL` is, and any other is an
    `InputError` naming it. ``warm_start``: a `SpatialSolution` of this system whose nodes,
    resampled to ``N`` over normalised time, are the initial guess. Returns a checked
    `SpatialSolution`.
    """
    from .solution import SpatialSolution

    if not isinstance(system, SpatialSystem):
        raise InputError(f"system must be a SpatialSystem, got {type(system).__name__}")
    check_cost(cost)
    check_task(system, task)
    options = gather_options(options, nodes=nodes, solver=solver, **option_values)
    options = spatial_options(options).with_substeps(task.duration)
    check_cost_options(parse_cost(cost), options.viscosity, options.arm_weights)
    if not options.cop_limit and not system.planar:
        raise OptionError(
            "cop_limit",
            False,
            "3-D model of spatial arms",
            "the palm's wrench cone keeps the centre of pressure on the palm",
        )
    if warm_start is not None and not isinstance(warm_start, SpatialSolution):
        raise InputError(
            f"warm_start must be a SpatialSolution of this system, got {type(warm_start).__name__}"
        )
    for where, pose in (("start", task.start), ("goal", task.goal)):  # reach first (exit 2)
        for side in SIDES:
            target = system.palm_target_se3(system.motion.embed(pose), side)
            system.arms[side].ik(target, what=f"the {where} pose")
    if options.grip == "stop" and system.motion.name != "plane":
        raise OptionError(
            "grip",
            "stop",
            "3-D model with the free handle",
            "the stop model reads the handle's velocity in the plane; use object_motion='plane'",
        )
    task = with_spatial_grip_ends(system, task, options)
    check_end_grips(system, task, options)
    problem, warm = spatial_problem(system, options)
    states, controls, corners = initial_guess(system, problem, task)
    if warm_start is not None:
        states, controls, corners = resampled_guess(warm_start, problem, task, states)
    w_start, w_goal = end_wrenches(system, task)
    lbx, ubx = problem.variable_bounds(task)
    lbg, ubg = problem.constraint_bounds()
    result, stats, solve_time = run_solver(
        problem.solver,
        x0=problem.pack(states, controls, corners),
        p=np.r_[
            task.duration / options.nodes,
            cost_parameter_values(None, options.arm_weights)[:2],
            w_start,
            w_goal,
            null_directions(system, states),
        ],
        lbx=lbx,
        ubx=ubx,
        lbg=lbg,
        ubg=ubg,
    )
    states, controls, corners = problem.unpack(np.array(result["x"]).ravel())
    solution = SpatialSolution.from_nodes(
        system,
        task,
        states,
        controls,
        corners,
        objective=float(result["f"]),
        iterations=int(stats.get("iter_count", -1)),
        solver_status=str(stats.get("return_status", "unknown")),
        build_time=0.0 if warm else problem.build_time,
        solve_time=solve_time,
        options={
            **SPATIAL.recorded(options),
            "warm_start": "cold" if warm_start is None else "primal",
        },
        wrenches_at_ends=(w_start, w_goal),
    )
    solution.check(options)
    solution.status, solution.message = outcome(
        "ipopt", bool(stats.get("success", False)), solution.solver_status, solution.failed_checks()
    )
    return solution
