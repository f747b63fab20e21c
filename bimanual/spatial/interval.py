"""The 3-D interval model: one shooting interval of the full-coordinate problem, as kernels.

What `bimanual.transcription.shooting.MultipleShooting` strings together for the 3-D model
(as `bimanual.planar_nlp.IntervalModel` for the planar one), with ``x`` the state and ``c`` the
palms' contact variables of a node (the transcription's algebraic variables ``z``):

    step(x, u, h, theta) -> x_next          RK4 of the closed-chain dynamics (`step`)
    path(x, c, theta) -> g                  the palms' contact constraints at nodes 1..N-1
    end(x, theta, w_start) -> [closure_pose(x), tau - g(q) - J^T w_start]       (start)
    goal(x, theta, [w_goal, d]) -> [tau - g(q) - J^T w_goal, d_i^T qd_i]        (goal)
    cost_residual(x, u, h, w, theta) = sqrt(h) [sqrt(w_l) u_l; sqrt(w_r) u_r]

``w = [w_left, w_right]`` are the arm weights (option ``arm_weights``, default 1, 1), ``theta`` is
empty (the system's numbers are not parameters of the 3-D NLP), so the NLP's parameters are
``[h, w (2), w_start (12), w_goal (12), d (nq_l + nq_r)]``. For spatial arms
(``derivatives="implicit"``) the step's and the path's Jacobians are those of the implicit
function theorem (`step.step_with_jacobian`, `step.closed_chain_solution`), MX functions of the
closed-chain kernels, compiled with the step and the path to C as one library
(`bimanual.spatial.kernels`, unless ``compile=False``); the transcription assembles the NLP's
Jacobian from them. Else (planar chains, ``derivatives="ad"``) CasADi differentiates the
NLP's graph. The Gauss-Newton Hessian is regularised by a small diagonal on the contact
variables and, for spatial arms, the states (`hessian_regularization`).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .. import grip_models
from ..contact import FRICTION_SMOOTHING_N2, palm_wrench_components
from ..costs import arm_weighted
from ..options import OcpOptions
from ..transcription import Kernels, cost_derivatives
from .contact import corner_cone_margins, pyramid_rays
from .contact import wrench_cone_matrix as face_form
from .kernels import compiled
from .step import closed_chain_solution, rk4_step, rk4_step_ad, step_with_jacobian
from .system import SIDES, SpatialSystem

HESSIAN_REGULARIZATION = 1e-6  # [cost / N^2] on the corner forces in the Gauss-Newton Hessian
CONE_SMOOTHING_N = 1e-3  # mu n_k >= sqrt(|t_k|^2 + eps^2): each corner carries >= eps / mu
STATE_REGULARIZATION = 1e-2  # on the states of spatial arms (their self-motion costs nothing in GN)


class SpatialIntervalModel:
    """Dynamics, cost, path and end constraints of one interval of the 3-D model (see the
    module), for ``system`` and ``options``."""

    compilable = (
        False  # its kernels are compiled here (`kernels`), not as the transcription's units
    )

    def __init__(self, system: SpatialSystem, options: OcpOptions):
        self.system, self.options = system, options
        nx, nu = system.nx, system.nu
        self.corners = corner_variables(system, options)
        self.implicit = not system.planar and options.derivatives == "implicit"
        self.given_derivatives = self.implicit
        self.solver_options = {"expand": options.expand}
        if self.implicit:  # the closed-chain kernels' SX functions (compiled below)
            step = rk4_step(system, options.substeps)
        else:
            step = rk4_step_ad(system, options.substeps)
        x, u, h = ca.MX.sym("x", nx), ca.MX.sym("u", nu), ca.MX.sym("h")
        theta, c = ca.MX.sym("theta", 0), ca.MX.sym("c", self.corners)
        names = ["x", "u", "h", "theta"]
        x_next = step(x, u, h)
        self.step = ca.Function("step", [x, u, h, theta], [x_next], names, ["x_next"])
        if self.implicit:  # the value and the Jacobian in one pass through the stages
            kernels = system.closed_chain()
            self.step_jacobian = step_with_jacobian(system, options.substeps, kernels)
        else:
            self.step_jacobian = ca.Function(
                "step_jacobian",
                [x, u, h, theta],
                [x_next, ca.jacobian(x_next, ca.vertcat(x, u))],
                names,
                ["x_next", "jacobian"],
            )
        self.path, self.path_jacobian = self._path_kernels(x, c, theta)
        self.end, self.end_jacobian, self.goal, self.goal_jacobian = self._end_kernels(x, theta)
        self.compiled = False
        if self.implicit and options.compile:
            self._compile()
        xs, us, hs = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("h")
        ws, thetas = ca.SX.sym("w", 2), ca.SX.sym("theta", 0)  # w: the arm weights
        self.cost_residual = ca.Function(
            "cost_residual",
            [xs, us, hs, ws, thetas],
            [ca.sqrt(hs) * arm_weighted(us, ws, system.sizes)],
            ["x", "u", "h", "w", "theta"],
            ["r"],
            {"is_diff_in": [True, True, False, False, False]},
        )
        self.cost_gradient, self.cost_gauss_newton = cost_derivatives(
            self.cost_residual, xs, us, hs, ws, thetas
        )
        # the corner forces do not enter the cost, and six of each palm's twelve are free for
        # a given wrench: eps on them keeps IPOPT's steps bounded (not the optimum)
        state_weight = 0.0 if system.planar else STATE_REGULARIZATION
        self.hessian_regularization = (
            np.full(nx, state_weight),
            np.zeros(nu),
            np.full(self.corners, HESSIAN_REGULARIZATION),
        )

    def _compile(self) -> None:
        """The step, the path and their Jacobians from their compiled library
        (`kernels.compiled`), when one can be had (else the MX functions stay)."""
        functions = (self.step, self.step_jacobian, self.path, self.path_jacobian)
        loaded = compiled(functions, "the 3-D interval kernels")
        if loaded is not None:
            self.step, self.step_jacobian, self.path, self.path_jacobian = loaded
            self.compiled = True

    def _path_kernels(self, x, c, theta):
        """``path`` and ``path_jacobian`` of a node: ``(x, c, theta)``, or ``(x, theta)``
        without contact variables; for spatial arms the palm wrenches from ``z(x)``,
        differentiated as ``dP/dx + dP/dz dz/dx``."""
        system, nx = self.system, self.system.nx
        xs, cs = ca.SX.sym("x", nx), ca.SX.sym("c", self.corners)
        inputs = [x, c, theta] if self.corners else [x, theta]
        if self.implicit:
            zs = ca.SX.sym("z", system.closed_chain()[0].size1_out(0))
            *wrenches, hold = system.function("closed_chain_wrenches")(xs, zs)
            path, lower, upper, names = self._path(xs, cs, wrenches, hold)
            partials = ca.Function(
                "path_partials",
                [xs, zs, cs],
                [path, ca.jacobian(path, xs), ca.jacobian(path, zs), ca.jacobian(path, cs)],
            )
            solution = closed_chain_solution(system)
            z = solution(x)
            dz_dx = solution.jacobian()(x, z)
            value, p_x, p_z, p_c = partials(x, z, c)
            jacobian = ca.horzcat(p_x + ca.mtimes(p_z, dz_dx), p_c)
        else:
            wrenches = system.function("palm_wrenches")(xs)
            path, lower, upper, names = self._path(xs, cs, wrenches, system.function("hold")(xs))
            node = ca.Function("node_path", [xs, cs], [path])
            value = node(x, c)
            jacobian = ca.jacobian(value, ca.vertcat(x, c) if self.corners else x)
        self.path_lower, self.path_upper, self.path_names = lower, upper, names
        return (
            ca.Function("path", inputs, [value]),
            ca.Function("path_jacobian", inputs, [value, jacobian]),
        )

    def _end_kernels(self, x, theta):
        """The start's ``[closure_pose, grip]`` and the goal's ``[grip, null rest]`` end
        constraints with their Jacobians (by AD: a few rows at two nodes)."""
        system = self.system
        nl, nr = system.sizes
        w_start, w_goal = ca.MX.sym("w_start", 12), ca.MX.sym("w_goal", 12 + nl + nr)
        _, q_l, q_r, *_ = system.split(x)
        tau_l, tau_r = system.split(x)[6:]

        def grip(wrenches):
            return ca.vertcat(
                tau_l - system.function("grip_left")(q_l, wrenches[:6]),
                tau_r - system.function("grip_right")(q_r, wrenches[6:12]),
            )

        # pose closure at the start (its twist closure holds there by the rest bounds)
        start = ca.vertcat(system.function("closure_pose")(x), grip(w_start))
        goal = ca.vertcat(grip(w_goal), self._null_rest(x, w_goal[12:]))
        self.start_size, self.goal_size = start.numel(), goal.numel()
        out = []
        for name, value, parameters in (("end", start, w_start), ("goal", goal, w_goal)):
            inputs = [x, theta, parameters]
            out.append(ca.Function(name, inputs, [value]))
            out.append(ca.Function(f"{name}_jacobian", inputs, [value, ca.jacobian(value, x)]))
        return tuple(out)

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
        return ca.vertcat(*rows) if rows else ca.MX(0, 1)

    def units(self) -> tuple[ca.Function, ...]:
        """The kernels' functions (not compiled: `compilable` is false)."""
        return self.kernels_from(()).functions()

    def kernels_from(self, units: tuple[ca.Function, ...]) -> Kernels:
        return Kernels(
            self.step,
            self.step_jacobian,
            self.path,
            self.path_jacobian,
            self.end,
            self.end_jacobian,
            self.cost_residual,
            self.cost_gradient,
            self.cost_gauss_newton,
            compiled=self.compiled,
            goal=self.goal,
            goal_jacobian=self.goal_jacobian,
        )

    def _path(self, x, c, wrenches, hold):
        """Path constraints of a node from its state ``x``, corner forces ``c``, palm wrenches
        (palm axes) and hold-level residual."""
        system, options = self.system, self.options
        values, lower, upper, names = [], [], [], []
        palms = {}
        for side, wrench in zip(SIDES, wrenches):
            parts = palm_wrench_components(wrench, side)
            fn = parts["fn"]
            palms[side] = (fn, parts["ft"], parts["fz"])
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
        rows, row_names = spatial_grip_rows(system, options, x, palms)
        values += rows
        lower, upper, names = (
            lower + [0.0] * len(rows),
            upper + [np.inf] * len(rows),
            names + row_names,
        )
        if not system.planar and options.hold_level and system.motion.name == "plane":
            values.append(hold)
            lower, upper = lower + [0.0] * 3, upper + [0.0] * 3
            names += ["hold_level"] * 3
        return ca.vertcat(*values), np.array(lower), np.array(upper), names


def spatial_grip_rows(system: SpatialSystem, options: OcpOptions, x, palms) -> tuple[list, list]:
    """The grip model's rows at a node (`bimanual.grip_models`), its numbers constants of the
    graph (the 3-D NLP has no system parameters), the handle's velocity in object axes from
    ``pd`` of the plane motion; no load rate (``timing_error`` is 0 in 3-D)."""
    if options.grip == "coulomb":
        return [], []
    p, pd = system.split(x)[0], system.split(x)[3]
    velocity = (
        ca.cos(p[2]) * pd[0] + ca.sin(p[2]) * pd[1],
        -ca.sin(p[2]) * pd[0] + ca.cos(p[2]) * pd[1],
        0.0,
    )
    values = grip_models.values_of(options)
    numbers = grip_models.parameter_vector(options.grip, values)
    return grip_models.grip_rows(
        options.grip, palms, system.mu, system.handle.mass, numbers, velocity=velocity
    )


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
