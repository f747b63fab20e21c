"""QPs per second of the per-instant force distribution: ProxSuite against other QP solvers.

The same QP data (the 101 instants of the default 1-3 solution, repeated, and random instants)
are solved by ProxSuite as the toolkit does (one QP object, ``update`` and warm start along a
trajectory, then the exact checks), by its solver loop alone, by ProxSuite rebuilt at every
instant, by ProxSuite's batch ``solve_in_parallel`` (one QP per instant, the loop in C++, on 1
and 2 threads), by quadprog, OSQP, Clarabel (through qpsolvers, so per-call
overheads included; OSQP set up afresh at each instant), and by cvxpy compiled once with parameters (as a
modelling-layer user would). Each rate is the median of five passes over the same QPs, for the
solves alone; the end-to-end line times :func:`bimanual.distribute` itself (building every
instant's QP from the state included). ProxSuite's mean iterations per QP are printed, warm
started as bimanual does and cold.

    python benchmarks/distribution.py [--random 3000] [--repeats 20]
"""

from __future__ import annotations

import argparse
import gc
import time

import numpy as np
import proxsuite

from bimanual.distribution import (
    Trajectory,
    _configure,
    _continuing,
    build_qps,
    distribute,
    solve_qps,
)
from bimanual.ocp import solve
from bimanual.system import BimanualSystem
from bimanual.task import Task


def finite_rows(data, k):
    upper, lower = data.u[k] < 1e19, data.l[k] > -1e19
    return upper, lower


def proxsuite_updated(data):
    """Every row updated, every instant warm started from the one before, related or not."""
    qp = proxsuite.proxqp.dense.QP(6, 3, data.C.shape[1])
    _configure(qp)
    qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
    qp.init(data.H[0], data.g[0], data.A[0], data.b[0], data.C[0], data.l[0], data.u[0])
    out = np.zeros((len(data.H), 6))
    for k in range(len(data.H)):
        qp.update(
            H=data.H[k],
            g=data.g[k],
            A=data.A[k],
            b=data.b[k],
            C=data.C[k],
            l=data.l[k],
            u=data.u[k],
        )
        qp.solve()
        out[k] = qp.results.x
    return out


def proxsuite_fast_pass(data, warm: bool = True) -> tuple[np.ndarray, float]:
    """The solver loop of bimanual alone (constant rows; H, g, A, b updated).

    With ``warm`` an instant close to the one before starts from its result (bimanual's rule),
    else every instant starts cold. Returns ``z`` and the mean ProxSuite iterations per QP.
    """
    m = data.constant_rows
    guesses = proxsuite.proxqp.InitialGuess
    qp = proxsuite.proxqp.dense.QP(6, 3, m)
    _configure(qp)
    qp.init(data.H[0], data.g[0], data.A[0], data.b[0], data.C[0, :m], data.l[0, :m], data.u[0, :m])
    continuing = _continuing(data) & warm
    out, iterations = np.zeros((len(data.H), 6)), 0
    for k in range(len(data.H)):
        qp.update(H=data.H[k], g=data.g[k], A=data.A[k], b=data.b[k])
        qp.settings.initial_guess = (
            guesses.WARM_START_WITH_PREVIOUS_RESULT
            if continuing[k]
            else guesses.EQUALITY_CONSTRAINED_INITIAL_GUESS
        )
        qp.solve()
        out[k] = qp.results.x
        iterations += qp.results.info.iter
    return out, iterations / len(data.H)


def proxsuite_rebuilt(data):
    out = np.zeros((len(data.H), 6))
    for k in range(len(data.H)):
        qp = proxsuite.proxqp.dense.QP(6, 3, data.C.shape[1])
        _configure(qp)
        qp.init(data.H[k], data.g[k], data.A[k], data.b[k], data.C[k], data.l[k], data.u[k])
        qp.solve()
        out[k] = qp.results.x
    return out


def proxsuite_batch(data, threads: int):
    """Every instant its own QP (cold, no preconditioner), solved by ``solve_in_parallel``.

    The solve loop runs in C++ (no Python per solve), so this line measures ProxSuite's own cost
    per cold solve; initialising one QP object per instant is included.
    """
    m = data.constant_rows
    batch = proxsuite.proxqp.dense.BatchQP(len(data.H))
    for k in range(len(data.H)):
        qp = batch.init_qp_in_place(6, 3, m)
        _configure(qp)
        qp.init(
            data.H[k],
            data.g[k],
            data.A[k],
            data.b[k],
            data.C[k, :m],
            data.l[k, :m],
            data.u[k, :m],
            compute_preconditioner=False,
        )
    proxsuite.proxqp.dense.solve_in_parallel(batch, num_threads=threads)
    return np.array([batch.get(k).results.x for k in range(len(data.H))])


def reference_solve(data, solver: str, **options):
    """Every instant by ``solver`` through qpsolvers (no hand-written adapter): the rows
    ``l <= C z <= u`` become ``G z <= h`` (finite sides only), ``A z = b`` stays."""
    import qpsolvers

    out = np.zeros((len(data.H), 6))
    for k in range(len(data.H)):
        upper, lower = finite_rows(data, k)
        G = np.vstack([data.C[k][upper], -data.C[k][lower]])
        h = np.r_[data.u[k][upper], -data.l[k][lower]]
        x = qpsolvers.solve_qp(
            data.H[k], data.g[k], G, h, data.A[k], data.b[k], solver=solver, **options
        )
        out[k] = np.nan if x is None else x
    return out


def quadprog_solve(data):
    return reference_solve(data, "quadprog")


