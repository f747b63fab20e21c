"""Minimum torque change of two spatial arms in full coordinates, by multiple shooting.

State ``x = [p, q_l, q_r, pd, qd_l, qd_r, tau_l, tau_r]`` (`SpatialSystem`), control
``u = taudot`` piecewise constant on ``N`` intervals of ``h = T / N``, each integrated by RK4
(``substeps`` steps) of the closed-chain dynamics. The problem:

    min   1/2 sum_k h |u_k|^2                           (= 1/2 integral |taudot|^2 dt, exact)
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

**Derivatives.** For spatial arms the constraint Jacobian is assembled by hand
(`SpatialProblem._constraint_jacobian`): each interval's RK4 step and each node's palm wrenches
come with their Jacobians by the implicit function theorem (`bimanual.spatial.step`), whose two
kernels run compiled (`bimanual.spatial.kernels`); the Hessian is Gauss-Newton's (the cost's,
constant). ``derivatives="ad"`` differentiates the explicit ODE by CasADi instead (needed by the
exact Hessian; the same Jacobian to rounding, tests/test_spatial_step.py).

The planar model is the special case: for planar arms this problem has the same unknowns after
elimination of ``q`` (the closure fixes it), the same dynamics, cost, discretisation and
constraints as `bimanual.ocp`, so it has the same optimum (tests/test_spatial.py).
"""

from __future__ import annotations

import logging
import time
from dataclasses import replace
from typing import Any

import casadi as ca
import numpy as np

from ..contact import FRICTION_SMOOTHING_N2, palm_wrench_components
from ..errors import InfeasibleProblemError, InputError, OptionError, UnreachablePoseError
from ..interrupts import watch_sigint
from ..options import SPATIAL, OcpOptions, gather_options
from ..task import END_DERIVATIVES, Task
from ..transcription import gauss_newton_hessian
from .contact import corner_cone_margins, pyramid_rays
from .contact import wrench_cone_matrix as face_form
from .kernels import compiled
from .step import closed_chain_solution, rk4_step, rk4_step_ad
from .system import SIDES, SpatialSystem

logger = logging.getLogger(__name__)

HESSIAN_REGULARIZATION = 1e-6  # [cost / N^2] on the corner forces in the Gauss-Newton Hessian
CONE_SMOOTHING_N = 1e-3  # mu n_k >= sqrt(|t_k|^2 + eps^2): each corner carries >= eps / mu
STATE_REGULARIZATION = 1e-2  # on the states of spatial arms (their self-motion costs nothing in GN)


def spatial_options(options: OcpOptions | None = None) -> OcpOptions:
    """``options`` with every option of the 3-D model set (`bimanual.options.SPATIAL`).

    ``compile="auto"`` is ``True`` here (the closed-chain kernels take seconds of gcc); the
    derivatives not given are ``"ad"`` with the exact Hessian, else ``"implicit"``; the exact
    Hessian with ``derivatives="implicit"`` is refused (it needs second derivatives).
    """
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


