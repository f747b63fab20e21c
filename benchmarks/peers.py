"""The default 1->3 OCP solved by bimanual and by the same problem written without the toolkit.

The peers use the system's own CasADi dynamics (``system.functions.motion``, ``ik``), the same
constraints (continuity by one RK4 step per interval, exact friction cones, centre of pressure on
the palm, joint limits at the inner nodes, the whole state fixed at both ends) and the same cost
``1/2 sum h |u_k|^2`` with N = 100, as a researcher would write them directly:

- ``casadi.Opti`` with IPOPT and its exact Hessian (the Opti default), uncompiled;
- rockit (``pip install rockit-meco``) with multiple shooting and fatrop (CasADi's fatrop plugin,
  structure detected by rockit's Opti), if rockit imports.

It prints each one's solve time (the solver call, wall), iterations and objective, the ratio of
its time to bimanual's, and the objective difference. bimanual runs with its defaults (compiled
library when there is one: run ``bimanual solve 1-3`` once before, or pass ``--compile``).

    python benchmarks/peers.py [--repeats 3] [--compile]
"""

from __future__ import annotations

import argparse
import statistics
import time

import casadi as ca
import numpy as np

import bimanual as bm
from bimanual.contact import PALM_INDEX
from bimanual.ocp import end_states, initial_guess

N = 100


def peer_terms(system: bm.BimanualSystem):
    """Dynamics ``xdot = f(x, u)`` and the path constraints ``g(x) >= 0`` with their bounds."""
    x, u = ca.SX.sym("x", 12), ca.SX.sym("u", 6)
    pdd, palm = system.functions.motion(x[:3], x[3:6], x[6:])[:2]
    dynamics = ca.Function("f", [x, u], [ca.vertcat(x[3:6], pdd, u)])
    column = {name: palm[i] for name, i in PALM_INDEX.items()}
    mu, a = system.mu, system.handle.palm_half_width
    rows = []
    for side in ("left", "right"):
        fn, ft, fz, mz = (column[f"{n}_{side}"] for n in ("fn", "ft", "fz", "mz"))
        rows += [mu * fn - ca.sqrt(ft**2 + fz**2 + 1e-12), fn, a * fn - mz, a * fn + mz]
    q_left, q_right = system.functions.ik(x[:3])
    lower = np.r_[system.arms["left"].lower, system.arms["right"].lower]
    upper = np.r_[system.arms["left"].upper, system.arms["right"].upper]
    limits = ca.vertcat(q_left, q_right)
    path = ca.Function("g", [x], [ca.vertcat(*rows, limits - lower, upper - limits)])
    return dynamics, path


def rk4(dynamics, x, u, h):
    k1 = dynamics(x, u)
    k2 = dynamics(x + h / 2 * k1, u)
    k3 = dynamics(x + h / 2 * k2, u)
    k4 = dynamics(x + h * k3, u)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def solve_opti(system, task, start, goal, guess) -> dict:
    """``casadi.Opti``, IPOPT with the exact Hessian."""
    started = time.perf_counter()
    dynamics, path = peer_terms(system)
    h = task.duration / N
    opti = ca.Opti()
    states, controls = opti.variable(12, N + 1), opti.variable(6, N)
    for k in range(N):
        opti.subject_to(states[:, k + 1] == rk4(dynamics, states[:, k], controls[:, k], h))
        if k > 0:
            opti.subject_to(path(states[:, k]) >= 0)
    opti.subject_to(states[:, 0] == start)
    opti.subject_to(states[:, N] == goal)
    opti.minimize(0.5 * h * ca.sumsqr(controls))
    opti.set_initial(states, guess[:12])
    opti.set_initial(controls, guess[12:, :N])
    opti.solver(
        "ipopt",
        {"print_time": False},
        {"print_level": 0, "sb": "yes", "tol": 1e-8, "mu_strategy": "adaptive"},
    )
    build = time.perf_counter() - started
    started = time.perf_counter()
    solution = opti.solve()
    wall = time.perf_counter() - started
    stats = solution.stats()
    return {
        "build_s": build,
        "solve_s": wall,
        "iterations": stats["iter_count"],
        "objective": float(solution.value(opti.f)),
        "status": stats["return_status"],
    }


