"""The kernels of one shooting interval, and their library of compiled C code.

An interval model (planar: `bimanual.planar_nlp.IntervalModel`) hands the multiple-shooting
transcription (`bimanual.transcription.shooting`) the SX functions of one interval, all with the
parameters ``h`` (the interval length [s]), ``w`` (cost weights) and ``theta`` (the system's
numbers) as inputs that are not differentiated:

    step(x, u, h, theta) -> x_next                        the interval's integrator F
    step_jacobian(x, u, h, theta) -> (x_next, dF/d(x, u))
    path(x, theta) -> c                                   path constraints at a node
    path_jacobian(x, theta) -> (c, dc/dx)
    end(x, theta) -> e                                    end constraints (first and last node)
    end_jacobian(x, theta) -> (e, de/dx)
    cost_residual(x, u, h, w, theta) -> r                 the interval's cost is 1/2 |r|^2
    cost_gradient(x, u, h, w, theta) -> (r, J_r^T r)      with J_r = dr/d(x, u)
    cost_gauss_newton(x, u, h, w, theta) -> triu(J_r^T J_r)

The path constraints may read the node's control too (``path_control``: ``path(x, u, theta)``,
``path_jacobian -> (c, dc/d(x, u))``; a grip model on the load's rate does). A model may also
have, at the inner nodes, algebraic variables ``z`` (path constraints
``path(x, z, theta)``, ``path_jacobian -> (c, dc/d(x, z))``), and end constraints of the goal
other than those of the start (``goal``, ``goal_jacobian``); an end constraint may take its own
parameters as a third input (``end(x, theta, p_start)``, ``goal(x, theta, p_goal)``), which
the transcription appends to ``[h, w, theta]``. The step and its Jacobian may be MX functions
(an implicit step whose Jacobian is a function of its own), when the model is not compiled.

An interval model gives them as functions of a few *units* (`IntervalModel.units`), the SX
functions that are compiled: an interval of ``s`` equal substeps (RK4, say) is made of the
substep's units by `substep_kernels`, in MX, so that the C code is that of one substep
whatever ``s``. The units depend neither on the number of intervals nor on the substeps nor on
any number of the system, so one library (`compiled_kernels`) serves every ``N``, duration,
subject, handle and friction of a structure.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Protocol

import casadi as ca

from .. import nlp_cache


def with_jacobian(function: ca.Function, *inputs: ca.SX) -> ca.Function:
    """``(inputs) -> (y, dy/dz)`` of ``function``'s one output ``y``, with ``z`` its
    differentiated inputs (``is_diff_in``): one SX graph for both, so that the value comes with
    the Jacobian at no extra cost."""
    value = function(*inputs)
    differentiated = [z for z, diff in zip(inputs, function.is_diff_in()) if diff]
    return ca.Function(
        f"{function.name()}_jacobian",
        list(inputs),
        [value, ca.jacobian(value, ca.vertcat(*differentiated))],
        function.name_in(),
        [function.name_out(0), "jacobian"],
    )


def cost_derivatives(cost_residual: ca.Function, *inputs: ca.SX) -> tuple[ca.Function, ...]:
    """``cost_gradient`` and ``cost_gauss_newton`` of a ``cost_residual`` (see the module)."""
    residual = cost_residual(*inputs)
    differentiated = [z for z, diff in zip(inputs, cost_residual.is_diff_in()) if diff]
    jacobian = ca.jacobian(residual, ca.vertcat(*differentiated))
    name = cost_residual.name().replace("cost_residual", "cost")
    names_in = cost_residual.name_in()
    gradient = ca.Function(
        f"{name}_gradient",
        list(inputs),
        [residual, ca.mtimes(jacobian.T, residual)],
        names_in,
        ["r", "gradient"],
    )
    gauss_newton = ca.Function(
        f"{name}_gauss_newton",
        list(inputs),
        [ca.triu(ca.mtimes(jacobian.T, jacobian))],
        names_in,
        ["hessian"],
    )
    return gradient, gauss_newton


@dataclass(frozen=True)
class Kernels:
    """The functions of one interval (see the module); ``compiled`` when they are loaded from a
    library (``casadi.external``, without derivatives), else the SX functions themselves."""

    step: ca.Function
    step_jacobian: ca.Function
    path: ca.Function
    path_jacobian: ca.Function
    end: ca.Function
    end_jacobian: ca.Function
    cost_residual: ca.Function
    cost_gradient: ca.Function
    cost_gauss_newton: ca.Function
    compiled: bool = False
    goal: ca.Function | None = None  # the goal's end constraints, if not those of the start
    goal_jacobian: ca.Function | None = None
    path_control: bool = False  # path(x, u, theta): the path constraints read the node's control
    rate: ca.Function | None = None  # not the NLP's: the dynamics a solution's check integrates

    def functions(self) -> tuple[ca.Function, ...]:
        flags = ("compiled", "path_control", "rate")
        values = (getattr(self, f.name) for f in fields(self) if f.name not in flags)
        return tuple(value for value in values if value is not None)

    @property
    def nx(self) -> int:
        return self.step.size1_in(0)

    @property
    def nu(self) -> int:
        return self.step.size1_in(1)

    @property
    def path_size(self) -> int:
        return self.path.size1_out(0)

    @property
    def end_size(self) -> int:
        """Number of the start's end constraints (and of the goal's, without ``goal``)."""
        return self.end.size1_out(0)

    @property
    def goal_size(self) -> int:
        return (self.goal or self.end).size1_out(0)

    @property
    def algebraic_size(self) -> int:
        """Algebraic variables ``z`` per inner node (the path's middle input, if any)."""
        return self.path.size1_in(1) if self.path.n_in() == 3 and not self.path_control else 0

    @property
    def end_parameter_sizes(self) -> tuple[int, int]:
        """Sizes of the start's and the goal's own parameters (their third input, if any)."""
        ends = (self.end, self.goal or self.end)
        return tuple(end.size1_in(2) if end.n_in() == 3 else 0 for end in ends)

    @property
    def parameter_sizes(self) -> tuple[int, int]:
        """Sizes of the cost weights ``w`` and of the system's numbers ``theta``."""
        return self.cost_residual.size1_in(3), self.step.size1_in(3)


class IntervalModel(Protocol):
    """What the transcription asks of an interval model.

    Optional attributes, asked when present (`shooting.MultipleShooting`): ``compilable``
    (default true: its units can be compiled to C), ``given_derivatives`` (default true: the
    NLP's derivatives are assembled from the kernels' Jacobians), ``hessian_regularization``
    (values per state, control and algebraic variable of a diagonal added to the Gauss-Newton
    Hessian) and ``solver_options`` (more options of the NLP solver).
    """

    def units(self) -> tuple[ca.Function, ...]:
        """The SX functions the kernels are made of (what a library compiles)."""

    def kernels_from(self, units: tuple[ca.Function, ...]) -> Kernels:
        """The interval's kernels from ``units`` (those of `units`, or their compiled code)."""


def compiled_kernels(
    model: IntervalModel, key: str, wait: bool = True
) -> tuple[Kernels | None, nlp_cache.BackgroundLibrary | None]:
    """The kernels of ``model`` from its units' library ``<cache>/nlp_<key>.so`` (compiled first
    when it is missing and ``wait``), or ``None`` and the `nlp_cache.BackgroundLibrary` to start
    (see `nlp_cache.compiled_functions`)."""
    loaded, background = nlp_cache.compiled_functions(
        model.units(), key, wait=wait, what="the NLP's kernels"
    )
    return (None if loaded is None else loaded_kernels(model, loaded)), background


def loaded_kernels(model: IntervalModel, units: tuple[ca.Function, ...]) -> Kernels:
    """``model``'s kernels of units loaded from a library (in the order of `units`)."""
    return replace(model.kernels_from(units), compiled=True)


def _rk4_stages(dynamics_jacobian: ca.Function, x, u, dt, theta, stages: int):
    """The first ``stages`` RK4 slopes ``k_i = f(x_i, u)`` and their derivatives
    ``dk_i/d(x, u)``, and the state after them (``x_{stages+1}``, with its derivative), chained
    in MX from the dynamics' value and Jacobian (see `rk4_jacobian`)."""
    nx, nu = x.numel(), u.numel()
    along_x = ca.MX(ca.horzcat(ca.DM.eye(nx), ca.DM(nx, nu)))  # S = dx/d(x, u)
    along_u = ca.MX(ca.horzcat(ca.DM(nu, nx), ca.DM.eye(nu)))  # E = du/d(x, u)
    slopes, derivatives = [], []
    state, state_derivative = x, along_x
    for fraction in (0.5, 0.5, 1.0)[:stages]:
        slope, jacobian = dynamics_jacobian(state, u, theta)
        slopes.append(slope)
        derivatives.append(ca.mtimes(jacobian, ca.vertcat(state_derivative, along_u)))
        state = x + fraction * dt * slope
        state_derivative = along_x + fraction * dt * derivatives[-1]
    return slopes, derivatives, (state, state_derivative), (along_x, along_u)


def rk4_jacobian(dynamics_jacobian: ca.Function) -> ca.Function:
    """One RK4 substep and its Jacobian, ``(x, u, dt, theta) -> (x_next, dx_next/d(x, u))``,
    chained in MX from the dynamics' value and Jacobian ``(x, u, theta) -> (f, df/d(x, u))``.

    With ``S = dx/d(x, u) = [I 0]``, ``E = du/d(x, u) = [0 I]`` and the stages
    ``x_1 = x``, ``x_2 = x + dt/2 k_1``, ``x_3 = x + dt/2 k_2``, ``x_4 = x + dt k_3``,
    ``k_i = f(x_i, u)``:

        dk_i = df/d(x, u)(x_i, u) [dx_i; E],   dx_i = S + c_i dt dk_{i-1}  (c = 0, 1/2, 1/2, 1)
        x_next = x + dt/6 (k_1 + 2 k_2 + 2 k_3 + k_4),   J = S + dt/6 (dk_1 + 2 dk_2 + 2 dk_3 + dk_4)

    The same numbers as SX's AD through the four stages (to rounding), but the unit that is
    compiled is one evaluation of ``f`` and its Jacobian: about a seventh of the C code of the
    whole substep's Jacobian, and gcc's time grows faster than the code (its register
    allocation: 27 s against 1.9 s at ``-O1`` for the default planar arms).
    """
    x, u, dt, theta = _symbols(dynamics_jacobian)
    slopes, derivatives, (x4, dx4), (along_x, along_u) = _rk4_stages(
        dynamics_jacobian, x, u, dt, theta, 3
    )
    k4, jacobian = dynamics_jacobian(x4, u, theta)
    d4 = ca.mtimes(jacobian, ca.vertcat(dx4, along_u))
    (k1, k2, k3), (d1, d2, d3) = slopes, derivatives
    return ca.Function(
        "interval_substep_jacobian",
        [x, u, dt, theta],
        [x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4), along_x + dt / 6 * (d1 + 2 * d2 + 2 * d3 + d4)],
        ["x", "u", "h", "theta"],
        ["x_next", "jacobian"],
    )