class SpatialProblem:
    """The NLP of one system and options, built once, solved for many tasks."""

    def __init__(self, system: SpatialSystem, options: OcpOptions):
        started = time.perf_counter()
        self.system, self.options = system, options
        n, nx, nu = options.nodes, system.nx, system.nu
        self.corners = corner_variables(system, options)
        # spatial arms: the step and its Jacobian by the implicit function theorem
        # (`step.rk4_step`), assembled into IPOPT's constraint Jacobian; planar chains and
        # derivatives="ad": the step differentiated by CasADi
        self.implicit = not system.planar and options.derivatives == "implicit"
        kernels = None  # the closed-chain kernels of the Jacobians, compiled to C if possible
        if self.implicit:
            kernels = compiled(system.closed_chain()) if options.compile else None
            self.step = rk4_step(system, options.substeps, kernels)
        else:
            self.step = rk4_step_ad(system, options.substeps)
        xs, c = ca.SX.sym("x", nx), ca.SX.sym("c", self.corners)
        if self.implicit:  # the palm wrenches from z(x), differentiated as z (`step`)
            zs = ca.SX.sym("z", system.closed_chain()[0].size1_out(0))
            *wrenches, hold = system.function("closed_chain_wrenches")(xs, zs)
            path, lower, upper, names = self._path(xs, c, wrenches, hold)
            self.path = ca.Function("path", [xs, zs, c], [path])
            self.solution = closed_chain_solution(system, kernels)
        else:
            wrenches = system.function("palm_wrenches")(xs)
            path, lower, upper, names = self._path(xs, c, wrenches, system.function("hold")(xs))
            self.path = ca.Function("path", [xs, c], [path])
        self.path_lower, self.path_upper, self.path_names = lower, upper, names
        nl, nr = system.sizes
        p, q_l, q_r, *_ = system.split(xs)
        tau_l, tau_r = system.split(xs)[6:]
        w_l, w_r = ca.SX.sym("w_l", 6), ca.SX.sym("w_r", 6)
        grip = ca.vertcat(
            tau_l - system.function("grip_left")(q_l, w_l),
            tau_r - system.function("grip_right")(q_r, w_r),
        )
        self.grip = ca.Function("grip", [xs, w_l, w_r], [grip])

        states = ca.MX.sym("X", nx, n + 1)
        controls = ca.MX.sym("U", nu, n)
        corner_forces = ca.MX.sym("C", self.corners, n - 1)
        # h, start wrenches (12), goal wrenches (12), null-space directions at the goal
        params = ca.MX.sym("params", 1 + 24 + nl + nr)
        h_mx, w_start, w_goal = params[0], params[1:13], params[13:25]
        directions = params[25:]
        defects = states[:, 1:] - self.step.map(n, "thread", 2)(states[:, :n], controls, h_mx)
        # pose closure at the start (its twist closure holds there by the rest bounds)
        closure = system.function("closure_pose")(states[:, 0])
        if self.implicit:
            z_nodes = self.solution.map(n - 1)(states[:, 1:n])
            path_values = self.path.map(n - 1)(states[:, 1:n], z_nodes, corner_forces)
        else:
            path_values = self.path.map(n - 1)(states[:, 1:n], corner_forces)
        ends = ca.vertcat(
            closure,
            self.grip(states[:, 0], w_start[:6], w_start[6:]),
            self.grip(states[:, n], w_goal[:6], w_goal[6:]),
            self._null_rest(states[:, n], directions),
        )
        g = ca.vertcat(ca.vec(defects), ends, ca.vec(path_values))
        self.closure_size = closure.numel()
        variables = ca.vertcat(ca.vec(states), ca.vec(controls), ca.vec(corner_forces))
        residuals = ca.sqrt(h_mx) * ca.vec(controls)
        nlp = {"x": variables, "p": params, "f": 0.5 * ca.sumsqr(residuals), "g": g}
        solver_options = {
            "print_time": False,
            "ipopt.print_level": options.print_level,
            "ipopt.sb": "yes",
            "ipopt.tol": options.tolerance,
            "ipopt.max_iter": options.max_iterations,
            "ipopt.mu_strategy": "adaptive",
            "expand": options.expand,
            "ipopt.hessian_approximation": "limited-memory"
            if options.hessian == "limited-memory"
            else "exact",
        }
        if options.hessian == "gauss-newton":
            state_weight = 0.0 if system.planar else STATE_REGULARIZATION / HESSIAN_REGULARIZATION
            regularized = ca.vertcat(
                state_weight * ca.DM.ones(nx * (n + 1)),
                ca.DM.zeros(nu * n),
                ca.DM.ones(self.corners * (n - 1)),
            )
            # the corner forces do not enter the cost, and six of each palm's twelve are free
            # for a given wrench: eps on them keeps IPOPT's steps bounded (not the optimum)
            solver_options["hess_lag"] = gauss_newton_hessian(
                nlp, residuals, HESSIAN_REGULARIZATION * regularized
            )
        self.layout = (nx, nu, n)
        if self.implicit:
            solver_options["jac_g"] = self._constraint_jacobian(
                nlp, ends, states, controls, corner_forces, h_mx
            )
        self.solver = ca.nlpsol("spatial_ocp", "ipopt", nlp, solver_options)
        self.build_time = time.perf_counter() - started

    def _constraint_jacobian(self, nlp: dict, ends, states, controls, corners, h) -> ca.Function:
        """IPOPT's ``jac_g`` assembled from per-interval and per-node Jacobians (no AD through
        the closed-chain solves): continuity rows ``[.., -dF/dx_k, I, .., -dF/du_k, ..]`` from the
        steps' Jacobians (`step.rk4_step`); path rows ``dP/dx + dP/dz dz/dx`` at node ``k``
        (`step.closed_chain_solution`); the end rows (closure at node 0, end grips) by AD."""
        nx, nu, n = self.layout
        nc = self.corners
        jac_x, jac_u, _ = self.step.jacobian().map(n, "thread", 2)(
            states[:, :n], controls, h, ca.MX(nx, n)
        )
        identity = ca.MX(ca.DM.eye(nx))
        continuity = [
            ca.horzcat(
                ca.MX(nx, nx * k),
                -jac_x[:, k * nx : (k + 1) * nx],
                identity,
                ca.MX(nx, nx * (n - 1 - k) + nu * k),
                -jac_u[:, k * nu : (k + 1) * nu],
                ca.MX(nx, nu * (n - 1 - k) + nc * (n - 1)),
            )
            for k in range(n)
        ]
        path_x, path_c = self._path_jacobian().map(n - 1)(states[:, 1:n], corners)
        rows = self.path_lower.size
        path = [
            ca.horzcat(
                ca.MX(rows, nx * (k + 1)),
                path_x[:, k * nx : (k + 1) * nx],
                ca.MX(rows, nx * (n - 1 - k) + nu * n + nc * k),
                path_c[:, k * nc : (k + 1) * nc],
                ca.MX(rows, nc * (n - 2 - k)),
            )
            for k in range(n - 1)
        ]
        jacobian = ca.vertcat(*continuity, ca.jacobian(ends, nlp["x"]), *path)
        return ca.Function(
            "nlp_jac_g", [nlp["x"], nlp["p"]], [nlp["g"], jacobian], ["x", "p"], ["g", "jac_g_x"]
        )

    def _path_jacobian(self) -> ca.Function:
        """``(x, c) -> (dP/dx + dP/dz dz/dx, dP/dc)`` of one node's path constraints."""
        nx = self.system.nx
        x, c = ca.MX.sym("x", nx), ca.MX.sym("c", self.corners)
        xs, zs = ca.SX.sym("x", nx), ca.SX.sym("z", self.solution.size1_out(0))
        cs = ca.SX.sym("c", self.corners)
        path = self.path(xs, zs, cs)
        partials = ca.Function(
            "path_partials",
            [xs, zs, cs],
            [ca.jacobian(path, xs), ca.jacobian(path, zs), ca.jacobian(path, cs)],
        )
        z = self.solution(x)
        dz_dx = self.solution.jacobian()(x, z)
        p_x, p_z, p_c = partials(x, z, c)
        return ca.Function("path_jacobian", [x, c], [p_x + ca.mtimes(p_z, dz_dx), p_c])

    def _null_rest(self, x_goal, directions):
        """``d_i^T qd_i = 0`` for each arm with one redundant joint (`null_directions`): with
        the handle at rest (``J_i qd_i = 0``) it stops the self-motion too."""
        rows = []
        parts = self.system.split(x_goal)
        offset = 0
        for side, qd in (("left", parts[4]), ("right", parts[5])):
            arm = self.system.arms[side]
            if arm.redundancy:
                rows.append(ca.dot(directions[offset : offset + arm.nq], qd))
            offset += arm.nq
        self.null_rest_size = len(rows)
        return ca.vertcat(*rows) if rows else ca.MX(0, 1)

    def _path(self, x, c, wrenches, hold):
        """Path constraints of a node from its state ``x``, corner forces ``c``, palm wrenches
        (palm axes) and hold-level residual."""
        system, options = self.system, self.options
        values, lower, upper, names = [], [], [], []
        for side, wrench in zip(SIDES, wrenches):
            parts = palm_wrench_components(wrench, side)
            fn = parts["fn"]
            if system.planar:
                values += [
                    system.mu * fn
                    - ca.sqrt(parts["ft"] ** 2 + parts["fz"] ** 2 + FRICTION_SMOOTHING_N2)
                ]
                lower, upper, names = lower + [0.0], upper + [np.inf], names + [f"friction_{side}"]
                if options.cop_limit:
                    a = system.handle.palm_half_width
                    values += [a * fn - parts["mz"], a * fn + parts["mz"]]
                    lower, upper = lower + [0.0, 0.0], upper + [np.inf, np.inf]
                    names += [f"centre_of_pressure_{side}"] * 2
            elif options.contact == "rays":  # w = V l, l >= 0 (bounds): the span form
                size = self.corners // 2
                weights = c[
                    (0 if side == "left" else size) : (size if side == "left" else 2 * size)
                ]
                values += [ca.mtimes(ca.DM(ray_matrix(system, options)), weights) - wrench]
                lower, upper = lower + [0.0] * 6, upper + [0.0] * 6
                names += [f"cone_decomposition_{side}"] * 6
            elif options.contact == "corners":
                offset = 0 if side == "left" else 12
                forces = c[offset : offset + 12]
                values += [ca.mtimes(ca.DM(system.corner_map()), forces) - wrench]
                lower, upper = lower + [0.0] * 6, upper + [0.0] * 6
                names += [f"cone_decomposition_{side}"] * 6
                values += [corner_cone_margins(forces, system.mu, CONE_SMOOTHING_N)]
                lower, upper = lower + [0.0] * 4, upper + [np.inf] * 4
                names += [f"wrench_cone_{side}"] * 4
            else:  # a polyhedral subset of the exact cone, in face form
                cone = wrench_cone_matrix(system, options)
                values += [ca.mtimes(ca.DM(cone), wrench)]
                lower, upper = lower + [0.0] * len(cone), upper + [np.inf] * len(cone)
                names += [f"wrench_cone_{side}"] * len(cone)
                values += [
                    system.mu * fn
                    - ca.sqrt(wrench[1] ** 2 + wrench[2] ** 2 + FRICTION_SMOOTHING_N2)
                ]
                lower, upper, names = lower + [0.0], upper + [np.inf], names + [f"friction_{side}"]
            values.append(fn)
            lower, upper, names = (
                lower + [options.fn_min],
                upper + [np.inf],
                names + [f"normal_force_{side}"],
            )
        if not system.planar and options.hold_level and system.motion.name == "plane":
            values.append(hold)
            lower, upper = lower + [0.0] * 3, upper + [0.0] * 3
            names += ["hold_level"] * 3
        return ca.vertcat(*values), np.array(lower), np.array(upper), names

    # -- bounds and layout ---------------------------------------------------------------------

    def variable_bounds(self, task: Task):
        system, options = self.system, self.options
        nx, nu, n = self.layout
        lower = np.full((nx, n + 1), -np.inf)
        upper = np.full((nx, n + 1), np.inf)
        nl, nr = system.sizes
        index = np.arange(nx)
        p_i, ql_i, qr_i, pd_i, qdl_i, qdr_i, tl_i, tr_i = system.split(index)
        arms = system.arms
        if options.joint_limits:
            for idx, arm in ((ql_i, arms["left"]), (qr_i, arms["right"])):
                lower[idx, :] = np.maximum(arm.lower, -1e6)[:, None]
                upper[idx, :] = np.minimum(arm.upper, 1e6)[:, None]
        if options.velocity_limits:
            for idx, arm in ((qdl_i, arms["left"]), (qdr_i, arms["right"])):
                limit = np.where(arm.velocity_limit > 0, arm.velocity_limit, np.inf)
                lower[idx, :], upper[idx, :] = -limit[:, None], limit[:, None]
        for idx, arm in ((tl_i, arms["left"]), (tr_i, arms["right"])):
            limit = np.full(arm.nq, np.inf)
            if options.torque_limits:  # the URDF's effort limits
                limit = np.where(arm.effort_limit > 0, arm.effort_limit, np.inf)
            if options.torque_limit is not None:  # one bound on every joint
                limit = np.minimum(limit, options.torque_limit)
            lower[idx, :], upper[idx, :] = -limit[:, None], limit[:, None]
        # start: pose, rest; goal: pose, handle at rest, and (in `end_null_rest`) the self-motion
        # at rest: fixing all of qd_N would repeat the closure, which the dynamics keeps
        lower[p_i, 0] = upper[p_i, 0] = system.motion.embed(task.start)
        lower[p_i, n] = upper[p_i, n] = system.motion.embed(task.goal)
        for node, rest in ((0, np.r_[pd_i, qdl_i, qdr_i]), (n, pd_i)):
            lower[rest, node] = upper[rest, node] = 0.0
        control = np.full((nu, n), np.inf)
        corner = np.full((self.corners, n - 1), np.inf)
        corner_lower = np.zeros_like(corner) if self.options.contact == "rays" else -corner
        return (
            np.r_[lower.ravel(order="F"), -control.ravel(order="F"), corner_lower.ravel(order="F")],
            np.r_[upper.ravel(order="F"), control.ravel(order="F"), corner.ravel(order="F")],
        )

    def constraint_bounds(self):
        nx, nu, n = self.layout
        equal = np.zeros(nx * n + self.closure_size + 2 * nu + self.null_rest_size)
        return (
            np.r_[equal, np.tile(self.path_lower, n - 1)],
            np.r_[equal, np.tile(self.path_upper, n - 1)],
        )

    def pack(self, states, controls, corners) -> np.ndarray:
        return np.r_[states.ravel(order="F"), controls.ravel(order="F"), corners.ravel(order="F")]

    def unpack(self, vector):
        nx, nu, n = self.layout
        states = vector[: nx * (n + 1)].reshape((nx, n + 1), order="F")
        controls = vector[nx * (n + 1) : nx * (n + 1) + nu * n].reshape((nu, n), order="F")
        corners = vector[nx * (n + 1) + nu * n :].reshape((self.corners, n - 1), order="F")
        return states, controls, corners


