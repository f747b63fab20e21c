"""Iterations of the 3-D solve (1-3) with each Hessian: Gauss-Newton (the default), the exact
one, limited-memory (L-BFGS), and Gauss-Newton with a quasi-Newton correction of the
constraints' curvature (a prototype here, not in the package).

The correction (``sr1``, ``bfgs``) keeps one dense block ``B_k`` per stage on ``s_k = (x_k,
u_k)`` (and on ``x_N``): the constraints are nonlinear in a stage's states and controls only (the
corner forces enter linearly), so the curvature of ``lam^T g`` is block diagonal in them. IPOPT
is given ``lam_f H_GN + sum_k B_k``; at each new iterate ``B_k`` is updated with the stage's step
``s`` and ``y = (J(w) - J(w_prev))^T lam`` (the change of the constraints' part of the
Lagrangian's gradient at the current multipliers): SR1 ``B += r r^T / (s^T r)``, ``r = y - B s``
(skipped when ``|s^T r| < 1e-8 |s| |r|``), or Powell's damped BFGS. The first iterate has
``B_k = 0``: Gauss-Newton's Hessian. The correction evaluates the constraint Jacobian once more
per iteration, in Python: its iterations are the figure, not its time.

    python benchmarks/hessians.py [--robot human] [--nodes 50]
                                  [--hessians gauss-newton exact limited-memory sr1 bfgs]

The exact Hessian (CasADi's AD through the explicit ODE, uncompiled) takes minutes: about 8 on
the human pair, 11 on Baxter.
"""

from __future__ import annotations

import argparse
import os
import time

import casadi as ca
import numpy as np
import scipy.sparse as sparse
from sqp import recorded_nlp

import bimanual as bm
import bimanual.spatial.ocp as spatial_ocp
from bimanual.spatial import SpatialOptions, SpatialSystem
from bimanual.transcription.shooting import WITHOUT_NLP_GRAD
from bimanual.transcription.solver import ipopt_options

BUILT_IN = ("gauss-newton", "exact", "limited-memory")
CORRECTIONS = ("sr1", "bfgs")


def secant_update(block: np.ndarray, s: np.ndarray, y: np.ndarray, kind: str) -> None:
    """``block`` updated in place by SR1 or Powell's damped BFGS on the step ``s`` and the
    gradient change ``y`` (nothing when the step is zero or the update is ill-defined)."""
    if np.linalg.norm(s) < 1e-14:
        return
    if kind == "sr1":
        r = y - block @ s
        if abs(s @ r) > 1e-8 * np.linalg.norm(s) * np.linalg.norm(r):
            block += np.outer(r, r) / (s @ r)
        return
    bs = block @ s
    sbs, sy = s @ bs, s @ y
    if sbs <= 1e-16:  # the block is still zero on s: the plain secant rank one
        if sy > 1e-12 * np.linalg.norm(s) * np.linalg.norm(y):
            block += np.outer(y, y) / sy
        return
    theta = 1.0 if sy >= 0.2 * sbs else 0.8 * sbs / (sbs - sy)
    damped = theta * y + (1 - theta) * bs
    block += np.outer(damped, damped) / (s @ damped) - np.outer(bs, bs) / sbs


