"""Build and solve times of the optimal control problem (motion 1-3, default system).

For N = 50, 100, 200 and each solver configuration: the median build time cold (nothing
cached: the CasADi graph, and with ``compile`` the C code generation and gcc) and warm (the
compiled library loaded from the disk cache), the median solve time over repeated runs, and
the iterations. Then the warm-started re-solve of a goal moved by 1 cm.

With ``--breakdown``, only the default solve (compiled library, N = 100) through the public API,
repeated: the minimum over the repeats of the solver call's wall time, of each NLP function's
evaluation time (IPOPT's ``solver.stats()``: ``t_wall_nlp_jac_g`` and so on, with their call
counts) and of the rest of the solver call (IPOPT's own work, MUMPS included), with the load
average of the machine. Minima of a shared machine: upper bounds.

    python benchmarks/solve.py [--nodes 50 100 200] [--repeats 5] [--breakdown]
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time

import numpy as np

from bimanual.costs import parse_cost, with_regularization
from bimanual.ocp import (
    _PROBLEMS,
    OcpOptions,
    ShootingProblem,
    end_states,
    initial_guess,
    solve,
)
from bimanual.system import BimanualSystem
from bimanual.task import Task

CONFIGURATIONS = {
    "ipopt gauss-newton compiled": dict(solver="ipopt", hessian="gauss-newton", compile=True),
    "ipopt gauss-newton": dict(solver="ipopt", hessian="gauss-newton", compile=False),
    "ipopt exact": dict(solver="ipopt", hessian="exact", compile=False),
    "ipopt limited-memory": dict(solver="ipopt", hessian="limited-memory", compile=False),
    "fatrop exact": dict(solver="fatrop", hessian="exact", compile=False),
}


def measure(system, task, nodes: int, config: dict, repeats: int) -> dict:
    weights = with_regularization(parse_cost("torque_change"))
    options = OcpOptions(nodes=nodes, substeps=1, **config)
    x_start, x_goal = end_states(system, task)
    guess = initial_guess(system, task, nodes)
    with tempfile.TemporaryDirectory() as cache:
        os.environ["BIMANUAL_CACHE"] = cache
        started = time.perf_counter()
        problem = ShootingProblem(system, weights, options)
        cold = time.perf_counter() - started
        warm_builds = []
        if config.get("compile"):
            for _ in range(3):
                started = time.perf_counter()
                ShootingProblem(system, weights, options)
                warm_builds.append(time.perf_counter() - started)
        runs = [
            problem.solve(x_start, x_goal, task.duration, guess, weights) for _ in range(repeats)
        ]
    return {
        "cold": cold,
        "warm": statistics.median(warm_builds) if warm_builds else None,
        "solve": statistics.median(r.solve_time for r in runs),
        "iterations": runs[0].iterations,
        "status": runs[0].return_status,
        "objective": runs[0].objective,
    }


FUNCTIONS = ("nlp_f", "nlp_grad_f", "nlp_g", "nlp_jac_g", "nlp_hess_l")


def breakdown(system, task, repeats: int) -> None:
    """Where the default solve's time goes (minima over ``repeats`` solves)."""
    solve(system, task, compile=True)  # compiles the library once if it is missing
    rows = []
    for _ in range(repeats):
        started = time.perf_counter()
        solution = solve(system, task, compile=True)
        api = time.perf_counter() - started
        stats = next(reversed(_PROBLEMS.values())).solver.stats()
        row = {"bm.solve (API)": api, "solver call": solution.solve_time}
        for name in FUNCTIONS:
            row[name] = stats.get(f"t_wall_{name}", 0.0)
        row["rest: IPOPT + MUMPS"] = solution.solve_time - sum(row[n] for n in FUNCTIONS)
        rows.append(row)
    calls = {name: stats.get(f"n_call_{name}", 0) for name in FUNCTIONS}
    print(f"load average {os.getloadavg()[0]:.2f} (1 min); minima over {repeats} solves:")
    for name in rows[0]:
        count = f"  ({calls[name]} calls)" if name in calls else ""
        print(f"  {name:<22} {min(r[name] for r in rows):.4f} s{count}")
    print(
        f"  objective {solution.objective!r}, {solution.iterations} iterations, "
        f"{solution.status}, compiled: {solution.options['compiled']}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nodes", type=int, nargs="+", default=[50, 100, 200])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--configurations", nargs="+", default=list(CONFIGURATIONS))
    parser.add_argument("--breakdown", action="store_true", help="only the default solve's times")
    args = parser.parse_args()
    system = BimanualSystem.default()
    task = Task.between_targets(1, 3)
    if args.breakdown:
        breakdown(system, task, args.repeats)
        return
    print(
        f"{'configuration':<30} {'N':>4} {'cold build':>11} {'warm build':>11} {'solve':>8} "
        f"{'iter':>5}  objective"
    )
    for name in args.configurations:
        for nodes in args.nodes:
            r = measure(system, task, nodes, CONFIGURATIONS[name], args.repeats)
            warm = f"{r['warm']:.3f} s" if r["warm"] is not None else "-"
            print(
                f"{name:<30} {nodes:>4} {r['cold']:>9.2f} s {warm:>11} {r['solve']:>6.3f} s "
                f"{r['iterations']:>5}"
                f"  {r['objective']:.9f} ({r['status']})",
                flush=True,
            )
    # warm start: re-solve with the goal moved by 1 cm, through the public API
    base = solve(system, task)
    moved = Task(start=task.start, goal=(task.goal[0] + 0.01, task.goal[1], 0.0), name="moved")
    times, iterations = [], []
    for _ in range(args.repeats):
        sol = solve(system, moved, warm_start=base)
        times.append(sol.solve_time)
        iterations.append(sol.iterations)
    cold = solve(system, moved)
    print(
        f"\nwarm-started re-solve, goal moved 1 cm (N = 100, default options): median "
        f"{statistics.median(times):.3f} s, {int(np.median(iterations))} iterations "
        f"(from the minimum-jerk guess: {cold.solve_time:.3f} s, {cold.iterations} iterations)"
    )


if __name__ == "__main__":
    main()
