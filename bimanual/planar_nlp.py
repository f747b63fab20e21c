"""The planar interval model and the planar NLP built on the multiple-shooting transcription.

State ``x = [p, pd, tau]`` (12), control ``u = taudot`` (6), piecewise constant on ``N``
intervals of length ``h = T / N``. Each interval is integrated by fixed-step RK4 (``substeps``
steps), the running cost ``integral of L dt`` together with the state.

Following Crocoddyl, `IntervalModel` holds one interval (dynamics, cost, constraints) as the
kernels of `bimanual.transcription.kernels`, and `ShootingProblem` strings ``N`` of them together
(`bimanual.transcription.shooting.MultipleShooting`) with the planar boundary state as bounds.
The NLP's parameters are ``[h, weights, theta]``: the interval length ``h = T / N``, the cost
weights and every number of the system (`BimanualSystem.theta`). With ``compile`` the kernels
are C code compiled once and cached on disk under `ShootingProblem.cache_key`, which holds
neither ``N`` nor any number: one library serves every number of intervals, duration (of the
same RK4 substeps, `bimanual.ocp.default_substeps`), subject, handle, friction and boundary
state of an arm structure and cost terms.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import replace
from typing import Any

import casadi as ca
import numpy as np

from .boundary import EndCondition, _end_condition
from .contact import PALM_INDEX
from .costs import (
    CONTROL_ONLY_COSTS,
    COST_PARAMETERS,
    COST_RESIDUALS,
    PER_ARM_COSTS,
    NodeExpressions,
    arm_weighted,
    cost_parameter_values,
)
from .errors import InputError, OptionError
from .interval_flow import structure_rate
from .nlp_cache import COMPILER_FLAGS, source_fingerprint
from .options import PLANAR, OcpOptions
from .planar_path import GripTerms, grip_numbers, grip_size, path_constraints
from .system import BimanualSystem
from .system_functions import joint_accelerations
from .transcription import Kernels, MultipleShooting, RawResult, cost_derivatives, with_jacobian
from .transcription.kernels import rk4_jacobian, rk4_midpoint_jacobian, substep_kernels

NX, NU = 12, 6
KERNEL_OPTIONS = ("cop_limit", "joint_limits", "grip")
"""The fields of `OcpOptions` that shape the kernels (and so the compiled library's key)."""


def _differentiable(*inputs: bool) -> dict[str, Any]:
    """Function options marking which inputs are differentiated (the parameters are not)."""
    return {"is_diff_in": list(inputs)}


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


class IntervalModel:
    """Dynamics, running cost and path constraints of one shooting interval.

    Every function takes the system's parameter vector ``theta`` (`BimanualSystem.theta`) as
    its last input: the model holds only the system's structure.

    Functions (`kernels`, a `bimanual.transcription.kernels.Kernels`):
        ``step(x, u, h, theta) -> x_next``: ``substeps`` RK4 steps over the interval of length
        ``h`` [s];
        ``cost_residual(x, u, h, w, theta) -> r``: the residuals whose ``1/2 |r|^2`` is the
        interval's cost with weights ``w`` (exact for control-only costs, else the midpoint rule
        on each RK4 substep);
        ``path(x, theta) -> g``: path constraint values at a node, bounded by `path_bounds`
        (names and sizes; the numbers, the joint limits, come from `path_limits` of a system);
        ``end(x, theta) -> g``: the end constraints ``[pdd, fint, shear, twist, path]``;
        ``step_jacobian``, ``path_jacobian``, ``end_jacobian``: the same inputs, the value and
        its Jacobian with respect to ``(x, u)`` (step) or ``x`` (path, end);
        ``cost_gradient``, ``cost_gauss_newton``: ``(r, J_r^T r)`` and ``triu(J_r^T J_r)``.

    They are made (`kernels_from`) of the SX `units`: one RK4 substep ``substep(x, u, dt,
    theta)``, the dynamics with their Jacobian ``dynamics_jacobian(x, u, theta) -> (xdot,
    dxdot/d(x, u))`` (the substep's Jacobian is chained from it in MX,
    `bimanual.transcription.kernels.rk4_jacobian`), ``path``, ``end`` and their Jacobians, and
    the cost's units; with more than one substep, ``step`` and the cost chain the substep's units in MX
    (`bimanual.transcription.kernels.substep_kernels`). The units are what a library compiles.
    """

    def __init__(self, system: BimanualSystem, weights: dict[str, float], options: OcpOptions):
        x, u = ca.SX.sym("x", NX), ca.SX.sym("u", NU)
        # w: the term weights, then COST_PARAMETERS (arm weights, viscosities)
        w = ca.SX.sym("w", len(weights) + len(COST_PARAMETERS))
        arm_weights, viscosity = w[len(weights) : len(weights) + 2], w[len(weights) + 2 :]
        h = ca.SX.sym("h")
        # theta: the system's numbers, then the grip model's (`grip_numbers`)
        theta = ca.SX.sym("theta", system.theta.size + grip_size(options))
        theta_system = theta[: system.theta.size]
        self.options = options
        pdd, palm = system.parametric.motion(x[:3], x[3:6], x[6:], theta_system)[:2]
        xdot = ca.vertcat(x[3:6], pdd, u)
        arm_sizes = (system.arms["left"].nq, system.arms["right"].nq)
        node = NodeExpressions(x=x, u=u, xdot=xdot, pdd=pdd, palm=palm)
        if "commanded_torque_change" in weights:  # qdd only where it is needed
            node = replace(
                node,
                qdd=joint_accelerations(system, x[:3], x[3:6], pdd, theta),
                viscosity=ca.vertcat(
                    ca.repmat(viscosity[0], arm_sizes[0], 1),
                    ca.repmat(viscosity[1], arm_sizes[1], 1),
                ),
            )
        dynamics = ca.Function("dynamics", [x, u, theta], [xdot])
        # the unit of the substep's Jacobian: the dynamics and their Jacobian, chained through
        # RK4's stages in MX (`rk4_jacobian`), so that gcc compiles one evaluation, not four
        self.dynamics_jacobian = ca.Function(
            "interval_dynamics_jacobian",
            [x, u, theta],
            [xdot, ca.jacobian(xdot, ca.vertcat(x, u))],
            ["x", "u", "theta"],
            ["xdot", "jacobian"],
        )
        self.rate = structure_rate(system)  # not a kernel: what a solution's check integrates
        terms = []
        for k, name in enumerate(weights):  # sqrt(w_k) r_k; per-arm terms by arm weight too
            term = COST_RESIDUALS[name](node)
            if name in PER_ARM_COSTS:
                term = arm_weighted(term, arm_weights, arm_sizes)
            terms.append(ca.sqrt(w[k]) * term)
        residual = ca.Function("residual", [x, u, w, theta], [ca.vertcat(*terms)])
        # one RK4 substep of length dt; the interval of h is `substeps` of them (in MX, from the
        # substep's units: `substep_kernels`), so that the C code does not grow with them
        dt = ca.SX.sym("dt")
        k1 = dynamics(x, u, theta)
        k2 = dynamics(x + dt / 2 * k1, u, theta)
        k3 = dynamics(x + dt / 2 * k2, u, theta)
        k4 = dynamics(x + dt * k3, u, theta)
        # dt, h, the weights and theta are parameters: no derivatives with respect to them (else
        # every derivative of the NLP carries theta's seeds through the graph)
        self.substep = ca.Function(
            "interval_substep",
            [x, u, dt, theta],
            [x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)],
            ["x", "u", "h", "theta"],
            ["x_next"],
            _differentiable(True, True, False, False),
        )
        self.control_only = all(name in CONTROL_ONLY_COSTS for name in weights)
        if self.control_only:  # exact: r is constant on the interval
            residual_of_interval = ca.sqrt(h) * residual(x, u, w, theta)
            self._cost_units = (
                ca.Function(
                    "interval_cost_residual",
                    [x, u, h, w, theta],
                    [residual_of_interval],
                    _differentiable(True, True, False, False, False),
                ),
            )
            self._cost_units += cost_derivatives(self._cost_units[0], x, u, h, w, theta)
        else:  # midpoint rule on each substep, at RK4's midpoint state x + dt/2 k2
            substep_cost = ca.Function(
                "interval_substep_cost_residual",
                [x, u, dt, w, theta],
                [ca.sqrt(dt) * residual(x + dt / 2 * k2, u, w, theta)],
                _differentiable(True, True, False, False, False),
            )
            # the residual and its Jacobian at a state: the midpoint's chain is in MX
            at_state = residual(x, u, w, theta)
            residual_jacobian = ca.Function(
                "interval_residual_jacobian",
                [x, u, w, theta],
                [at_state, ca.jacobian(at_state, ca.vertcat(x, u))],
                ["x", "u", "w", "theta"],
                ["r", "jacobian"],
            )
            self._cost_units = (substep_cost, residual_jacobian)
        grip = GripTerms(x, u, xdot, palm, theta, theta[system.theta.size :])
        self.path_control = options.grip == "chance"  # its rows read the load's rate
        self.path, self.path_bounds = path_constraints(
            system, options, x, palm, theta, grip, with_rate=self.path_control
        )
        path_at_ends = self.path
        if self.path_control:  # no control at the end nodes: the rows without the load's rate
            path_at_ends = path_constraints(system, options, x, palm, theta, grip)[0]
        # value and Jacobian of each of them, by SX AD of one interval's expressions (the NLP
        # assembles its constraint Jacobian from these blocks: `ShootingProblem`)
        path_inputs = (x, u, theta) if self.path_control else (x, theta)
        self.path_jacobian = with_jacobian(self.path, *path_inputs)
        column = {name: palm[index] for name, index in PALM_INDEX.items()}
        internal = ca.vertcat(  # squeeze, internal shear, internal twist
            column["fint"],
            column["ft_left"] - column["ft_right"],
            column["mz_left"] - column["mz_right"],
        )
        self.end = ca.Function(
            "interval_end",
            [x, theta],
            [ca.vertcat(pdd, internal, path_at_ends(x, theta))],
            ["x", "theta"],
            ["g"],
            _differentiable(True, False),
        )
        self.end_size = 6 + self.path_bounds[0].size
        self.end_jacobian = with_jacobian(self.end, x, theta)
        self.kernels = self.kernels_from(self.units())
        self.step, self.cost_residual = self.kernels.step, self.kernels.cost_residual

    def units(self) -> tuple[ca.Function, ...]:
        """The SX functions of the kernels (`kernels_from`): one RK4 substep, the dynamics and
        their Jacobian (the substep's Jacobian is chained from them: `rk4_jacobian`), the path
        and end constraints and their Jacobians, and the cost: for control-only costs the
        interval's residual, gradient and Gauss-Newton Hessian, else a substep's residual and
        the residual's Jacobian at a state (chained: `rk4_midpoint_jacobian`); and, for the
        solution's check, the node dynamics ``interval_rate`` (`bimanual.interval_flow`).
        None depends on ``N`` or on the substeps."""
        constraints = (self.path, self.path_jacobian, self.end, self.end_jacobian)
        return (self.substep, self.dynamics_jacobian, self.rate, *constraints, *self._cost_units)

    def kernels_from(self, units: tuple[ca.Function, ...]) -> Kernels:
        """The interval's `Kernels` from ``units`` (of `units`, or their compiled code)."""
        substep, dynamics_jacobian, rate, path, path_jacobian, end, end_jacobian, *cost = units
        substep_jacobian = rk4_jacobian(dynamics_jacobian)
        substeps = self.options.substeps
        if self.control_only:
            step = substep_kernels(substeps, substep, substep_jacobian)
        else:  # a substep's residual at RK4's midpoint, and its Jacobian chained in MX
            substep_cost, residual_jacobian = cost
            cost_jacobian = rk4_midpoint_jacobian(dynamics_jacobian, residual_jacobian)
            step = substep_kernels(substeps, substep, substep_jacobian, substep_cost, cost_jacobian)
            step, cost = step[:2], step[2:]
        kernels = Kernels(*step, path, path_jacobian, end, end_jacobian, *cost)
        return replace(kernels, path_control=self.path_control, rate=rate)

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


