"""Minimum torque-change optimal control by multiple shooting (paper eq. 6-14).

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
bounds, so a new boundary state never rebuilds the NLP.

Following Crocoddyl, `IntervalModel` holds one interval (dynamics, cost, constraints)
and `ShootingProblem` strings ``N`` of them together with ``Function.map``. The NLP's
parameters are ``[h, weights, theta]``: the interval length ``h = T / N``, the cost weights and
every number of the system (`BimanualSystem.theta`: link placements, masses, centres of mass,
inertias, IK geometry, handle, ``mu``, gravity, weight share). The NLP is therefore built once
per arm *structure* (`BimanualSystem.structure_key`), cost terms and graph options, and solves
every subject, handle, friction, duration (of the same RK4 substeps, `default_substeps`) and
boundary state of that structure. With ``compile`` its derivatives are C code compiled once and
cached on disk under `ShootingProblem.cache_key`; ``compile="auto"`` solves without the library
while a background process compiles it (`bimanual.nlp_cache`).
"""

from __future__ import annotations

import hashlib
import json
import logging
import shutil
import time
from collections import OrderedDict
from dataclasses import dataclass, field, replace
from typing import Any

import casadi as ca
import numpy as np

from .choices import INFEASIBLE_SOLVER_STATUSES, Solver
from .contact import FRICTION_SMOOTHING_N2, PALM_INDEX
from .costs import (
    CONTROL_ONLY_COSTS,
    COST_RESIDUALS,
    NodeExpressions,
    parse_cost,
    with_regularization,
)
from .errors import InfeasibleProblemError, InputError, OptionError, UnreachablePoseError
from .interrupts import watch_sigint
from .nlp_cache import COMPILER_FLAGS, BackgroundLibrary, compiled_solver, source_fingerprint
from .options import PLANAR, OcpOptions, default_substeps, gather_options
from .protocols import stacked
from .solution import Solution
from .system import BimanualSystem, system_parameter
from .task import Task

logger = logging.getLogger(__name__)

NX, NU = 12, 6
DURATION_RANGE_S = (0.05, 60.0)  # movement times the model is meant for
MAX_FINT_N = 5000.0  # interaction force at the ends: far above any human grip
GRAPH_OPTIONS = ("nodes", "solver", "substeps", "cop_limit", "joint_limits", "hessian")
"""The fields of `OcpOptions` that shape the NLP's graph (the rest are bounds or settings)."""


def planar_options(options: OcpOptions | None) -> OcpOptions:
    """``options`` with every option of the planar model set (`bimanual.options.PLANAR`).

    Not given, the Hessian is the solver's own: Gauss-Newton's for IPOPT, the exact one for
    fatrop (which takes no custom Hessian: given with fatrop, ``"gauss-newton"`` is refused).
    """
    options = options or OcpOptions()
    if options.solver == "fatrop":
        if options.hessian == "gauss-newton":
            raise OptionError(
                "hessian",
                "gauss-newton",
                "planar model with solver='fatrop'",
                "fatrop takes no custom Hessian: give hessian='exact' or 'limited-memory'",
            )
        if options.hessian is None:
            options = replace(options, hessian="exact")
    return PLANAR.resolve(options)


def _differentiable(*inputs: bool) -> dict[str, Any]:
    """Function options marking which inputs are differentiated (the parameters are not)."""
    return {"is_diff_in": list(inputs)}


def _with_jacobian(function: ca.Function, *inputs: ca.SX) -> ca.Function:
    """``(inputs) -> (y, dy/dz)`` of ``function``'s one output ``y``, with ``z`` its
    differentiated inputs (``x``, and ``u`` for the step): one SX graph for both, so that the
    value comes with the Jacobian at no extra cost."""
    value = function(*inputs)
    differentiated = [z for z, diff in zip(inputs, function.is_diff_in()) if diff]
    return ca.Function(
        f"{function.name()}_jacobian",
        list(inputs),
        [value, ca.jacobian(value, ca.vertcat(*differentiated))],
        function.name_in(),
        [function.name_out(0), "jacobian"],
    )