_PROBLEMS: dict = {}


def spatial_problem(system: SpatialSystem, options: OcpOptions) -> tuple[SpatialProblem, bool]:
    """The NLP of ``system`` and ``options``, built once per process (``(problem, warm)``)."""
    key = (id(system), options)
    if key in _PROBLEMS and _PROBLEMS[key].system is system:
        return _PROBLEMS[key], True
    if len(_PROBLEMS) >= 4:
        _PROBLEMS.pop(next(iter(_PROBLEMS)))
    _PROBLEMS[key] = SpatialProblem(system, options)
    return _PROBLEMS[key], False


def end_wrenches(system: SpatialSystem, task: Task) -> tuple[np.ndarray, np.ndarray]:
    """World wrenches (left, right stacked, 12) of the end grips of an at-rest task."""
    out = []
    for k, pose in enumerate((task.start, task.goal)):
        values = [getattr(task, key)[k] for key in ("fint", "shear", "twist")]
        wrenches = system.end_wrenches(pose, *values)
        out.append(np.r_[wrenches["left"], wrenches["right"]])
    return out[0], out[1]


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


def corner_variables(system: SpatialSystem, options: OcpOptions) -> int:
    """Contact variables per node: the corner forces (``"corners"``, 2 x 12) or the ray weights
    (``"rays"``, 2 x 4 k); none for the face forms."""
    if system.planar:
        return 0
    if options.contact == "corners":
        return 24
    if options.contact == "rays":
        return 8 * options.friction_facets
    return 0