class ShootingProblem(MultipleShooting):
    """The planar NLP of ``N`` intervals, built once and solved for many tasks and systems.

    Its parameters are ``[h, weights, theta]``: the interval length ``h = T / N`` [s], the cost
    weights and the system's numbers ``theta`` (`BimanualSystem.theta`). It serves every system
    with the `BimanualSystem.structure_key` of the one it was built from (``system``, kept for
    its structure only; `solve` takes the system to solve for). ``end_patterns``: which internal
    conditions are free at each end (fatrop's equality flags depend on them).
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
        self.system, self.weights, self.end_patterns = system, dict(weights), end_patterns
        self.options = options
        self.interval = IntervalModel(system, self.weights, options)
        equality = self._equality_flags(options.nodes) if options.solver == "fatrop" else None
        super().__init__(self.interval, options, self.cache_key(), equality)
        self.build_time = time.perf_counter() - started

    def cache_key(self) -> str:
        """The compiled kernels' key: what the generated code depends on, nothing numeric.

        The system's structure (`BimanualSystem.structure_key`: its numbers are parameters),
        the cost terms (their weights are parameters), the options that shape the kernels
        (`KERNEL_OPTIONS`), the CasADi version, the compiler flags and the code. Not the number
        of intervals (the kernels are those of one interval), nor the solver or Hessian (the
        same kernels serve them), tolerances, iteration limits, print levels or bounds.
        """
        description = {
            "structure": self.system.structure_key,
            "weights": list(self.weights),
            "options": {name: getattr(self.options, name) for name in KERNEL_OPTIONS},
            "casadi": ca.__version__,
            "compiler_flags": COMPILER_FLAGS,
            "code": source_fingerprint(),
        }
        return hashlib.sha256(
            json.dumps(description, sort_keys=True, default=str).encode()
        ).hexdigest()[:16]

    def _equality_flags(self, nodes: int) -> list[bool]:
        lower, upper, _ = self.interval.path_bounds
        stage = [True] * NX + list(lower == upper)
        ends = []
        for pattern in self.end_patterns:
            internal = (None if free else 0.0 for free in pattern)
            ends.append(EndCondition(np.zeros(NX), internal=tuple(internal)))
        flags = [end.equality_flags(lower, upper) for end in ends]
        return [True] * NX + flags[0] + stage * (nodes - 1) + flags[1]

    def bounds(
        self,
        start: EndCondition | np.ndarray,
        goal: EndCondition | np.ndarray,
        system: BimanualSystem | None = None,
    ):
        """Variable bounds by node ``(18, N + 1)`` and constraint bounds in stage order.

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
        lbg, ubg = self.constraint_bounds(end_bounds[0], (path_lower, path_upper), end_bounds[1])
        return lower, upper, lbg, ubg

    def _flatten(self, by_node: np.ndarray) -> np.ndarray:
        return self.flatten(by_node)

    def solve(
        self,
        start,
        goal,
        duration: float,
        guess: np.ndarray,
        weights: dict[str, float],
        system: BimanualSystem | None = None,
        options: OcpOptions | None = None,
        multipliers: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> RawResult:
        """Solve for one boundary state (`EndCondition` or whole end states) and duration [s],
        for ``system`` (of this problem's structure; default the one it was built from), with
        the arm weights, viscosities and grip model's numbers of ``options`` (default this
        problem's); from a previous solve's ``multipliers`` ``(lam_x, lam_g)`` too, if given
        (`MultipleShooting.run`)."""
        system = system or self.system
        if system.structure_key != self.system.structure_key:
            raise InputError(
                "this NLP was built for another arm structure; build one for this system"
            )
        lower, upper, lbg, ubg = self.bounds(start, goal, system)
        params = self.parameters(duration, weights, system, options)
        return self.run(guess, params, lower, upper, lbg, ubg, multipliers)

    def parameters(
        self,
        duration: float,
        weights: dict[str, float],
        system: BimanualSystem | None = None,
        options: OcpOptions | None = None,
    ) -> np.ndarray:
        """The NLP's parameters ``[h, w, theta]`` for a movement of ``duration`` [s]: ``h = T /
        N``, ``w`` the term weights then the arm weights and viscosities of ``options`` (default
        this problem's; `bimanual.costs.cost_parameter_values`), ``theta`` the system's
        numbers then the grip model's (`grip_numbers`)."""
        options = options or self.options
        cost_parameters = cost_parameter_values(options.viscosity, options.arm_weights)
        return np.r_[
            duration / self.options.nodes,
            [weights[k] for k in self.weights],
            cost_parameters,
            (system or self.system).theta,
            grip_numbers(options),
        ]

    def path_constraint_names(self) -> list[str]:
        return self.interval.path_bounds[2]
