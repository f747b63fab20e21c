"""Multiple shooting: the NLP of ``N`` intervals assembled from one interval's kernels.

The transcription knows nothing of the model: it takes an interval model
(`kernels.IntervalModel`: its units and the `Kernels` made of them), and from the kernels (their
input and output sizes give the state size ``nx``, the control size ``nu``, the number of path
and end constraints and of parameters) and lays out

    w = [x_0, u_0, x_1, u_1, z_1, ..., x_{N-1}, u_{N-1}, z_{N-1}, x_N]   (stage by stage)
    p = [h, weights, theta, start parameters, goal parameters]
    min  sum_k 1/2 |r(x_k, u_k)|^2
    g = [x_1 - F(x_0, u_0), e_0(x_0),  x_{k+1} - F(x_k, u_k), c(x_k, z_k) (k = 1..N-1),
         e_N(x_N)]

with ``Function.map`` over the intervals in an MX graph (`layout.Layout`: where each variable
and constraint is). The algebraic variables ``z_k`` (none for the planar model; the palms'
contact variables of the 3-D model) exist where the path constraints hold; the end constraints
of the start and the goal may differ and take their own parameters (`kernels.Kernels`). Every
derivative the solver needs is assembled from the kernels' values and Jacobians, never by
CasADi's AD through the graph: ``grad_f = J_r^T r`` (stacked per stage), ``jac_g``
block-sparse from ``dF/d(x, u)``, ``dc/d(x, z)``, ``de/dx`` and the identities of ``x_{k+1}``,
and the Gauss-Newton ``hess_lag = lam_f diag(J_r^T J_r)`` (plus the model's regularisation
diagonal, if it gives one). So the kernels can be compiled C code (`kernels.compiled_kernels`:
one library for every ``N``), which has no derivatives.

What the kernels cannot serve falls back to the uncompiled SX kernels (the NLP's graph, which
CasADi differentiates), with a line in the log: the exact Hessian (second derivatives of the
graph) and fatrop (which takes no given derivatives and uses the exact Hessian).
Limited-memory IPOPT needs only ``grad_f`` and ``jac_g`` and runs compiled.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ..nlp_cache import BackgroundLibrary
from .kernels import IntervalModel, Kernels, compiled_kernels, loaded_kernels
from .layout import Layout
from .solver import IPOPT_WARM_START, SOLVER_LOCK, ipopt_options, run_solver

logger = logging.getLogger(__name__)

# CasADi's own multipliers after the solve ('nlp_grad') need the reverse derivative of the graph,
# which compiled kernels lack: the multipliers are IPOPT's, f and g its last evaluations
WITHOUT_NLP_GRAD = {
    "no_nlp_grad": True,
    "calc_lam_p": False,
    "calc_lam_x": False,
    "calc_f": False,
    "calc_g": False,
}


@dataclass
class RawResult:
    """What the NLP solver returned, before checks."""

    w: np.ndarray  # (nx + nu, N + 1) states and controls by node (no control at node N)
    objective: float
    success: bool
    return_status: str
    iterations: int
    solve_time: float
    constraint_multipliers: np.ndarray
    compiled: bool = False  # whether compiled C code evaluated the NLP's kernels
    variable_multipliers: np.ndarray | None = None  # IPOPT's bound multipliers ``lam_x``
    warm_started: bool = False  # whether the solve started from given multipliers


def stage_order(defects: ca.MX, path: ca.MX, ends: list[ca.MX]) -> ca.MX:
    """The constraints stage by stage: stage ``k`` holds defect ``k`` (``x_{k+1} - F(x_k,
    u_k)``, the sign fatrop wants), then the path constraints of node ``k``; the end
    constraints are those of the first stage and of the last (node ``N``)."""
    return ca.vertcat(defects[:, 0], ends[0], ca.vec(ca.vertcat(defects[:, 1:], path)), ends[1])


class MultipleShooting:
    """The NLP of ``options.nodes`` intervals of ``model`` (its `kernels.Kernels`), and its
    solver.

    ``options`` is any object with the fields ``nodes``, ``solver`` (``"ipopt"`` or
    ``"fatrop"``), ``hessian`` (``"gauss-newton"``, ``"exact"``, ``"limited-memory"``),
    ``tolerance``, ``max_iterations``, ``print_level`` and ``compile`` (``True``, ``False``,
    ``"auto"``: see `bimanual.ocp.OcpOptions`). ``key`` names the kernels' library (it must not
    depend on ``N``); ``equality`` gives fatrop the constraints that are equalities.

    The transcription asks the model (`kernels.IntervalModel`) what it supports: ``compilable``
    (whether its units can be compiled to C, default true), ``given_derivatives`` (whether the
    NLP's derivatives are assembled from the kernels' Jacobians, default true; else CasADi
    differentiates the NLP's graph for ``grad_f`` and ``jac_g``), ``hessian_regularization``
    (``None`` or the diagonal's values per state, control and algebraic variable, added to the
    Gauss-Newton Hessian) and ``solver_options`` (more options of the solver).
    """

    def __init__(
        self, model: IntervalModel, options: Any, key: str, equality: list[bool] | None = None
    ):
        self.model, self.kernels = model, model.kernels_from(model.units())
        self.options, self.key, self.equality = options, key, equality
        kernels = self.kernels
        self.nx, self.nu = kernels.nx, kernels.nu
        n = options.nodes
        self.stage_layout = Layout(
            self.nx,
            self.nu,
            kernels.algebraic_size,
            n,
            kernels.end_size,
            kernels.path_size,
            kernels.goal_size,
        )
        params = ca.MX.sym("params", 1 + sum(kernels.parameter_sizes + kernels.end_parameter_sizes))
        self._symbols = (*self.stage_layout.symbols(), params)
        self.background: BackgroundLibrary | None = None  # a library compiled for later solves
        used = kernels
        compilable = getattr(model, "compilable", True)
        if options.compile and compilable and self._compilable():
            loaded, self.background = compiled_kernels(model, key, wait=options.compile is True)
            used = loaded or kernels
        elif options.compile and compilable:
            logger.log(
                logging.WARNING if options.compile is True else logging.INFO,
                "%s with the %s Hessian needs derivatives that the compiled kernels lack: "
                "solving with the uncompiled SX kernels",
                options.solver,
                options.hessian,
            )
        self._assemble(used)

    def _compilable(self) -> bool:
        o = self.options
        return o.solver == "ipopt" and o.hessian in ("gauss-newton", "limited-memory")

    def _parameters(self, kernels: Kernels, params: ca.MX) -> tuple[ca.MX, ...]:
        """``(h, weights, theta, start parameters, goal parameters)`` of ``params``."""
        sizes = [1, *kernels.parameter_sizes, *kernels.end_parameter_sizes]
        offsets = np.cumsum([0, *sizes])
        if not any(kernels.end_parameter_sizes):  # [h, weights, theta]
            n_weights = sizes[1]
            empty = ca.MX(0, 1)
            return params[0], params[1 : 1 + n_weights], params[1 + n_weights :], empty, empty
        h = params[0]
        return (h, *(params[int(a) : int(b)] for a, b in zip(offsets[1:-1], offsets[2:])))

    def _path_inputs(self, states, algebraic, theta, controls=None) -> list[ca.MX]:
        n = self.options.nodes
        if self.kernels.path_control:
            return [states[:, 1:n], controls[:, 1:n], theta]
        if self.stage_layout.nz:
            return [states[:, 1:n], algebraic, theta]
        return [states[:, 1:n], theta]

    @staticmethod
    def _end_inputs(function: ca.Function, x, theta, end_parameters) -> list[ca.MX]:
        return [x, theta, end_parameters] if function.n_in() == 3 else [x, theta]

    def _ends(self, kernels: Kernels, states, theta, p_start, p_goal, jacobian: bool) -> list:
        """The start's and the goal's end constraints (with their Jacobians if ``jacobian``)."""
        n = self.options.nodes
        start, goal = (
            (kernels.end_jacobian, kernels.goal_jacobian or kernels.end_jacobian)
            if jacobian
            else (kernels.end, kernels.goal or kernels.end)
        )
        return [
            start(*self._end_inputs(start, states[:, 0], theta, p_start)),
            goal(*self._end_inputs(goal, states[:, n], theta, p_goal)),
        ]

    def _assemble(self, kernels: Kernels) -> None:
        """The NLP and its solver from ``kernels`` (SX functions or their compiled code)."""
        self.used_kernels = kernels
        variables, states, controls, algebraic, params = self._symbols
        n = self.options.nodes
        h, weights, theta, p_start, p_goal = self._parameters(kernels, params)
        x_next = kernels.step.map(n)(states[:, :n], controls, h, theta)
        residuals = kernels.cost_residual.map(n)(states[:, :n], controls, h, weights, theta)
        path = kernels.path.map(n - 1)(*self._path_inputs(states, algebraic, theta, controls))
        ends = self._ends(kernels, states, theta, p_start, p_goal, jacobian=False)
        nlp = {
            "x": variables,
            "p": params,
            "f": 0.5 * ca.sumsqr(ca.vec(residuals)),
            "g": stage_order(states[:, 1:] - x_next, path, ends),
        }
        options = {**self._solver_options(), **getattr(self.model, "solver_options", {})}
        given = getattr(self.model, "given_derivatives", True)
        if given:
            g, jacobian = self._constraints_and_jacobian(kernels, states, controls, algebraic)
            self.constraint_jacobian = ca.Function(
                "nlp_jac_g", [variables, params], [g, jacobian], ["x", "p"], ["g", "jac_g_x"]
            )
        if self.options.solver == "ipopt":
            if given:
                options.update(WITHOUT_NLP_GRAD)
                options["grad_f"] = self._gradient(kernels, states, controls, algebraic)
                options["jac_g"] = self.constraint_jacobian
            if self.options.hessian == "gauss-newton":
                options["hess_lag"] = self._gauss_newton(kernels, nlp, states, controls, algebraic)
        self.solver = ca.nlpsol("ocp", self.options.solver, nlp, options)
        self._warm_solver: tuple[dict, dict, ca.Function | None] = (nlp, options, None)

    @property
    def takes_multipliers(self) -> bool:  # whether `run` takes a previous solve's multipliers
        return self.options.solver == "ipopt"

    def warm_solver(self) -> ca.Function:
        """The NLP's solver with `IPOPT_WARM_START`, made at its first use (and again after
        the kernels change): a second ``nlpsol`` of the same functions."""
        nlp, options, solver = self._warm_solver
        if solver is None:
            solver = ca.nlpsol("ocp_warm", "ipopt", nlp, {**options, **IPOPT_WARM_START})
            self._warm_solver = (nlp, options, solver)
        return solver

    def _gradient(self, kernels, states, controls, algebraic) -> ca.Function:
        """``(f, grad_f)`` from the kernels: ``J_r^T r`` per stage, zero for ``z_k`` and
        ``x_N``."""
        variables, _, _, _, params = self._symbols
        nx, nz, n = self.nx, self.stage_layout.nz, self.options.nodes
        h, weights, theta, _, _ = self._parameters(kernels, params)
        cost = kernels.cost_gradient.map(n)(states[:, :n], controls, h, weights, theta)
        # dense: IPOPT reads the gradient as a dense vector (a structural zero, such as
        # the states' entries of a control-only cost, would shift the entries after it)
        if nz:
            inner = ca.vec(ca.vertcat(cost[1][:, 1:], ca.MX(nz, n - 1)))
            gradient = ca.densify(ca.vertcat(cost[1][:, 0], inner, ca.MX(nx, 1)))
        else:
            gradient = ca.densify(ca.vertcat(ca.vec(cost[1]), ca.MX(nx, 1)))
        return ca.Function(
            "nlp_grad_f",
            [variables, params],
            [0.5 * ca.sumsqr(ca.vec(cost[0])), gradient],
            ["x", "p"],
            ["f", "grad_f_x"],
        )

    def _constraints_and_jacobian(self, kernels, states, controls, algebraic):
        """The constraints ``g`` and their Jacobian ``dg/dw``, from the kernels' Jacobians.

        With stage ``s_k = [x_k, u_k, z_k]`` (`layout.Layout`), the rows of stage ``k`` are the
        defect ``x_{k+1} - F(x_k, u_k)`` and the node's path constraints ``c(x_k, z_k)`` (or,
        at ``k = 0``, the start's end constraints ``e_0(x_0)``), so

            d(stage k)/d s_k     = [-dF/dx  -dF/du  0;  dc/dx  0  dc/dz]
            d(stage k)/d x_{k+1} = [I; 0]

        and the goal's end constraints give ``de_N/dx (x_N)``: one block per interval,
        evaluated through ``map``, each with its value.
        """
        layout, params = self.stage_layout, self._symbols[-1]
        nx, nu, nz, n = self.nx, self.nu, layout.nz, self.options.nodes
        n_path, n_start = layout.path_size, layout.start_size
        h, _, theta, p_start, p_goal = self._parameters(kernels, params)
        x_next, step = kernels.step_jacobian.map(n, "thread", 2)(states[:, :n], controls, h, theta)
        path_inputs = self._path_inputs(states, algebraic, theta, controls)
        path, path_jacobian = kernels.path_jacobian.map(n - 1)(*path_inputs)
        with_control = kernels.path_control  # dc/d(x, u) instead of dc/dx
        ends = self._ends(kernels, states, theta, p_start, p_goal, jacobian=True)
        g = stage_order(states[:, 1:] - x_next, path, [value for value, _ in ends])
        steps = ca.horzsplit(step, nx + nu)
        paths = ca.horzsplit(path_jacobian, nx + (nu if with_control else nz))
        blocks = [ca.vertcat(-steps[0], ca.horzcat(ends[0][1], ca.MX(n_start, nu)))]
        for k in range(1, n):
            if nz:
                defect = ca.horzcat(-steps[k], ca.MX(nx, nz))
                p_x, p_z = paths[k - 1][:, :nx], paths[k - 1][:, nx:]
                blocks.append(ca.vertcat(defect, ca.horzcat(p_x, ca.MX(n_path, nu), p_z)))
            elif with_control:
                blocks.append(ca.vertcat(-steps[k], paths[k - 1]))
            else:
                blocks.append(ca.vertcat(-steps[k], ca.horzcat(paths[k - 1], ca.MX(n_path, nu))))
        blocks.append(ends[1][1])
        # the identities of x_{k+1} in the defects of stage k
        rows, cols = [], []
        for k in range(n):
            first_row, first_col = layout.stage_row(k), layout.state_offset(k + 1)
            rows += range(first_row, first_row + nx)
            cols += range(first_col, first_col + nx)
        shape = (g.numel(), layout.size)
        identities = ca.DM.triplet(rows, cols, ca.DM.ones(len(rows)), *shape)
        return g, ca.diagcat(*blocks) + identities

    def _gauss_newton(self, kernels, nlp, states, controls, algebraic) -> ca.Function:
        """IPOPT's ``hess_lag`` as ``lam_f (J_r^T J_r + D)`` (upper triangle): block diagonal,
        one ``(nx + nu)``-square block ``J_r^T J_r`` per interval (the residual of interval
        ``k`` depends on ``s_k`` only), zero for ``z_k`` and ``x_N``; ``D`` the model's
        regularisation diagonal, if any. The constraints' curvature is dropped."""
        n, nz = self.options.nodes, self.stage_layout.nz
        params = nlp["p"]
        h, weights, theta, _, _ = self._parameters(kernels, params)
        blocks = kernels.cost_gauss_newton.map(n)(states[:, :n], controls, h, weights, theta)
        lam_f = ca.MX.sym("lam_f")
        lam_g = ca.MX.sym("lam_g", nlp["g"].shape[0])
        per_stage = ca.horzsplit(blocks, self.nx + self.nu)
        if nz:
            per_stage = [per_stage[0]] + [ca.diagcat(b, ca.MX(nz, nz)) for b in per_stage[1:]]
        hessian = ca.diagcat(*per_stage, ca.MX(self.nx, self.nx))
        regularization = getattr(self.model, "hessian_regularization", None)
        if regularization is not None:
            hessian = hessian + ca.diag(self.stage_layout.diagonal(*regularization))
        return ca.Function(
            "nlp_hess_l",
            [nlp["x"], params, lam_f, lam_g],
            [lam_f * hessian],
            ["x", "p", "lam_f", "lam_g"],
            ["hess_gamma_x_x"],
        )

    def _solver_options(self) -> dict[str, Any]:
        o, nx, nu = self.options, self.nx, self.nu
        if o.solver == "ipopt":
            return ipopt_options(o)
        n_path, n_start, n_goal = (
            self.stage_layout.path_size,
            self.stage_layout.start_size,
            self.stage_layout.goal_size,
        )
        return {
            "print_time": False,
            "fatrop.print_level": o.print_level,
            "fatrop.tol": o.tolerance,
            "fatrop.max_iter": o.max_iterations,
            "structure_detection": "manual",
            "N": o.nodes,
            "nx": [nx] * (o.nodes + 1),
            "nu": [nu] * o.nodes + [0],
            "ng": [n_start] + [n_path] * (o.nodes - 1) + [n_goal],
            "equality": self.equality,
        }

    @property
    def compiled(self) -> bool:
        """Whether the solver evaluates compiled kernels (a library of the disk cache)."""
        return self.used_kernels.compiled

    def _use_background_library(self) -> None:
        """Switch to the library a background compile has finished, if it has."""
        if self.background is not None:
            loaded = self.background.load()
            if loaded is not None:
                self._assemble(loaded_kernels(self.model, loaded))
                self.background = None

    def flatten(self, by_node: np.ndarray) -> np.ndarray:
        """Values by node to the NLP vector ``w`` (`layout.Layout.flatten`)."""
        return self.stage_layout.flatten(by_node)

    def unflatten(self, vector: np.ndarray) -> np.ndarray:
        return self.stage_layout.unflatten(vector)

    def constraint_bounds(self, start, path, goal) -> tuple[np.ndarray, np.ndarray]:
        """``lbg, ubg`` in stage order from ``(lower, upper)`` of the start's end constraints,
        of every inner node's path constraints and of the goal's end constraints."""
        return self.stage_layout.constraint_bounds(start, path, goal)

    def run(self, guess, params, lower, upper, lbg, ubg, multipliers=None) -> RawResult:
        """Solve from ``guess`` with variable bounds ``lower``, ``upper`` (all by node,
        ``(nx + nu, N + 1)``), the parameters ``[h, weights, theta]`` and the constraint bounds;
        Ctrl-C is passed on as `KeyboardInterrupt`. Holds `solver.SOLVER_LOCK` throughout:
        the solver is shared by every thread that solves this problem, and a finished
        background library replaces it.

        ``multipliers``: ``(lam_x, lam_g)`` of a previous solve of this NLP to start IPOPT from
        as well (`warm_solver`; IPOPT only: `takes_multipliers`)."""
        warm = {}
        if multipliers is not None:
            if not self.takes_multipliers:
                raise ValueError(f"{self.options.solver} takes no initial multipliers")
            warm = {"lam_x0": multipliers[0], "lam_g0": multipliers[1]}
        with SOLVER_LOCK:
            self._use_background_library()
            result, stats, solve_time = run_solver(
                self.warm_solver() if warm else self.solver,
                x0=self.flatten(guess),
                p=params,
                lbx=self.flatten(lower),
                ubx=self.flatten(upper),
                lbg=lbg,
                ubg=ubg,
                **warm,
            )
            if self.background is not None and not self.background.start():
                self.background = None  # no compile runs (none can be started): none to wait for
        return RawResult(
            w=self.unflatten(np.array(result["x"]).ravel()),
            objective=float(result["f"]),
            success=bool(stats.get("success", False)),
            return_status=str(stats.get("return_status", "unknown")),
            iterations=int(stats.get("iter_count", -1)),
            solve_time=solve_time,
            constraint_multipliers=np.array(result["lam_g"]).ravel(),
            compiled=self.compiled,
            variable_multipliers=np.array(result["lam_x"]).ravel(),
            warm_started=bool(warm),
        )