def ray_matrix(system: SpatialSystem, options: OcpOptions) -> np.ndarray:
    """``V`` (6 x 4 k): palm wrenches of the corner pyramids' edges (`contact.pyramid_rays`)."""
    a, b = system.handle.palm_half_width, system.palm_half_height
    return pyramid_rays(system.mu, a, b, options.friction_facets)


def wrench_cone_matrix(system: SpatialSystem, options: OcpOptions) -> np.ndarray:
    """The face form ``C`` (rows x 6, palm axes) of the palm wrench cone the problem keeps
    (`contact.wrench_cone_matrix`)."""
    a, b = system.handle.palm_half_width, system.palm_half_height
    return face_form(system.mu, a, b, options.contact, options.friction_facets)


def _cone_name(options: OcpOptions) -> str:
    if options.contact == "closed-form":
        return "friction pyramids of mu / sqrt(2) inscribed in the corners' Coulomb cones"
    return f"{options.friction_facets}-gon pyramids inscribed in the corners' Coulomb cones"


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


def initial_guess(system: SpatialSystem, problem: SpatialProblem, task: Task):
    """IK along the minimum-jerk path (each node from the previous one), joint rates from the
    palm twist (least-norm), static grip torques of the end wrenches blended along the path,
    torque rates by finite differences, corner forces by least-norm decomposition."""
    nx, nu, n = problem.layout
    times = np.linspace(0.0, task.duration, n + 1)
    planar_p, planar_pd, _ = task.minimum_jerk(times)
    p = np.array([system.motion.embed(row) for row in planar_p])  # level, at z = 0
    pd = np.array([system.motion.embed(row) for row in planar_pd])
    kinematics = system.function("handle_kinematics")
    s = times / task.duration
    w_start, w_goal = end_wrenches(system, task)
    states = np.zeros((nx, n + 1))
    corners = np.zeros((problem.corners, n - 1))
    q_prev = {side: None for side in SIDES}
    grip = {side: system.function(f"grip_{side}") for side in SIDES}
    g_map = ray_matrix(system, problem.options) if problem.options.contact == "rays" else None
    g_map = system.corner_map() if g_map is None else g_map
    size = problem.corners // 2
    for k in range(n + 1):
        q, qd, tau = {}, {}, {}
        wrench = (1 - s[k]) * w_start + s[k] * w_goal
        contact_maps = kinematics(p[k], pd[k])  # A_left, b_left, A_right, b_right, ...
        for j, side in enumerate(SIDES):
            arm = system.arms[side]
            try:
                q[side] = arm.ik(
                    system.palm_target_se3(p[k], side),
                    q_prev[side],
                    f"the handle at ({p[k][0]:.3f}, {p[k][1]:.3f}, {p[k][2]:.3f}) "
                    f"(t = {times[k]:.2f} s of the minimum-jerk path)",
                )
            except UnreachablePoseError:
                raise
            q_prev[side] = q[side]
            jacobian = arm.jacobian(q[side])[arm.active_rows]
            a6 = np.array(contact_maps[2 * j])
            twist = (a6 @ pd[k])[arm.active_rows]
            qd[side] = np.linalg.lstsq(jacobian, twist, rcond=None)[0]
            w = wrench[6 * j : 6 * j + 6]
            tau[side] = np.array(grip[side](q[side], w)).ravel()
            if problem.corners and 0 < k < n:
                rotation, _ = system.palm_target(p[k], side)
                w_palm = np.r_[rotation.T @ w[:3], rotation.T @ w[3:]]
                corners[size * j : size * (j + 1), k - 1] = _decompose(g_map, w_palm, problem)
        states[:, k] = np.r_[
            p[k], q["left"], q["right"], pd[k], qd["left"], qd["right"], tau["left"], tau["right"]
        ]
    tau_rows = np.arange(nx)[2 * system.positions :]
    controls = np.gradient(states[tau_rows], times, axis=1)[:, :n]
    return states, controls, corners


