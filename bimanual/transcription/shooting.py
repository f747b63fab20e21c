"""Multiple shooting: the NLP of ``N`` intervals assembled from one interval's kernels.

The transcription knows nothing of the model: it takes an interval model
(`kernels.IntervalModel`: its units and the `Kernels` made of them), and from the kernels (their
input and output sizes give the state size ``nx``, the control size ``nu``, the number of path
and end constraints and of parameters) and lays out

    w = [x_0, u_0, x_1, u_1, ..., x_{N-1}, u_{N-1}, x_N]          (stage by stage)
    p = [h, weights, theta]
    min  sum_k 1/2 |r(x_k, u_k)|^2
    g = [x_1 - F(x_0, u_0), e(x_0),  x_{k+1} - F(x_k, u_k), c(x_k) (k = 1..N-1),  e(x_N)]

with ``Function.map`` over the intervals in an MX graph. Every derivative the solver needs is
assembled from the kernels' values and Jacobians, never by CasADi's AD through the graph:
``grad_f = J_r^T r`` (stacked per stage), ``jac_g`` block-sparse from ``dF/d(x, u)``, ``dc/dx``,
``de/dx`` and the identities of ``x_{k+1}``, and the Gauss-Newton ``hess_lag = lam_f diag(J_r^T
J_r)``. So the kernels can be compiled C code (`kernels.compiled_kernels`: one library for every
``N``), which has no derivatives.

What the kernels cannot serve falls back to the uncompiled SX kernels (the NLP's graph, which
CasADi differentiates), with a line in the log: the exact Hessian (second derivatives of the
graph) and fatrop (which takes no given derivatives and uses the exact Hessian).
Limited-memory IPOPT needs only ``grad_f`` and ``jac_g`` and runs compiled.
"""

from __future__ import annotations