def rk4_midpoint_jacobian(
    dynamics_jacobian: ca.Function, residual_jacobian: ca.Function
) -> ca.Function:
    """The midpoint rule's residual on one RK4 substep and its Jacobian,
    ``(x, u, dt, w, theta) -> (sqrt(dt) r(x_m, u), d/d(x, u))``, at RK4's midpoint state
    ``x_m = x + dt/2 k_2`` (`rk4_jacobian`'s stages), chained in MX from the dynamics' Jacobian
    and the residual's ``(x, u, w, theta) -> (r, dr/d(x, u))``:

        d(sqrt(dt) r)/d(x, u) = sqrt(dt) dr/d(x, u)(x_m, u) [dx_m; E],   dx_m = S + dt/2 dk_2
    """
    x, u, dt, theta = _symbols(dynamics_jacobian)
    w = ca.MX.sym("w", residual_jacobian.size1_in(2))
    _, _, (midpoint, derivative), (_, along_u) = _rk4_stages(dynamics_jacobian, x, u, dt, theta, 2)
    residual, jacobian = residual_jacobian(midpoint, u, w, theta)
    return ca.Function(
        "interval_substep_cost_residual_jacobian",
        [x, u, dt, w, theta],
        [
            ca.sqrt(dt) * residual,
            ca.sqrt(dt) * ca.mtimes(jacobian, ca.vertcat(derivative, along_u)),
        ],
        ["x", "u", "h", "w", "theta"],
        ["r", "jacobian"],
    )