def _decompose(g_map: np.ndarray, w_palm: np.ndarray, problem: SpatialProblem) -> np.ndarray:
    """Contact variables for a palm wrench: least-norm corner forces, or non-negative ray
    weights (SciPy's NNLS, the residual left to IPOPT when the guess is outside the cone)."""
    if problem.options.contact != "rays":
        return np.linalg.lstsq(g_map, w_palm, rcond=None)[0]
    from scipy.optimize import nnls

    return nnls(g_map, w_palm)[0]


def null_directions(system: SpatialSystem, states: np.ndarray) -> np.ndarray:
    """Each redundant arm's null-space direction of ``J`` at the guess's goal configuration
    (zeros for the others); any direction not orthogonal to the true one serves."""
    parts = system.split(states[:, -1])
    out = []
    for side, q in (("left", parts[1]), ("right", parts[2])):
        arm = system.arms[side]
        if arm.redundancy:
            out.append(np.linalg.svd(arm.jacobian(q)[arm.active_rows])[2][-1])
        else:
            out.append(np.zeros(arm.nq))
    return np.concatenate(out)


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
    if cost not in ("torque_change", "min_torque_change", {"torque_change": 1.0}):
        raise OptionError(
            "cost", cost, "3-D model", "it minimises the torque change only, cost='torque_change'"
        )
    check_task(system, task)
    options = gather_options(options, nodes=nodes, solver=solver, **option_values)
    options = spatial_options(options).with_substeps(task.duration)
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
    check_end_grips(system, task, options)
    problem, warm = spatial_problem(system, options)
    states, controls, corners = initial_guess(system, problem, task)
    if warm_start is not None:
        states, controls, corners = resampled_guess(warm_start, problem, task, states)
    w_start, w_goal = end_wrenches(system, task)
    lbx, ubx = problem.variable_bounds(task)
    lbg, ubg = problem.constraint_bounds()
    started = time.perf_counter()
    with watch_sigint() as interrupted:
        result = problem.solver(
            x0=problem.pack(states, controls, corners),
            p=np.r_[
                task.duration / options.nodes, w_start, w_goal, null_directions(system, states)
            ],
            lbx=lbx,
            ubx=ubx,
            lbg=lbg,
            ubg=ubg,
        )
    if interrupted():
        raise KeyboardInterrupt
    solve_time = time.perf_counter() - started
    stats = problem.solver.stats()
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
        options={**SPATIAL.recorded(options), "warm_start": warm_start is not None},
        wrenches_at_ends=(w_start, w_goal),
    )
    solution.check(options)
    success = bool(stats.get("success", False))
    failed = solution.failed_checks()
    if success and not failed:
        solution.status, solution.message = "solved", f"ipopt: {solution.solver_status}"
    else:
        solution.status = "infeasible" if "Infeasible" in solution.solver_status else "failed"
        detail = f"; failed check {failed[0].name} = {failed[0].value:.3g}" if failed else ""
        solution.message = f"ipopt: {solution.solver_status}{detail}"
    return solution


