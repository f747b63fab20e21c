"""Build and solve times of the full-coordinate (3-D) problem on two 7-joint arms, motion 1-3.

For each robot pair (Panda pair at its default bases, the human model's arms, Baxter) and
N = 50: the time to load and reduce the models, to build the NLP (CasADi graph, IPOPT
instance), to solve it (IK initial guess excluded), to run the Pinocchio checks, the whole
call's wall time (the ends' reach checks and the IK initial guess too), the iterations,
and where IPOPT's time goes (its ``t_wall_*`` statistics; the rest of the solve is IPOPT's own
work, mostly MUMPS). ``--derivatives implicit`` (the default) assembles the constraint Jacobian
by the implicit function theorem (`bimanual.spatial.step`, its kernels compiled to C: the build
time includes that compile when the cache is cold); ``ad`` differentiates the explicit ODE by
CasADi's AD, as before.
The ends grip with the paper's fint = 10 N; ``--contact`` chooses the cone's form
(`SpatialOptions.contact`: the default ``rays``, ``polyhedral``, ``closed-form``, which needs
fint >= 11.8 N).

    python benchmarks/robots.py [--robots panda human baxter] [--nodes 50] [--fint 10]
                                [--derivatives implicit|ad] [--contact rays|polyhedral|closed-form]
                                [--object-motion plane|se3]
"""

from __future__ import annotations

import argparse
import time

import bimanual as bm
from bimanual.choices import CONTACTS
from bimanual.spatial import SpatialOptions, SpatialSystem, ocp


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=["panda", "human", "baxter"])
    parser.add_argument("--nodes", type=int, default=50)
    parser.add_argument("--fint", type=float, default=10.0)
    parser.add_argument("--derivatives", default="implicit", choices=("implicit", "ad"))
    parser.add_argument("--contact", default="rays", choices=CONTACTS)
    parser.add_argument("--object-motion", default="plane", choices=("plane", "se3"))
    args = parser.parse_args()
    options = SpatialOptions(nodes=args.nodes, derivatives=args.derivatives, contact=args.contact)
    for name in args.robots:
        started = time.perf_counter()
        system = SpatialSystem.from_robot(name, object_motion=args.object_motion)
        load = time.perf_counter() - started
        task = bm.Task.between_targets(1, 3, fint=args.fint)
        started = time.perf_counter()
        solution = ocp.solve(system, task, options=options)
        wall = time.perf_counter() - started
        problem, _ = ocp.spatial_problem(system, options.with_substeps(task.duration))
        stats = problem.solver.stats()
        share = {k[7:]: v for k, v in stats.items() if k.startswith("t_wall_nlp") and v > 0.01}
        print(
            f"{name}: {solution.status} ({solution.message}); load {load:.1f} s, build "
            f"{solution.build_time:.1f} s, solve {solution.solve_time:.1f} s, "
            f"{solution.iterations} iterations, objective {solution.objective:.6g}, checks "
            f"{solution.check_time:.1f} s, the whole call {wall:.1f} s; "
            + ", ".join(f"{k} {v:.1f} s" for k, v in sorted(share.items(), key=lambda kv: -kv[1]))
        )


if __name__ == "__main__":
    main()