def _symbols(dynamics_jacobian: ca.Function) -> tuple[ca.MX, ...]:
    """MX symbols ``x``, ``u``, ``dt``, ``theta`` of the dynamics' sizes."""
    nx, nu = dynamics_jacobian.size1_in(0), dynamics_jacobian.size1_in(1)
    theta = ca.MX.sym("theta", dynamics_jacobian.size1_in(2))
    return ca.MX.sym("x", nx), ca.MX.sym("u", nu), ca.MX.sym("h"), theta


def substep_kernels(substeps: int, substep, substep_jacobian, cost=None, cost_jacobian=None):
    """``step``, ``step_jacobian`` (and, given a substep's cost residual and its Jacobian,
    ``cost_residual``, ``cost_gradient``, ``cost_gauss_newton``) of an interval of ``substeps``
    equal substeps ``x_{i+1} = f(x_i, u, h / s, theta)``, in MX.

    The Jacobians follow the chain rule, ``d x_{i+1}/d(x, u) = f_(x,u) [d x_i/d(x, u); 0 I]``;
    the residuals of the substeps are stacked, ``r = [r(x_0), ..., r(x_{s-1})]``. With one
    substep the units are the step itself (the cost functions are still made from the Jacobian).
    """
    nx, nu = substep.size1_in(0), substep.size1_in(1)
    x, u, h = ca.MX.sym("x", nx), ca.MX.sym("u", nu), ca.MX.sym("h")
    theta = ca.MX.sym("theta", substep.size1_in(3))
    dt = h / substeps
    below = ca.MX(ca.horzcat(ca.DM(nu, nx), ca.DM.eye(nu)))  # d u / d(x, u)
    states, jacobians = [x], [ca.MX(ca.horzcat(ca.DM.eye(nx), ca.DM(nx, nu)))]
    x_next = x
    for _ in range(substeps):
        x_next = substep(x_next, u, dt, theta)
        states.append(x_next)
    chained = [x]  # the states again, from the Jacobian's values (no second evaluation)
    for i in range(substeps):
        value, jacobian = substep_jacobian(chained[i], u, dt, theta)
        chained.append(value)
        jacobians.append(ca.mtimes(jacobian, ca.vertcat(jacobians[i], below)))
    names, diff = ["x", "u", "h", "theta"], {"is_diff_in": [True, True, False, False]}
    out = [
        substep
        if substeps == 1
        else ca.Function("step", [x, u, h, theta], [x_next], names, ["x_next"], diff),
        substep_jacobian
        if substeps == 1
        else ca.Function(
            "step_jacobian",
            [x, u, h, theta],
            [chained[-1], jacobians[-1]],
            names,
            ["x_next", "jacobian"],
        ),
    ]
    if cost is None:
        return tuple(out)
    w = ca.MX.sym("w", cost.size1_in(3))
    residuals, cost_jacobians = [], []
    for i in range(substeps):
        residual, jacobian = cost_jacobian(chained[i], u, dt, w, theta)
        residuals.append(residual)
        cost_jacobians.append(ca.mtimes(jacobian, ca.vertcat(jacobians[i], below)))
    r, jacobian = ca.vertcat(*residuals), ca.vertcat(*cost_jacobians)
    inputs, names = [x, u, h, w, theta], ["x", "u", "h", "w", "theta"]
    value = ca.vertcat(*[cost(states[i], u, dt, w, theta) for i in range(substeps)])
    out.append(
        ca.Function(
            "cost_residual",
            inputs,
            [value],
            names,
            ["r"],
            {"is_diff_in": [True, True, False, False, False]},
        )
    )
    out.append(
        ca.Function(
            "cost_gradient", inputs, [r, ca.mtimes(jacobian.T, r)], names, ["r", "gradient"]
        )
    )
    out.append(
        ca.Function(
            "cost_gauss_newton",
            inputs,
            [ca.triu(ca.mtimes(jacobian.T, jacobian))],
            names,
            ["hessian"],
        )
    )
    return tuple(out)