import logging
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ..nlp_cache import BackgroundLibrary
from .kernels import IntervalModel, Kernels, compiled_kernels, loaded_kernels
from .solver import ipopt_options, run_solver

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
    """

    def __init__(
        self, model: IntervalModel, options: Any, key: str, equality: list[bool] | None = None
    ):
        self.model, self.kernels = model, model.kernels_from(model.units())
        self.options, self.key, self.equality = options, key, equality
        kernels = self.kernels
        self.nx, self.nu = kernels.nx, kernels.nu
        n_weights, n_theta = kernels.parameter_sizes
        n = options.nodes
        stages = ca.MX.sym("stages", self.nx + self.nu, n)
        x_last = ca.MX.sym("x_last", self.nx)
        params = ca.MX.sym("params", 1 + n_weights + n_theta)  # h, weights, theta
        self._symbols = (stages, x_last, params)
        self.background: BackgroundLibrary | None = None  # a library compiled for later solves
        used = kernels
        if options.compile and self._compilable():
            loaded, self.background = compiled_kernels(model, key, wait=options.compile is True)
            used = loaded or kernels
        elif options.compile:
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

    def _assemble(self, kernels: Kernels) -> None:
        """The NLP and its solver from ``kernels`` (SX functions or their compiled code)."""
        self.used_kernels = kernels
        stages, x_last, params = self._symbols
        nx, n = self.nx, self.options.nodes
        states = ca.horzcat(stages[:nx, :], x_last)
        controls = stages[nx:, :]
        n_weights = kernels.parameter_sizes[0]
        h, weights, theta = params[0], params[1 : 1 + n_weights], params[1 + n_weights :]
        x_next = kernels.step.map(n)(states[:, :n], controls, h, theta)
        residuals = kernels.cost_residual.map(n)(states[:, :n], controls, h, weights, theta)
        path = kernels.path.map(n - 1)(states[:, 1:n], theta)
        ends = [kernels.end(states[:, k], theta) for k in (0, n)]
        variables = ca.vertcat(ca.vec(stages), x_last)
        nlp = {
            "x": variables,
            "p": params,
            "f": 0.5 * ca.sumsqr(ca.vec(residuals)),
            "g": stage_order(states[:, 1:] - x_next, path, ends),
        }
        g, jacobian = self._constraints_and_jacobian(kernels, states, controls, h, theta)
        self.constraint_jacobian = ca.Function(
            "nlp_jac_g", [variables, params], [g, jacobian], ["x", "p"], ["g", "jac_g_x"]
        )
        options = self._solver_options()
        if self.options.solver == "ipopt":
            cost = kernels.cost_gradient.map(n)(states[:, :n], controls, h, weights, theta)
            # dense: IPOPT reads the gradient as a dense vector (a structural zero, such as
            # the states' entries of a control-only cost, would shift the entries after it)
            gradient = ca.densify(ca.vertcat(ca.vec(cost[1]), ca.MX(nx, 1)))
            options.update(WITHOUT_NLP_GRAD)
            options["grad_f"] = ca.Function(
                "nlp_grad_f",
                [variables, params],
                [0.5 * ca.sumsqr(ca.vec(cost[0])), gradient],
                ["x", "p"],
                ["f", "grad_f_x"],
            )
            options["jac_g"] = self.constraint_jacobian
            if self.options.hessian == "gauss-newton":
                options["hess_lag"] = self._gauss_newton(kernels, nlp, states, controls, h, theta)
        self.solver = ca.nlpsol("ocp", self.options.solver, nlp, options)

    def _constraints_and_jacobian(self, kernels, states, controls, h, theta):
        """The constraints ``g`` and their Jacobian ``dg/dw``, from the kernels' Jacobians.

        With stage ``s_k = [x_k, u_k]`` and ``w = [s_0, ..., s_{N-1}, x_N]``, the rows of stage
        ``k`` are the defect ``x_{k+1} - F(x_k, u_k)`` and the node's path (or, at ``k = 0``,
        end) constraints ``c(x_k)``, so

            d(stage k)/d s_k     = [-dF/d(x, u) (x_k, u_k);  dc/dx (x_k)  0]
            d(stage k)/d x_{k+1} = [I; 0]

        and the goal's end constraints give ``de/dx (x_N)``: one ``nx x (nx + nu)`` block per
        interval, evaluated through ``map``, each with its value.
        """
        nx, nu, n = self.nx, self.nu, self.options.nodes
        n_path, n_end = kernels.path_size, kernels.end_size
        x_next, step = kernels.step_jacobian.map(n, "thread", 2)(states[:, :n], controls, h, theta)
        path, path_jacobian = kernels.path_jacobian.map(n - 1)(states[:, 1:n], theta)
        ends = [kernels.end_jacobian(states[:, k], theta) for k in (0, n)]
        g = stage_order(states[:, 1:] - x_next, path, [value for value, _ in ends])
        steps = ca.horzsplit(step, nx + nu)
        paths = ca.horzsplit(path_jacobian, nx)
        blocks = [ca.vertcat(-steps[0], ca.horzcat(ends[0][1], ca.MX(n_end, nu)))]
        blocks += [
            ca.vertcat(-steps[k], ca.horzcat(paths[k - 1], ca.MX(n_path, nu))) for k in range(1, n)
        ]
        blocks.append(ends[1][1])
        # the identities of x_{k+1} in the defects of stage k
        rows, cols = [], []
        for k in range(n):
            first_row = 0 if k == 0 else nx + n_end + (k - 1) * (nx + n_path)
            rows += range(first_row, first_row + nx)
            cols += range((nx + nu) * (k + 1), (nx + nu) * (k + 1) + nx)
        shape = (g.numel(), (nx + nu) * n + nx)
        identities = ca.DM.triplet(rows, cols, ca.DM.ones(len(rows)), *shape)
        return g, ca.diagcat(*blocks) + identities

    def _gauss_newton(self, kernels, nlp, states, controls, h, theta) -> ca.Function:
        """IPOPT's ``hess_lag`` as ``lam_f J_r^T J_r`` (upper triangle): block diagonal, one
        ``(nx + nu)``-square block ``J_r^T J_r`` per interval (the residual of interval ``k``
        depends on ``s_k`` only), zero for ``x_N``. The constraints' curvature is dropped."""
        n, n_weights = self.options.nodes, kernels.parameter_sizes[0]
        params = nlp["p"]
        weights = params[1 : 1 + n_weights]
        blocks = kernels.cost_gauss_newton.map(n)(states[:, :n], controls, h, weights, theta)
        lam_f = ca.MX.sym("lam_f")
        lam_g = ca.MX.sym("lam_g", nlp["g"].shape[0])
        hessian = ca.diagcat(*ca.horzsplit(blocks, self.nx + self.nu), ca.MX(self.nx, self.nx))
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
        n_path, n_end = self.kernels.path_size, self.kernels.end_size
        return {
            "print_time": False,
            "fatrop.print_level": o.print_level,
            "fatrop.tol": o.tolerance,
            "fatrop.max_iter": o.max_iterations,
            "structure_detection": "manual",
            "N": o.nodes,
            "nx": [nx] * (o.nodes + 1),
            "nu": [nu] * o.nodes + [0],
            "ng": [n_end] + [n_path] * (o.nodes - 1) + [n_end],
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
        """``(nx + nu, N + 1)`` by node to the NLP vector ``[x_0, u_0, ..., x_N]``."""
        n = self.options.nodes
        return np.r_[by_node[:, :n].ravel(order="F"), by_node[: self.nx, n]]

    def unflatten(self, vector: np.ndarray) -> np.ndarray:
        n, size = self.options.nodes, self.nx + self.nu
        by_node = np.zeros((size, n + 1))
        by_node[:, :n] = vector[: size * n].reshape((size, n), order="F")
        by_node[: self.nx, n] = vector[size * n :]
        return by_node

    def constraint_bounds(self, start, path, goal) -> tuple[np.ndarray, np.ndarray]:
        """``lbg, ubg`` in stage order from ``(lower, upper)`` of the start's end constraints,
        of every inner node's path constraints and of the goal's end constraints."""
        zeros = np.zeros(self.nx)
        lower = np.r_[zeros, start[0], np.tile(np.r_[zeros, path[0]], self.options.nodes - 1)]
        upper = np.r_[zeros, start[1], np.tile(np.r_[zeros, path[1]], self.options.nodes - 1)]
        return np.r_[lower, goal[0]], np.r_[upper, goal[1]]

    def run(self, guess, params, lower, upper, lbg, ubg) -> RawResult:
        """Solve from ``guess`` with variable bounds ``lower``, ``upper`` (all by node,
        ``(nx + nu, N + 1)``), the parameters ``[h, weights, theta]`` and the constraint bounds;
        Ctrl-C is passed on as `KeyboardInterrupt`."""
        self._use_background_library()
        result, stats, solve_time = run_solver(
            self.solver,
            x0=self.flatten(guess),
            p=params,
            lbx=self.flatten(lower),
            ubx=self.flatten(upper),
            lbg=lbg,
            ubg=ubg,
        )
        if self.background is not None and not self.background.start():
            self.background = None  # no compile runs (none can be started): nothing to wait for
        return RawResult(
            w=self.unflatten(np.array(result["x"]).ravel()),
            objective=float(result["f"]),
            success=bool(stats.get("success", False)),
            return_status=str(stats.get("return_status", "unknown")),
            iterations=int(stats.get("iter_count", -1)),
            solve_time=solve_time,
            constraint_multipliers=np.array(result["lam_g"]).ravel(),
            compiled=self.compiled,
        )


def cached_problem(
    cache: OrderedDict, key: tuple, build: Callable[[], Any], limit: int
) -> tuple[Any, bool]:
    """``cache[key]``, built by ``build()`` when missing (the ``limit`` most recently used are
    kept); returns it and whether it was there already (a warm build)."""
    if key in cache:
        cache.move_to_end(key)
        return cache[key], True
    problem = cache[key] = build()
    while len(cache) > limit:
        cache.popitem(last=False)
    return problem, False


def gauss_newton_hessian(nlp: dict, residuals: ca.MX, diagonal: ca.DM | None = None) -> ca.Function:
    """IPOPT's ``hess_lag`` as ``lam_f (J_r^T J_r + diag(diagonal))`` by CasADi's AD of the
    residuals ``r(w)`` of the cost ``1/2 |r(w)|^2`` in an NLP's graph (``diagonal``: an optional
    regularisation of the steps). The curvature of the constraints is dropped, so the Hessian is
    positive semi-definite and cheap. (`MultipleShooting` assembles it from its kernels.)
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