def osqp_solve(data):
    return reference_solve(data, "osqp", eps_abs=1e-9, eps_rel=1e-9, polishing=True, max_iter=20000)


def clarabel_solve(data):
    return reference_solve(data, "clarabel")


def cvxpy_solve(data):
    import cvxpy as cp

    z = cp.Variable(6)
    root = cp.Parameter((6, 6))
    g, A, b = cp.Parameter(6), cp.Parameter((3, 6)), cp.Parameter(3)
    C, upper = cp.Parameter(data.C.shape[1:]), cp.Parameter(data.C.shape[1])
    lower = cp.Parameter(data.C.shape[1])
    finite_u, finite_l = data.u[0] < 1e19, data.l[0] > -1e19
    problem = cp.Problem(
        cp.Minimize(0.5 * cp.sum_squares(root @ z) + g @ z),
        [A @ z == b, C[finite_u] @ z <= upper[finite_u], C[finite_l] @ z >= lower[finite_l]],
    )
    out = np.zeros((len(data.H), 6))
    for k in range(len(data.H)):
        root.value = np.linalg.cholesky(data.H[k] + 1e-12 * np.eye(6)).T
        g.value, A.value, b.value, C.value = data.g[k], data.A[k], data.b[k], data.C[k]
        upper.value, lower.value = np.minimum(data.u[k], 1e6), np.maximum(data.l[k], -1e6)
        problem.solve(solver=cp.CLARABEL)
        out[k] = z.value
    return out


def proxsuite_as_bimanual(data):
    """What bimanual.distribute runs: warm start along a trajectory, checks, cold retries."""
    return solve_qps(data).z


REPEATS = 5  # every rate is the median of this many passes over the same QPs (the machine is noisy)

SOLVERS = {
    "proxsuite as in bimanual": proxsuite_as_bimanual,
    "proxsuite (solver loop alone)": lambda data: proxsuite_fast_pass(data)[0],
    "proxsuite (update, always warm)": proxsuite_updated,
    "proxsuite (rebuilt each instant)": proxsuite_rebuilt,
    "quadprog": quadprog_solve,
    "osqp": osqp_solve,
    "clarabel": clarabel_solve,
    "cvxpy (compiled once, clarabel)": cvxpy_solve,
    # last: once OpenMP's threads have run, the single-threaded lines measured here were slower
    "proxsuite batch, C++ loop, 1 thread": lambda data: proxsuite_batch(data, 1),
    "proxsuite batch, C++ loop, 2 threads": lambda data: proxsuite_batch(data, 2),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--random", type=int, default=3000, help="random instants")
    parser.add_argument(
        "--repeats", type=int, default=20, help="repeats of the 101 instants of 1-3"
    )
    args = parser.parse_args()
    system = BimanualSystem.default()
    solution = solve(system, Task.between_targets(1, 3))
    repeated = Trajectory(
        np.arange(101 * args.repeats) * 0.01,
        np.tile(solution.p, (args.repeats, 1)),
        np.tile(solution.pd, (args.repeats, 1)),
        np.tile(solution.pdd, (args.repeats, 1)),
    )
    rng = np.random.default_rng(0)
    n = args.random
    random = Trajectory(
        np.arange(n) * 0.01,
        np.column_stack(
            [rng.uniform(-0.08, 0.08, n), rng.uniform(0.4, 0.52, n), rng.uniform(-0.05, 0.05, n)]
        ),
        rng.normal(scale=0.3, size=(n, 3)),
        rng.normal(scale=1.5, size=(n, 3)),
    )
    for label, trajectory in (("1-3 instants, repeated", repeated), ("random instants", random)):
        data = build_qps(system, trajectory)
        count = len(trajectory.t)
        print(f"\n{label}: {count} QPs, 6 variables, 3 equalities, {data.C.shape[1]} inequalities")
        rates = []
        for _ in range(REPEATS):
            gc.collect()
            started = time.perf_counter()
            result = distribute(system, trajectory)
            rates.append(count / (time.perf_counter() - started))
        print(
            f"  end to end bimanual.distribute: {np.median(rates):.0f} QPs/s, median of {REPEATS} "
            "calls "
            f"(min {min(rates):.0f}, max {max(rates):.0f}; "
            f"{result.summary()['infeasible']} infeasible), with building and the exact checks"
        )
        reference, rate_proxsuite = None, None
        for name, method in SOLVERS.items():
            subset = (
                data
                if "cvxpy" not in name and "clarabel" not in name and "osqp" not in name
                else _head(data, 500)
            )
            rates = []
            for _ in range(REPEATS):
                gc.collect()  # no method pays for the garbage of the one before
                started = time.perf_counter()
                z = method(subset)
                rates.append(len(subset.H) / (time.perf_counter() - started))
            rate = float(np.median(rates))
            if reference is None:
                reference, rate_proxsuite = z, rate
            error = np.abs(z - reference[: len(z)]).max()
            print(
                f"  {name:<34} {rate:>9.0f} QPs/s  {1e6 / rate:7.1f} us/QP  ratio to proxsuite "
                f"{rate / rate_proxsuite:5.2f}  max |z - z_proxsuite| {error:.1e}"
            )
        warm, cold = (proxsuite_fast_pass(data, warm)[1] for warm in (True, False))
        print(f"  proxsuite iterations per QP: {warm:.1f} as bimanual starts them, {cold:.1f} cold")


def _head(data, count):
    from dataclasses import replace

    return replace(
        data,
        H=data.H[:count],
        g=data.g[:count],
        A=data.A[:count],
        b=data.b[:count],
        C=data.C[:count],
        l=data.l[:count],
        u=data.u[:count],
    )


if __name__ == "__main__":
    main()