class IntervalModel:
    """Dynamics, running cost and path constraints of one shooting interval.

    Every function takes the system's parameter vector ``theta`` (`BimanualSystem.theta`) as
    its last input: the model holds only the system's structure.

    Functions:
        ``step(x, u, h, theta) -> x_next``: ``substeps`` RK4 steps over the interval of length
        ``h`` [s];
        ``cost_residual(x, u, h, w, theta) -> r``: the residuals whose ``1/2 |r|^2`` is the
        interval's cost with weights ``w`` (exact for control-only costs, else the midpoint rule
        on each RK4 substep);
        ``path(x, theta) -> g``: path constraint values at a node, bounded by `path_bounds`
        (names and sizes; the numbers, the joint limits, come from `path_limits` of a system);
        ``end(x, theta) -> g``: the end constraints ``[pdd, fint, shear, twist, path]``;
        ``step_jacobian``, ``path_jacobian``, ``end_jacobian``: the same inputs, the value and
        its Jacobian with respect to ``(x, u)`` (step) or ``x`` (path, end).
    """

    def __init__(self, system: BimanualSystem, weights: dict[str, float], options: OcpOptions):
        x, u = ca.SX.sym("x", NX), ca.SX.sym("u", NU)
        w = ca.SX.sym("w", len(weights))
        h = ca.SX.sym("h")
        theta = ca.SX.sym("theta", system.theta.size)
        self.options = options
        pdd, palm = system.parametric.motion(x[:3], x[3:6], x[6:], theta)[:2]
        xdot = ca.vertcat(x[3:6], pdd, u)
        node = NodeExpressions(x=x, u=u, xdot=xdot, pdd=pdd, palm=palm)
        dynamics = ca.Function("dynamics", [x, u, theta], [xdot])
        residual_terms = ca.vertcat(*[COST_RESIDUALS[name](node) for name in weights])
        sizes = [COST_RESIDUALS[name](node).numel() for name in weights]
        scale = ca.vertcat(*[ca.repmat(ca.sqrt(w[k]), n, 1) for k, n in enumerate(sizes)])
        residual = ca.Function("residual", [x, u, w, theta], [scale * residual_terms])
        # RK4 stages; the cost 1/2 |r|^2 is integrated with the same weights (1, 2, 2, 1) / 6
        stage_states, x_next, step = [], x, h / options.substeps
        for _ in range(options.substeps):
            k1 = dynamics(x_next, u, theta)
            k2 = dynamics(x_next + step / 2 * k1, u, theta)
            k3 = dynamics(x_next + step / 2 * k2, u, theta)
            k4 = dynamics(x_next + step * k3, u, theta)
            stage_states += [
                x_next,
                x_next + step / 2 * k1,
                x_next + step / 2 * k2,
                x_next + step * k3,
            ]
            x_next = x_next + step / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        # h, the weights and theta are parameters: no derivatives with respect to them (else
        # every derivative of the NLP carries theta's seeds through the graph)
        self.step = ca.Function(
            "step",
            [x, u, h, theta],
            [x_next],
            ["x", "u", "h", "theta"],
            ["x_next"],
            _differentiable(True, True, False, False),
        )
        if all(name in CONTROL_ONLY_COSTS for name in weights):
            stage_residuals = [
                ca.sqrt(h) * residual(x, u, w, theta)
            ]  # exact: r is constant on the interval
        else:  # midpoint rule on each substep, at RK4's midpoint state x + step/2 k2
            stage_residuals = [
                ca.sqrt(step) * residual(xs, u, w, theta) for xs in stage_states[2::4]
            ]
        stacked = ca.vertcat(*stage_residuals)
        self.cost_residual = ca.Function(
            "cost_residual",
            [x, u, h, w, theta],
            [stacked],
            _differentiable(True, True, False, False, False),
        )
        self.path, self.path_bounds = self._path_constraints(system, options, x, palm, theta)
        # value and Jacobian of each of them, by SX AD of one interval's expressions (the NLP
        # assembles its constraint Jacobian from these blocks: `ShootingProblem`)
        self.step_jacobian = _with_jacobian(self.step, x, u, h, theta)
        self.path_jacobian = _with_jacobian(self.path, x, theta)
        column = {name: palm[index] for name, index in PALM_INDEX.items()}
        internal = ca.vertcat(  # squeeze, internal shear, internal twist
            column["fint"],
            column["ft_left"] - column["ft_right"],
            column["mz_left"] - column["mz_right"],
        )
        self.end = ca.Function(
            "end",
            [x, theta],
            [ca.vertcat(pdd, internal, self.path(x, theta))],
            ["x", "theta"],
            ["g"],
            _differentiable(True, False),
        )
        self.end_size = 6 + self.path_bounds[0].size
        self.end_jacobian = _with_jacobian(self.end, x, theta)

    def path_limits(self, system: BimanualSystem) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds of `path` for ``system`` (its joint limits; the rest fixed)."""
        lower, upper, _ = self.path_bounds
        lower, upper = lower.copy(), upper.copy()
        if self.options.joint_limits:
            arms = [system.arms[side] for side in ("left", "right")]
            nq = sum(arm.nq for arm in arms)
            lower[-nq:] = np.concatenate([np.maximum(arm.lower, -1e6) for arm in arms])
            upper[-nq:] = np.concatenate([np.minimum(arm.upper, 1e6) for arm in arms])
        return lower, upper

    @staticmethod
    def _path_constraints(system, options, x, palm, theta):
        mu = system_parameter(theta, "mu")
        half_width = system_parameter(theta, "palm_half_width")
        fn, ft, fz, mz = (
            {side: palm[PALM_INDEX[f"{name}_{side}"]] for side in ("left", "right")}
            for name in ("fn", "ft", "fz", "mz")
        )
        values, lower, upper, names = [], [], [], []
        for side in ("left", "right"):
            values += [
                mu * fn[side] - ca.sqrt(ft[side] ** 2 + fz[side] ** 2 + FRICTION_SMOOTHING_N2),
                fn[side],
            ]
            lower += [0.0, options.fn_min]
            upper += [np.inf, np.inf]
            names += [f"friction_{side}", f"normal_force_{side}"]
            if options.cop_limit:
                values += [half_width * fn[side] - mz[side], half_width * fn[side] + mz[side]]
                lower += [0.0, 0.0]
                upper += [np.inf, np.inf]
                names += [f"centre_of_pressure_{side}"] * 2
        if options.joint_limits:
            q_left, q_right = system.parametric.ik(x[:3], theta)
            for side, q in (("left", q_left), ("right", q_right)):
                arm = system.arms[side]
                values.append(q)
                lower += list(np.maximum(arm.lower, -1e6))
                upper += list(np.minimum(arm.upper, 1e6))
                names += [f"joint_limit_{side}_{arm.model.names[j + 1]}" for j in range(arm.nq)]
        path = ca.Function(
            "path",
            [x, theta],
            [ca.vertcat(*values)],
            ["x", "theta"],
            ["g"],
            _differentiable(True, False),
        )
        return path, (np.array(lower), np.array(upper), names)


@dataclass(frozen=True)
class EndCondition:
    """The boundary state of one end of the NLP.

    Attributes:
        state: ``[p, pd, tau]``; ``p`` and ``pd`` are fixed, ``tau`` too when every internal
            condition is given (the inverse-dynamics grip), else it is the initial guess.
        acceleration: ``pdd`` at the end.
        internal: ``(fint, shear, twist)``, ``None`` where free.
    """

    state: np.ndarray
    acceleration: np.ndarray = field(default_factory=lambda: np.zeros(3))
    internal: tuple = (0.0, 0.0, 0.0)

    @classmethod
    def fixed(cls, state: np.ndarray) -> EndCondition:
        """An end whose whole state ``[p, pd, tau]`` is fixed."""
        return cls(np.asarray(state, dtype=float))

    @property
    def torques_fixed(self) -> bool:
        return all(v is not None for v in self.internal)

    def constraint_bounds(self, path_lower: np.ndarray, path_upper: np.ndarray):
        """Bounds of the end constraints ``[pdd, fint, shear, twist, path]``: inactive (infinite)
        when the torques are fixed by bounds."""
        size = 6 + path_lower.size
        if self.torques_fixed:
            return np.full(size, -np.inf), np.full(size, np.inf)
        given = [np.inf if v is None else v for v in self.internal]
        lower = np.r_[self.acceleration, [-v if v == np.inf else v for v in given], path_lower]
        upper = np.r_[self.acceleration, given, path_upper]
        return lower, upper

    def equality_flags(self, path_lower: np.ndarray, path_upper: np.ndarray) -> list[bool]:
        lower, upper = self.constraint_bounds(path_lower, path_upper)
        return [bool(a == b) for a, b in zip(lower, upper)]

    def pattern(self) -> tuple[bool, ...]:
        """Which internal conditions are free (what fatrop's equality flags depend on)."""
        return tuple(v is None for v in self.internal)


def _end_condition(end: EndCondition | np.ndarray) -> EndCondition:
    return end if isinstance(end, EndCondition) else EndCondition.fixed(end)


@dataclass
class RawResult:
    """What the NLP solver returned, before checks."""

    w: np.ndarray  # (18, N + 1) states and controls by node
    objective: float
    success: bool
    return_status: str
    iterations: int
    solve_time: float
    constraint_multipliers: np.ndarray
    compiled: bool = False  # whether compiled C code evaluated the NLP


class ShootingProblem:
    """The NLP of ``N`` intervals, built once and solved for many tasks and systems.

    Its parameters are ``[h, weights, theta]``: the interval length ``h = T / N`` [s], the cost
    weights and the system's numbers ``theta`` (`BimanualSystem.theta`). It serves every system
    with the `BimanualSystem.structure_key` of the one it was built from (``system``, kept for
    its structure only; `solve` takes the system to solve for).
    """

    def __init__(
        self,
        system: BimanualSystem,
        weights: dict[str, float],
        options: OcpOptions,
        end_patterns: tuple = ((False,) * 3, (False,) * 3),
    ):
        started = time.perf_counter()
        options = planar_options(options)
        self.system, self.weights, self.options = system, dict(weights), options
        self.end_patterns = end_patterns  # free internal conditions (fatrop's equality flags)
        self.interval = IntervalModel(system, self.weights, options)
        n = options.nodes
        # variables stage by stage, [x_0, u_0, x_1, u_1, ..., x_N] (the layout fatrop needs)
        stages, x_last = ca.MX.sym("stages", NX + NU, n), ca.MX.sym("x_last", NX)
        n_weights = len(self.weights)
        params = ca.MX.sym("params", 1 + n_weights + system.theta.size)  # h, weights, theta
        states = ca.horzcat(stages[:NX, :], x_last)
        controls = stages[NX:, :]
        h, weights, theta = params[0], params[1 : 1 + n_weights], params[1 + n_weights :]
        x_next = self.interval.step.map(n)(states[:, :n], controls, h, theta)
        residuals = ca.vec(
            self.interval.cost_residual.map(n)(states[:, :n], controls, h, weights, theta)
        )
        path = self.interval.path.map(n - 1)(states[:, 1:n], theta)
        ends = [self.interval.end(states[:, k], theta) for k in (0, n)]
        g = _stage_order(states[:, 1:] - x_next, path, ends)
        nlp = {
            "x": ca.vertcat(ca.vec(stages), x_last),
            "p": params,
            "f": 0.5 * ca.sumsqr(residuals),
            "g": g,
        }
        self.constraint_jacobian = ca.Function(
            "nlp_jac_g",
            [nlp["x"], nlp["p"]],
            list(self._constraints_and_jacobian(states, controls, h, theta)),
            ["x", "p"],
            ["g", "jac_g_x"],
        )
        self.solver = self._make_solver(nlp, residuals)
        self.build_time = time.perf_counter() - started

    def _constraints_and_jacobian(
        self, states: ca.MX, controls: ca.MX, h: ca.MX, theta: ca.MX
    ) -> tuple[ca.MX, ca.MX]:
        """The constraints ``g`` and their Jacobian ``dg/dw``, from the Jacobians of each interval.

        With stage ``s_k = [x_k, u_k]`` and ``w = [s_0, ..., s_{N-1}, x_N]``, the rows of stage
        ``k`` are the defect ``x_{k+1} - F(x_k, u_k)`` and the node's path (or, at ``k = 0``,
        end) constraints ``c(x_k)``, so

            d(stage k)/d s_k     = [-dF/d(x, u) (x_k, u_k);  dc/dx (x_k)  0]
            d(stage k)/d x_{k+1} = [I; 0]

        and the goal's end constraints give ``de/dx (x_N)``. The blocks are the SX Jacobians of
        one interval (`IntervalModel.step_jacobian`, ...) evaluated through ``map``, each with
        its value: a 12 x 18 Jacobian per interval at a fraction of the cost of CasADi's AD
        through the NLP's MX graph (which seeds the whole mapped step once per colour of
        ``dg/dw``).
        """
        n, interval = self.options.nodes, self.interval
        n_path, n_end = interval.path_bounds[0].size, interval.end_size
        x_next, step = interval.step_jacobian.map(n, "thread", 2)(states[:, :n], controls, h, theta)
        path, path_jacobian = interval.path_jacobian.map(n - 1)(states[:, 1:n], theta)
        ends = [interval.end_jacobian(states[:, k], theta) for k in (0, n)]
        g = _stage_order(states[:, 1:] - x_next, path, [value for value, _ in ends])
        steps = ca.horzsplit(step, NX + NU)
        paths = ca.horzsplit(path_jacobian, NX)
        blocks = [ca.vertcat(-steps[0], ca.horzcat(ends[0][1], ca.MX(n_end, NU)))]
        blocks += [
            ca.vertcat(-steps[k], ca.horzcat(paths[k - 1], ca.MX(n_path, NU))) for k in range(1, n)
        ]
        blocks.append(ends[1][1])
        # the identities of x_{k+1} in the defects of stage k
        rows, cols = [], []
        for k in range(n):
            first_row = 0 if k == 0 else NX + n_end + (k - 1) * (NX + n_path)
            rows += range(first_row, first_row + NX)
            cols += range((NX + NU) * (k + 1), (NX + NU) * (k + 1) + NX)
        shape = (g.numel(), (NX + NU) * n + NX)
        identities = ca.DM.triplet(rows, cols, ca.DM.ones(len(rows)), *shape)
        return g, ca.diagcat(*blocks) + identities

    def _solver_options(self) -> dict[str, Any]:
        o = self.options
        if o.solver == "ipopt":
            return {
                "print_time": False,
                "ipopt.print_level": o.print_level,
                "ipopt.sb": "yes",
                "ipopt.tol": o.tolerance,
                "ipopt.max_iter": o.max_iterations,
                "ipopt.hessian_approximation": "limited-memory"
                if o.hessian == "limited-memory"
                else "exact",
                "ipopt.mu_strategy": "adaptive",
                "ipopt.linear_solver": "mumps",
                # no MC64 permutation in MUMPS's analysis: it took about 0.04 s of each solve
                # (once, at the first factorization); the factorizations are no slower without
                "ipopt.mumps_permuting_scaling": 0,
            }
        return {
            "print_time": False,
            "fatrop.print_level": o.print_level,
            "fatrop.tol": o.tolerance,
            "fatrop.max_iter": o.max_iterations,
            "structure_detection": "manual",
            "N": o.nodes,
            "nx": [NX] * (o.nodes + 1),
            "nu": [NU] * o.nodes + [0],
            "ng": [self.interval.end_size]
            + [self.interval.path_bounds[0].size] * (o.nodes - 1)
            + [self.interval.end_size],
            "equality": self._equality_flags(),
        }

    def _equality_flags(self) -> list[bool]:
        lower, upper, _ = self.interval.path_bounds
        stage = [True] * NX + list(lower == upper)
        ends = []
        for pattern in self.end_patterns:
            internal = (None if free else 0.0 for free in pattern)
            ends.append(EndCondition(np.zeros(NX), internal=tuple(internal)))
        flags = [end.equality_flags(lower, upper) for end in ends]
        return [True] * NX + flags[0] + stage * (self.options.nodes - 1) + flags[1]

    def _make_solver(self, nlp: dict, residuals: ca.MX) -> ca.Function:
        options = self._solver_options()
        self.background: BackgroundLibrary | None = None  # a library compiled for later solves
        if self.options.solver == "ipopt":
            options["jac_g"] = self.constraint_jacobian
        if self.options.hessian == "gauss-newton" and self.options.solver == "ipopt":
            options["hess_lag"] = gauss_newton_hessian(nlp, residuals)
        if not self.options.compile:
            return ca.nlpsol("ocp", self.options.solver, nlp, options)
        wait = self.options.compile is True
        solver, self.background = compiled_solver(
            nlp, self.options.solver, options, self.cache_key(), wait=wait
        )
        return solver

    @property
    def compiled(self) -> bool:
        """Whether the solver evaluates compiled C code (a library of the disk cache)."""
        return self.solver.get_function("nlp_f").class_name() == "External"

    def _use_background_library(self) -> None:
        """Switch to the library a background compile has finished, if it has."""
        if self.background is not None:
            solver = self.background.load()
            if solver is not None:
                self.solver, self.background = solver, None

    def cache_key(self) -> str:
        """The compiled library's key: what the generated code depends on, nothing numeric.

        The system's structure (`BimanualSystem.structure_key`: its numbers are parameters),
        the cost terms (their weights are parameters), the options that shape the graph
        (`GRAPH_OPTIONS`), fatrop's equality pattern, the CasADi version, the compiler flags and
        the code. Tolerances, iteration limits, print levels and bounds are not in it.
        """
        description = {
            "structure": self.system.structure_key,
            "weights": list(self.weights),
            "options": {name: getattr(self.options, name) for name in GRAPH_OPTIONS},
            "end_patterns": self.end_patterns if self.options.solver == "fatrop" else None,
            "casadi": ca.__version__,
            "compiler_flags": COMPILER_FLAGS,
            "code": source_fingerprint(),
        }
        return hashlib.sha256(
            json.dumps(description, sort_keys=True, default=str).encode()
        ).hexdigest()[:16]

    def bounds(
        self,
        start: EndCondition | np.ndarray,
        goal: EndCondition | np.ndarray,
        system: BimanualSystem | None = None,
    ):
        """Variable bounds and constraint bounds, in the NLP's stage order.

        ``start`` and ``goal`` are `EndCondition` objects, or whole end states ``[p, pd, tau]``
        to fix; the joint limits are those of ``system`` (default: the one it was built from).
        """
        n = self.options.nodes
        lower = np.full((NX + NU, n + 1), -np.inf)
        upper = np.full((NX + NU, n + 1), np.inf)
        if self.options.torque_limit is not None:
            lower[6:12, :], upper[6:12, :] = -self.options.torque_limit, self.options.torque_limit
        path_lower, path_upper = self.interval.path_limits(system or self.system)
        end_bounds = []
        for end, node in ((_end_condition(start), 0), (_end_condition(goal), n)):
            fixed = NX if end.torques_fixed else 6  # p and pd always, tau with all conditions
            lower[:fixed, node] = upper[:fixed, node] = end.state[:fixed]
            end_bounds.append(end.constraint_bounds(path_lower, path_upper))
        stage_lower = np.r_[np.zeros(NX), path_lower]
        stage_upper = np.r_[np.zeros(NX), path_upper]
        lbg = np.r_[np.zeros(NX), end_bounds[0][0], np.tile(stage_lower, n - 1), end_bounds[1][0]]
        ubg = np.r_[np.zeros(NX), end_bounds[0][1], np.tile(stage_upper, n - 1), end_bounds[1][1]]
        return self._flatten(lower), self._flatten(upper), lbg, ubg

    def _flatten(self, by_node: np.ndarray) -> np.ndarray:
        """``(18, N + 1)`` by node to the NLP vector ``[x_0, u_0, ..., x_N]``."""
        n = self.options.nodes
        return np.r_[by_node[:, :n].ravel(order="F"), by_node[:NX, n]]

    def _unflatten(self, vector: np.ndarray) -> np.ndarray:
        n = self.options.nodes
        by_node = np.zeros((NX + NU, n + 1))
        by_node[:, :n] = vector[: (NX + NU) * n].reshape((NX + NU, n), order="F")
        by_node[:NX, n] = vector[(NX + NU) * n :]
        return by_node

    def solve(
        self,
        start,
        goal,
        duration: float,
        guess: np.ndarray,
        weights: dict[str, float],
        system: BimanualSystem | None = None,
    ) -> RawResult:
        """Solve for one boundary state (`EndCondition` or whole end states) and duration [s],
        for ``system`` (of this problem's structure; default the one it was built from)."""
        system = system or self.system
        if system.structure_key != self.system.structure_key:
            raise InputError(
                "this NLP was built for another arm structure; build one for this system"
            )
        self._use_background_library()
        lower, upper, lbg, ubg = self.bounds(start, goal, system)
        params = np.r_[
            duration / self.options.nodes, [weights[k] for k in self.weights], system.theta
        ]
        started = time.perf_counter()
        with watch_sigint() as interrupted:
            result = self.solver(
                x0=self._flatten(guess),
                p=params,
                lbx=lower,
                ubx=upper,
                lbg=lbg,
                ubg=ubg,
            )
        if interrupted():  # the solver caught the KeyboardInterrupt and returned
            raise KeyboardInterrupt
        solve_time = time.perf_counter() - started
        if self.background is not None and not self.background.start():
            self.background = None  # no compile runs (none can be started): nothing to wait for
        stats = self.solver.stats()
        w = self._unflatten(np.array(result["x"]).ravel())
        return RawResult(
            w=w,
            objective=float(result["f"]),
            success=bool(stats.get("success", False)),
            return_status=str(stats.get("return_status", "unknown")),
            iterations=int(stats.get("iter_count", -1)),
            solve_time=solve_time,
            constraint_multipliers=np.array(result["lam_g"]).ravel(),
            compiled=self.compiled,
        )

    def path_constraint_names(self) -> list[str]:
        return self.interval.path_bounds[2]


def _stage_order(defects: ca.MX, path: ca.MX, ends: list[ca.MX]) -> ca.MX:
    """The constraints stage by stage: stage ``k`` holds defect ``k`` (``x_{k+1} - F(x_k,
    u_k)``, the sign fatrop wants), then the path constraints of node ``k``; the end
    constraints are those of the first stage and of the last (node ``N``)."""
    return ca.vertcat(defects[:, 0], ends[0], ca.vec(ca.vertcat(defects[:, 1:], path)), ends[1])


def gauss_newton_hessian(nlp: dict, residuals: ca.MX, diagonal: ca.DM | None = None) -> ca.Function:
    """IPOPT's ``hess_lag`` as ``lam_f (J_r^T J_r + diag(diagonal))``: the cost is
    ``1/2 |r(w)|^2`` (``diagonal``: an optional regularisation of the steps).

    The curvature of the constraints is dropped, so the Hessian is positive semi-definite and
    cheap; where the multipliers of curved constraints are small the iterations converge to
    the same optimum as with the exact Hessian.
    """
    jacobian = ca.jacobian(residuals, nlp["x"])
    lam_f = ca.MX.sym("lam_f")
    lam_g = ca.MX.sym("lam_g", nlp["g"].shape[0])
    gauss_newton = ca.mtimes(jacobian.T, jacobian)
    if diagonal is not None:
        gauss_newton = gauss_newton + ca.diag(diagonal)
    hessian = lam_f * ca.triu(gauss_newton)
    return ca.Function(
        "nlp_hess_l",
        [nlp["x"], nlp["p"], lam_f, lam_g],
        [hessian],
        ["x", "p", "lam_f", "lam_g"],
        ["hess_gamma_x_x"],
    )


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
    options = planar_options(options)
    patterns = end_patterns if options.solver == "fatrop" else ((False,) * 3, (False,) * 3)
    key = (system.structure_key, tuple(weights), options, patterns)
    if key in _PROBLEMS:
        _PROBLEMS.move_to_end(key)
        return _PROBLEMS[key], True
    problem = ShootingProblem(system, weights, options, patterns)
    _PROBLEMS[key] = problem
    while len(_PROBLEMS) > MAX_PROBLEMS:
        _PROBLEMS.popitem(last=False)
    return problem, False


def _guess_internal(system: BimanualSystem, task: Task) -> dict[str, tuple[float, float]]:
    """End values of the internal conditions for the initial guess: the given ones; a free end
    takes the other end's value, or (both free) the default squeeze and zero shear and twist."""
    from .task import target_set

    defaults = {
        "fint": max(target_set()["interaction_force_N"], 1.5 * system.minimum_interaction_force()),
        "shear": 0.0,
        "twist": 0.0,
    }
    out = {}
    for key in ("fint", "shear", "twist"):
        a, b = getattr(task, key)
        a = b if a is None else a
        b = a if b is None else b
        out[key] = (defaults[key], defaults[key]) if a is None else (a, b)
    return out


def end_states(system: BimanualSystem, task: Task) -> tuple[EndCondition, EndCondition]:
    """The boundary state of both ends, as `EndCondition` objects.

    An end whose squeeze, shear and twist are all given has its torques from the inverse
    dynamics at ``(p, pd, pdd)`` (at rest, the static grip). Raises `InfeasibleProblemError`
    when such an end grip is outside a friction cone or puts the centre of pressure off the
    palm.
    """
    guess_internal = _guess_internal(system, task)
    ends = []
    for k, where in enumerate(("start", "goal")):
        end = task.end_state(k)
        internal = (end["fint"], end["shear"], end["twist"])
        values = [guess_internal[key][k] for key in ("fint", "shear", "twist")]
        pose, velocity = end["pose"], end["velocity"]
        tau = system.grip(pose, velocity, end["acceleration"], *values)
        if all(v is not None for v in internal):
            _check_end_grip(system, task, where, pose, velocity, tau, values)
        ends.append(EndCondition(np.r_[pose, velocity, tau], end["acceleration"], internal))
    return ends[0], ends[1]


def _check_end_grip(system, task, where, pose, velocity, tau, values) -> None:
    fint, shear, twist = values
    forces = system.contact_forces(pose, velocity, tau)
    if forces.min_friction_margin < 0:
        if task.at_rest:
            needed = system.minimum_interaction_force(shear, twist)
            raise InfeasibleProblemError(
                f"friction constraint: with mu = {system.mu:g} the palms cannot hold the "
                f"{system.weight:.2f} N weight at the {where} with fint = {fint:g} N; "
                f"it needs fint >= {needed:.2f} N (or a larger mu)"
            )
        raise InfeasibleProblemError(
            f"friction constraint: with mu = {system.mu:g} the grip at the {where} (fint = "
            f"{fint:g} N, shear {shear:g} N, twist {twist:g} N m, with the given velocity and "
            f"acceleration) is outside a friction cone by {-forces.min_friction_margin:.3g} N"
        )
    if forces.min_cop_margin < 0:
        raise InfeasibleProblemError(
            f"centre-of-pressure constraint: at the {where} the twist {twist:g} N m "
            f"and shear {shear:g} N put the centre of pressure off the palm "
            f"(half-width {system.handle.palm_half_width:g} m) with fint = {fint:g} N"
        )


def check_unique(system: BimanualSystem, task: Task) -> None:
    """Refuse free internal conditions that leave the optimum non-unique.

    A condition free at both ends is chosen by the cost only if the torques it needs change
    along the path; when a unit of it needs the same torques at the start and at the goal pose
    (Cartesian gantries that do not turn, for example), a constant amount of it changes neither
    the motion nor the cost. The twist free at both ends is refused by `Task` itself.
    """
    for key in ("fint", "shear"):
        if getattr(task, key) != (None, None):
            continue
        directions = []
        for pose in (task.start, task.goal):
            unit = {"fint": 0.0, "shear": 0.0, "twist": 0.0}
            zero = system.static_grip(pose, **unit)
            unit[key] = 1.0
            directions.append(system.static_grip(pose, **unit) - zero)
        scale = max(np.abs(directions[0]).max(), 1e-12)
        if np.abs(directions[0] - directions[1]).max() < 1e-9 * scale:
            raise InputError(
                f"{key} is free at both ends, but for this system and task a constant {key} "
                "needs the same torques at the start and at the goal, so neither the motion nor "
                f"the cost can choose it (the optimum is not unique); give {key} at one end"
            )


def initial_guess(system: BimanualSystem, task: Task, nodes: int) -> np.ndarray:
    """Minimum-jerk path (the quintic through both end states) with the inverse-dynamics torques
    of the end forces interpolated along it, by node (18 x N+1)."""
    times = np.linspace(0.0, task.duration, nodes + 1)
    p, pd, pdd = task.minimum_jerk(times)
    s = times / task.duration
    internal = _guess_internal(system, task)
    along = [(1 - s) * a + s * b for a, b in (internal[key] for key in internal)]
    if task.at_rest:  # the static grip along the path, as in the loop below
        taus = system.grips(p, np.zeros_like(p), np.zeros_like(p), *along)
    else:
        taus = system.grips(p, pd, pdd, *along)
    if taus is not None:  # every node reachable: all at once
        rates = np.gradient(taus, times, axis=0)
        return np.vstack([p.T, pd.T, taus.T, rates.T])
    taus = []  # a node is out of reach: the node by node loop names it
    for k in range(nodes + 1):
        fint, shear, twist = (
            (1 - s[k]) * a + s[k] * b for a, b in (internal[key] for key in internal)
        )
        try:
            if task.at_rest:
                taus.append(system.static_grip(p[k], fint, shear, twist))
            else:
                taus.append(system.grip(p[k], pd[k], pdd[k], fint, shear, twist))
        except UnreachablePoseError as error:
            raise UnreachablePoseError(
                f"the straight path from start to goal leaves the workspace at t = {times[k]:.2f} s "
                f"(initial guess): {error}",
                error.arm,
                error.distance_m,
            ) from None
    taus = np.array(taus)
    rates = np.gradient(taus, times, axis=0)
    return np.vstack([p.T, pd.T, taus.T, rates.T])


def _resampled_guess(previous: Solution, nodes: int) -> np.ndarray:
    """States and controls of a previous solution at ``nodes`` intervals (normalised time)."""
    s_old = previous.t / previous.t[-1]
    s_new = np.linspace(0.0, 1.0, nodes + 1)
    states = np.hstack([previous.p, previous.pd, stacked(previous.tau)])
    resample = lambda values: np.column_stack(  # noqa: E731
        [np.interp(s_new, s_old, values[:, j]) for j in range(values.shape[1])]
    )
    scale = previous.t[-1]
    return np.vstack([resample(states).T, resample(stacked(previous.taudot) * scale).T])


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
            **PLANAR.recorded(options),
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
    solution.check(options)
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
