"""A Gauss-Newton SQP with HPIPM's QPs beside IPOPT (issue 25: "SQP with the Gauss-Newton
Hessian and HPIPM ... for the QPs").

Records the NLP of one solve (the solver's own compiled functions, its bounds, parameters and
initial guess), then takes full SQP steps from the same guess, each the QP

    min  1/2 d^T H d + grad_f(w)^T d
    s.t. lbg <= g(w) + J(w) d <= ubg,   lbx <= w + d <= ubx,        w <- w + d

with ``H`` the constant Gauss-Newton Hessian the solver uses, solved by CasADi's ``hpipm``
conic plugin on the NLP's stages (`bimanual.transcription.layout.Layout`: ``x_k``, then
``u_k`` and the algebraic ``z_k`` as HPIPM's controls; defect ``k`` then node ``k``'s
constraints), until ``|d|_inf < 1e-9``. No line search: on the default planar solve the full
steps converge (linearly). Prints, per HPIPM mode and tolerance: SQP iterations (and whether
the steps converged within 30), the QPs' and the derivatives' time, the whole loop's, the
objective against IPOPT's, and the QPs' HPIPM statuses, iterations and times (the first apart:
it starts from the guess).

With ``--robot NAME`` (3-D, N = 50) it times HPIPM on the first QP only: a 3-D QP alone takes
longer than IPOPT's whole iteration there.

    python benchmarks/sqp.py [--repeats 3] [--robot human]
"""

from __future__ import annotations

import argparse
import os
import time
from contextlib import contextmanager

import casadi as ca
import numpy as np

import bimanual as bm
import bimanual.spatial.ocp as spatial_ocp
from bimanual.transcription import shooting

MODES = (("speed", 1e-6), ("balance", 1e-8), ("robust", 1e-6), ("robust", 1e-8))


@contextmanager
def recorded_nlp():
    """Yields a dict that the next solve fills: ``solver``, ``layout`` and the solver's
    arguments ``x0, p, lbx, ubx, lbg, ubg``."""
    record: dict = {}
    planar_run, spatial_run = shooting.MultipleShooting.run, spatial_ocp.run_solver

    def run(problem, guess, params, lower, upper, lbg, ubg, multipliers=None):
        record.update(
            solver=problem.solver,
            layout=problem.stage_layout,
            x0=problem.flatten(guess),
            p=params,
            lbx=problem.flatten(lower),
            ubx=problem.flatten(upper),
            lbg=lbg,
            ubg=ubg,
        )
        return planar_run(problem, guess, params, lower, upper, lbg, ubg, multipliers)

    def run_solver(solver, **arguments):
        record.update(solver=solver, **arguments)
        return spatial_run(solver, **arguments)

    shooting.MultipleShooting.run, spatial_ocp.run_solver = run, run_solver
    try:
        yield record
    finally:
        shooting.MultipleShooting.run, spatial_ocp.run_solver = planar_run, spatial_run
    if "solver" not in record:
        raise RuntimeError("recorded_nlp: no NLP solver was called inside the with block")
    for name in ("x0", "p", "lbx", "ubx", "lbg", "ubg"):
        record[name] = np.asarray(record[name], dtype=float).ravel()


def qp_solver(record: dict, mode: str, tolerance: float) -> tuple[ca.Function, ca.DM]:
    """HPIPM on the NLP's stages, and the Gauss-Newton Hessian (constant)."""
    layout, solver = record["layout"], record["solver"]
    n, m = record["lbx"].size, record["lbg"].size
    if layout.size != n:
        raise RuntimeError(f"the layout has {layout.size} variables, the recorded NLP {n}")
    hessian = ca.DM(solver.get_function("nlp_hess_l")(np.zeros(n), record["p"], 1.0, np.zeros(m)))
    jacobian = solver.get_function("nlp_jac_g")(record["x0"], record["p"])[1]
    nodes = layout.nodes
    options = {
        "N": nodes,
        "nx": [layout.nx] * (nodes + 1),
        "nu": [layout.nu] + [layout.nu + layout.nz] * (nodes - 1) + [0],
        "ng": [layout.start_size] + [layout.path_size] * (nodes - 1) + [layout.goal_size],
        "error_on_fail": False,
        "hpipm": {"mode": mode, "iter_max": 200}
        | {f"res_{r}_max": tolerance for r in ("g", "b", "d", "m")},
    }
    sparsity = {"h": hessian.sparsity(), "a": jacobian.sparsity()}
    return ca.conic("sqp_qp", "hpipm", sparsity, options), hessian