def resampled_guess(previous, problem: SpatialProblem, task: Task, states: np.ndarray):
    """States, controls and contact variables of a previous solution at this problem's nodes,
    over normalised time (the torque rates scaled by the ratio of the durations)."""
    nx, nu, n = problem.layout
    if previous.system.nx != nx or previous.corner_forces.shape[1] != problem.corners:
        raise InputError(
            "warm_start is a solution of another system or contact model: give one of this "
            "system and options"
        )
    s_old = previous.t / previous.t[-1]
    s_new = np.linspace(0.0, 1.0, n + 1)

    def resample(values: np.ndarray, at: np.ndarray, where: np.ndarray) -> np.ndarray:
        return np.column_stack([np.interp(at, where, values[:, j]) for j in range(values.shape[1])])

    old_states = previous.state_matrix()
    new_states = resample(old_states, s_new, s_old).T
    rates = np.hstack([previous.taudot["left"], previous.taudot["right"]])
    scale = previous.t[-1] / task.duration
    controls = (resample(rates, s_new[:-1], s_old[: len(rates)]) * scale).T
    corners = np.zeros((problem.corners, n - 1))
    if problem.corners:
        corners = resample(previous.corner_forces, s_new[1:-1], s_old[1:-1]).T
    return new_states, controls, corners
