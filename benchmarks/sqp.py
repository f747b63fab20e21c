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
steps converge (linearly). Prints, per HPIPM mode and tolerance: SQP iterations, HPIPM
iterations, the QPs' and the Jacobians' time, the whole loop's, and the objective against
IPOPT's.

With ``--robot NAME`` (3-D, N = 50) it times HPIPM on the first QP only: a 3-D QP alone takes
longer than IPOPT's whole iteration there.

    python benchmarks/sqp.py [--repeats 3] [--robot human]
"""

from __future__ import annotations

import argparse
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
    for name in ("x0", "p", "lbx", "ubx", "lbg", "ubg"):
        record[name] = np.asarray(record[name], dtype=float).ravel()


def qp_solver(record: dict, mode: str, tolerance: float) -> tuple[ca.Function, ca.DM]:
    """HPIPM on the NLP's stages, and the Gauss-Newton Hessian (constant)."""
    layout, solver = record["layout"], record["solver"]
    n, m = record["lbx"].size, record["lbg"].size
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
    """Full Gauss-Newton SQP steps from the recorded guess (see the module)."""
    solver, p = record["solver"], record["p"]
    jac_g, grad_f = solver.get_function("nlp_jac_g"), solver.get_function("nlp_grad_f")
    qp, hessian = qp_solver(record, mode, tolerance)
    lbx, ubx, lbg, ubg = record["lbx"], record["ubx"], record["lbg"], record["ubg"]
    w = np.clip(record["x0"], lbx, ubx)
    qp_time = jacobian_time = 0.0
    qp_iterations = 0
    started = time.perf_counter()
    for iteration in range(1, max_iterations + 1):
        tic = time.perf_counter()
        g, jacobian = jac_g(w, p)
        g = np.asarray(g).ravel()
        jacobian_time += time.perf_counter() - tic
        tic = time.perf_counter()
        step = qp(
            h=hessian,
            g=grad_f(w, p)[1],
            a=jacobian,
            lba=lbg - g,
            uba=ubg - g,
            lbx=lbx - w,
            ubx=ubx - w,
        )["x"]
        qp_time += time.perf_counter() - tic
        qp_iterations += int(qp.stats().get("iter_count", 0))
        step = np.asarray(step).ravel()
        w = w + step
        if np.abs(step).max() < 1e-9:
            break
    return {
        "objective": float(solver.get_function("nlp_f")(w, p)),
        "iterations": iteration,
        "qp_iterations": qp_iterations,
        "qp_time": qp_time,
        "jacobian_time": jacobian_time,
        "time": time.perf_counter() - started,
    }


def planar(repeats: int) -> None:
    system, task = bm.BimanualSystem.default(), bm.Task.between_targets(1, 3)
    bm.solve(system, task, compile=True)  # the library, built or loaded
    ipopt = [bm.solve(system, task, compile=True) for _ in range(repeats)]
    with recorded_nlp() as record:
        bm.solve(system, task, compile=True)
    reference = ipopt[0].objective
    print(
        f"IPOPT: solver call {min(s.solve_time for s in ipopt):.4f} s (minimum of {repeats}), "
        f"{ipopt[0].iterations} iterations, objective {reference!r}"
    )
    for mode, tolerance in MODES:
        runs = [sqp(record, mode, tolerance) for _ in range(repeats)]
        best = min(runs, key=lambda r: r["time"])
        print(
            f"SQP + HPIPM {mode} {tolerance:g}: {best['time']:.4f} s (QPs {best['qp_time']:.4f} s, "
            f"Jacobians {best['jacobian_time']:.4f} s), {best['iterations']} iterations, "
            f"{best['qp_iterations']} HPIPM iterations, objective {best['objective']!r} "
            f"({(best['objective'] - reference) / reference:+.2e} relative)"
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
    print(f"IPOPT: {solution.solve_time:.3f} s, {solution.iterations} iterations "
          f"({1e3 * iteration:.1f} ms each, its Jacobian included)")  # fmt: skip
    for mode, tolerance in MODES[2:]:
        qp, hessian = qp_solver(record, mode, tolerance)
        solver, p, w = record["solver"], record["p"], record["x0"]
        g, jacobian = solver.get_function("nlp_jac_g")(w, p)
        g = np.asarray(g).ravel()
        tic = time.perf_counter()
        qp(
            h=hessian,
            g=solver.get_function("nlp_grad_f")(w, p)[1],
            a=jacobian,
            lba=record["lbg"] - g,
            uba=record["ubg"] - g,
            lbx=record["lbx"] - w,
            ubx=record["ubx"] - w,
        )
        elapsed, stats = time.perf_counter() - tic, qp.stats()
        print(
            f"HPIPM {mode} {tolerance:g}, the first QP: {elapsed:.3f} s, "
            f"{stats.get('iter_count')} iterations (return status {stats.get('return_status')})"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--robot", help="a 3-D pair (human, panda, baxter): the first QP only")
    args = parser.parse_args()
    if args.robot:
        spatial(args.robot)
    else:
        planar(args.repeats)


if __name__ == "__main__":
    main()