def sqp(record: dict, mode: str, tolerance: float, max_iterations: int = 30) -> dict:
    """Full Gauss-Newton SQP steps from the recorded guess (see the module); ``qps`` holds
    each QP's ``(HPIPM return status, iterations, time [s])`` (status 0: solved)."""
    solver, p = record["solver"], record["p"]
    jac_g, grad_f = solver.get_function("nlp_jac_g"), solver.get_function("nlp_grad_f")
    qp, hessian = qp_solver(record, mode, tolerance)
    lbx, ubx, lbg, ubg = record["lbx"], record["ubx"], record["lbg"], record["ubg"]
    w = np.clip(record["x0"], lbx, ubx)
    derivative_time, qps, converged = 0.0, [], False
    started = time.perf_counter()
    while len(qps) < max_iterations and not converged:
        tic = time.perf_counter()
        g, jacobian = jac_g(w, p)
        g, gradient = np.asarray(g).ravel(), grad_f(w, p)[1]
        derivative_time += time.perf_counter() - tic
        tic = time.perf_counter()
        step = qp(h=hessian, g=gradient, a=jacobian, lba=lbg - g, uba=ubg - g, lbx=lbx - w,
                  ubx=ubx - w)["x"]  # fmt: skip
        stats = qp.stats()
        qps.append((stats["return_status"], stats["iter_count"], time.perf_counter() - tic))
        step = np.asarray(step).ravel()
        w = w + step
        converged = np.abs(step).max() < 1e-9
    return {
        "objective": float(solver.get_function("nlp_f")(w, p)),
        "converged": converged,
        "qps": qps,
        "derivative_time": derivative_time,
        "time": time.perf_counter() - started,
    }


def qp_summary(qps: list[tuple[int, int, float]]) -> str:
    """The first QP apart (it starts from the guess), then the others' statuses and costs."""
    status, iterations, elapsed = qps[0]
    text = f"first QP status {status}, {iterations} HPIPM iterations, {1e3 * elapsed:.1f} ms"
    rest = qps[1:]
    if rest:
        solved = sum(1 for q in rest if q[0] == 0)
        text += (
            f"; the other {len(rest)}: {solved} solved (status 0), "
            f"{min(q[1] for q in rest)}-{max(q[1] for q in rest)} iterations, "
            f"{1e3 * min(q[2] for q in rest):.1f}-{1e3 * max(q[2] for q in rest):.1f} ms each"
        )
    return text


def planar(repeats: int) -> None:
    system, task = bm.BimanualSystem.default(), bm.Task.between_targets(1, 3)
    bm.solve(system, task, compile=True)  # the library, built or loaded
    ipopt = [bm.solve(system, task, compile=True) for _ in range(repeats)]
    with recorded_nlp() as record:
        bm.solve(system, task, compile=True)
    reference, best = ipopt[0].objective, min(s.solve_time for s in ipopt)
    print(f"load average {os.getloadavg()[0]:.2f} (1 min); minima of {repeats}")
    print(
        f"IPOPT: solver call {best:.4f} s, {ipopt[0].iterations} iterations "
        f"({1e3 * best / ipopt[0].iterations:.1f} ms each), objective {reference!r}"
    )
    for mode, tolerance in MODES:
        run = min((sqp(record, mode, tolerance) for _ in range(repeats)), key=lambda r: r["time"])
        qp_time = sum(q[2] for q in run["qps"])
        ending = "converged" if run["converged"] else "NOT converged"
        print(
            f"SQP + HPIPM {mode} {tolerance:g}: {run['time']:.4f} s (QPs {qp_time:.4f} s, "
            f"Jacobians and gradients {run['derivative_time']:.4f} s), {len(run['qps'])} "
            f"iterations, {ending}, objective {run['objective']!r} "
            f"({(run['objective'] - reference) / reference:+.2e} relative)\n    "
            + qp_summary(run["qps"])
        )


def spatial(robot: str) -> None:
    from bimanual.spatial import SpatialOptions, SpatialSystem

    system, task = SpatialSystem.from_robot(robot), bm.Task.between_targets(1, 3)
    with recorded_nlp() as record:
        solution = spatial_ocp.solve(system, task, options=SpatialOptions(nodes=50))
    problem, _ = spatial_ocp.spatial_problem(
        system, SpatialOptions(nodes=50).with_substeps(task.duration)
    )
    record["layout"] = problem.stage_layout
    iteration = solution.solve_time / solution.iterations
    print(f"load average {os.getloadavg()[0]:.2f} (1 min)")
    print(f"IPOPT: {solution.solve_time:.3f} s, {solution.iterations} iterations "
          f"({1e3 * iteration:.1f} ms each, its Jacobian included)")  # fmt: skip
    for mode, tolerance in MODES[2:]:
        status, iterations, elapsed = sqp(record, mode, tolerance, max_iterations=1)["qps"][0]
        print(
            f"HPIPM {mode} {tolerance:g}, the first QP: {elapsed:.3f} s, "
            f"{iterations} iterations (return status {status})"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--robot", help="a 3-D pair (human, panda, baxter): the first QP only")
    args = parser.parse_args()
    if args.repeats < 1:
        parser.error("--repeats must be at least 1")
    if args.robot:
        spatial(args.robot)
    else:
        planar(args.repeats)


if __name__ == "__main__":
    main()