class CorrectedHessian(ca.Callback):
    """IPOPT's ``hess_lag``: the recorded NLP's Gauss-Newton Hessian plus the stage blocks
    (see the module), upper triangle."""

    def __init__(self, record: dict, layout, kind: str):
        ca.Callback.__init__(self)
        solver = record["solver"]
        self.jac_g, self.gauss_newton = (
            solver.get_function("nlp_jac_g"),
            solver.get_function("nlp_hess_l"),
        )
        self.p, self.kind = record["p"], kind
        self.n, self.m = record["lbx"].size, record["lbg"].size
        nodes = layout.nodes
        self.blocks = [(layout.state_offset(k), layout.nx + layout.nu) for k in range(nodes)]
        self.blocks.append((layout.state_offset(nodes), layout.nx))
        self.values = [np.zeros((size, size)) for _, size in self.blocks]
        rows, cols = [], []
        for offset, size in self.blocks:
            i, j = np.triu_indices(size)
            rows.append(offset + i)
            cols.append(offset + j)
        dense = ca.Sparsity.triplet(
            self.n, self.n, np.concatenate(rows).tolist(), np.concatenate(cols).tolist()
        )
        gauss_newton = self.gauss_newton(np.zeros(self.n), self.p, 1.0, np.zeros(self.m))
        self.sparsity = dense + ca.triu(ca.DM(gauss_newton.sparsity(), 1.0)).sparsity()
        self.previous: tuple[np.ndarray, sparse.csc_matrix] | None = None
        self.construct("corrected_hessian", {})

    def get_n_in(self):
        return 4

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ("x", "p", "lam_f", "lam_g")[i]

    def get_name_out(self, i):
        return "hess_gamma_x_x"

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense((self.n, self.p.size, 1, self.m)[i], 1)

    def get_sparsity_out(self, i):
        return self.sparsity

    def eval(self, arguments):
        w, lam_f, lam = (np.asarray(arguments[i]).ravel() for i in (0, 2, 3))
        jacobian = self.jac_g(w, self.p)[1]
        pattern = jacobian.sparsity()
        current = sparse.csc_matrix(
            (np.asarray(jacobian.nonzeros()), pattern.row(), pattern.colind()), shape=jacobian.shape
        )
        if self.previous is not None and not np.array_equal(self.previous[0], w):
            step, change = w - self.previous[0], (current - self.previous[1]).T @ lam
            for (offset, size), block in zip(self.blocks, self.values, strict=True):
                where = slice(offset, offset + size)
                secant_update(block, step[where], change[where], self.kind)
        self.previous = (w.copy(), current)
        correction = sparse.lil_matrix((self.n, self.n))
        for (offset, size), block in zip(self.blocks, self.values, strict=True):
            correction[offset : offset + size, offset : offset + size] = block
        upper = sparse.triu(correction.tocsc()).tocsc()
        total = ca.triu(ca.DM(self.gauss_newton(w, self.p, float(lam_f[0]), lam))) + ca.DM(
            ca.Sparsity(self.n, self.n, upper.indptr.tolist(), upper.indices.tolist()), upper.data
        )
        return [ca.project(total, self.sparsity)]


def corrected_solve(system, task, options, kind: str) -> dict:
    """The recorded default NLP solved by IPOPT with `CorrectedHessian`."""
    with recorded_nlp() as record:
        spatial_ocp.solve(system, task, options=options)
    problem, _ = spatial_ocp.spatial_problem(system, options.with_substeps(task.duration))
    solver = record["solver"]
    x, p = ca.MX.sym("x", record["lbx"].size), ca.MX.sym("p", record["p"].size)
    nlp = {
        "x": x,
        "p": p,
        "f": solver.get_function("nlp_f")(x, p),
        "g": solver.get_function("nlp_g")(x, p),
    }
    hessian = CorrectedHessian(record, problem.stage_layout, kind)
    settings = {
        **ipopt_options(options),
        **WITHOUT_NLP_GRAD,
        "grad_f": solver.get_function("nlp_grad_f"),
        "jac_g": solver.get_function("nlp_jac_g"),
        "hess_lag": hessian,
    }
    corrected = ca.nlpsol("corrected", "ipopt", nlp, settings)
    started = time.perf_counter()
    result = corrected(**{k: record[k] for k in ("x0", "p", "lbx", "ubx", "lbg", "ubg")})
    stats = corrected.stats()
    return {
        "status": stats["return_status"],
        "iterations": stats["iter_count"],
        "objective": float(result["f"]),
        "solve": time.perf_counter() - started,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="human")
    parser.add_argument("--nodes", type=int, default=50)
    parser.add_argument("--hessians", nargs="+", default=["gauss-newton", "sr1"],
                        choices=BUILT_IN + CORRECTIONS)  # fmt: skip
    args = parser.parse_args()
    system, task = SpatialSystem.from_robot(args.robot), bm.Task.between_targets(1, 3)
    print(f"{args.robot}, N = {args.nodes}; load average {os.getloadavg()[0]:.2f} (1 min)")
    for name in args.hessians:
        if name in BUILT_IN:
            options = SpatialOptions(nodes=args.nodes, hessian=name)
            solution = spatial_ocp.solve(system, task, options=options)
            row = {
                "status": solution.message,
                "iterations": solution.iterations,
                "objective": solution.objective,
                "solve": solution.solve_time,
            }
        else:
            row = corrected_solve(system, task, SpatialOptions(nodes=args.nodes), name)
        print(
            f"{name}: {row['status']}, {row['iterations']} iterations, objective "
            f"{row['objective']!r}, solver call {row['solve']:.2f} s"
        )


if __name__ == "__main__":
    main()
