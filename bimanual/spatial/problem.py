"""The NLP of the 3-D model: full coordinates, multiple shooting, the palms' contact variables.

Variables ``[X (nx x N+1), U (nu x N), C (contact variables x N-1)]``, constraints
``[defects, closure at node 0, end grips, goal self-motion at rest, path at nodes 1..N-1]``
(`bimanual.spatial.ocp` states the problem). The step and the palm wrenches come with their
Jacobians by the implicit function theorem for spatial arms (`bimanual.spatial.step`, its two
kernels compiled, `bimanual.spatial.kernels`), by CasADi's AD otherwise; the Hessian is
Gauss-Newton's with a small regularisation of the contact variables and, for spatial arms, the
states. IPOPT's settings, the Ctrl-C guard, the problem cache and the outcome of a solve are the
transcription's (`bimanual.transcription`), as for the planar model.
"""

from __future__ import annotations

import time
from collections import OrderedDict

import casadi as ca
import numpy as np

from ..contact import FRICTION_SMOOTHING_N2, palm_wrench_components
from ..options import OcpOptions
from ..task import Task
from ..transcription import cached_problem, gauss_newton_hessian
from ..transcription.solver import ipopt_options
from .contact import corner_cone_margins, pyramid_rays
from .contact import wrench_cone_matrix as face_form
from .kernels import compiled
from .step import closed_chain_solution, rk4_step, rk4_step_ad
from .system import SIDES, SpatialSystem

HESSIAN_REGULARIZATION = 1e-6  # [cost / N^2] on the corner forces in the Gauss-Newton Hessian
CONE_SMOOTHING_N = 1e-3  # mu n_k >= sqrt(|t_k|^2 + eps^2): each corner carries >= eps / mu
STATE_REGULARIZATION = 1e-2  # on the states of spatial arms (their self-motion costs nothing in GN)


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
        solver_options = {**ipopt_options(options), "expand": options.expand}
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


_PROBLEMS: OrderedDict = OrderedDict()
MAX_PROBLEMS = 4  # built NLPs kept alive per process, least recently used dropped first


def spatial_problem(system: SpatialSystem, options: OcpOptions) -> tuple[SpatialProblem, bool]:
    """The NLP of ``system`` and ``options``, built once per process (``(problem, warm)``; the
    transcription's problem cache, keyed by the system itself: its numbers are not parameters)."""
    key = (id(system), options)
    if key in _PROBLEMS and _PROBLEMS[key].system is not system:  # a new system at an old id
        del _PROBLEMS[key]
    return cached_problem(_PROBLEMS, key, lambda: SpatialProblem(system, options), MAX_PROBLEMS)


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