def solve_rockit(system, task, start, goal, guess) -> dict:
    """rockit, multiple shooting (one RK4 step per interval), fatrop."""
    import rockit

    started = time.perf_counter()
    dynamics, path = peer_terms(system)
    ocp = rockit.Ocp(T=task.duration)
    x, u = ocp.state(12), ocp.control(6)
    ocp.set_der(x, dynamics(x, u))
    ocp.add_objective(ocp.integral(0.5 * ca.sumsqr(u)))
    ocp.subject_to(ocp.at_t0(x) == start)
    ocp.subject_to(ocp.at_tf(x) == goal)
    ocp.subject_to(path(x) >= 0, include_first=False, include_last=False)
    ocp.method(rockit.MultipleShooting(N=N, M=1, intg="rk"))
    ocp.set_initial(x, guess[:12])
    ocp.set_initial(u, guess[12:, :N])
    ocp.solver(
        "fatrop",
        {
            "structure_detection": "auto",
            "print_time": False,
            "fatrop.print_level": 0,
            "fatrop.tol": 1e-8,
        },
    )
    build = time.perf_counter() - started
    started = time.perf_counter()
    solution = ocp.solve()
    wall = time.perf_counter() - started
    stats = solution.stats
    objective = float(solution.value(ocp._method.opti.f))
    return {
        "build_s": build,
        "solve_s": wall,
        "iterations": stats.get("iter_count", -1),
        "objective": objective,
        "status": stats.get("return_status", "?"),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--compile", action="store_true", help="bimanual with compile=True")
    args = parser.parse_args()
    system = bm.BimanualSystem.default()
    task = bm.Task.parse_motion("1-3")
    start, goal = end_states(system, task)
    guess = initial_guess(system, task, N)
    compile_ = True if args.compile else "auto"
    runs = [bm.solve(system, task, nodes=N, compile=compile_) for _ in range(args.repeats + 1)]
    ours = runs[-1]
    results = {
        "bimanual.solve": {
            "build_s": runs[0].build_time,
            "solve_s": statistics.median(r.solve_time for r in runs[1:]),
            "iterations": ours.iterations,
            "objective": ours.objective,
            "status": f"{ours.status} (compiled: {ours.options['compiled']})",
        }
    }
    peers = {"casadi.Opti, IPOPT exact Hessian": solve_opti}
    try:
        import rockit  # noqa: F401

        peers["rockit + fatrop"] = solve_rockit
    except ImportError:
        print("rockit is not installed (pip install rockit-meco): skipped")
    for name, run in peers.items():
        try:
            repeats = [
                run(system, task, start.state, goal.state, guess) for _ in range(args.repeats)
            ]
        except Exception as error:  # noqa: BLE001 - a peer that fails is reported, not fatal
            print(f"{name}: failed ({type(error).__name__}: {str(error).splitlines()[0]})")
            continue
        result = repeats[-1]
        result["solve_s"] = statistics.median(r["solve_s"] for r in repeats)
        results[name] = result
    reference = results["bimanual.solve"]
    print(
        f"{'':34s} {'solve [s]':>10s} {'ratio':>7s} {'iter':>5s} {'objective':>20s} {'rel. diff':>10s}"
    )
    for name, r in results.items():
        ratio = r["solve_s"] / reference["solve_s"]
        difference = (r["objective"] - reference["objective"]) / reference["objective"]
        print(
            f"{name:34s} {r['solve_s']:10.3f} {ratio:7.1f} {r['iterations']:5d} "
            f"{r['objective']:20.15f} {difference:10.2e}   {r['status']}"
        )


if __name__ == "__main__":
    main()
