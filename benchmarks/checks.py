"""Time of the checks of a 3-D solution (`SpatialSolution.check`: Pinocchio's numerics, DOP853,
the cone certificates' LPs), and their values, for robot pairs moving 1-3.

Each pair is solved once (N = 50 by default, the library cached); then ``check()`` runs
``--repeats`` times and the minimum is printed with the time of its two slow parts, and the
values of ``dynamics_residual`` and ``wrench_cone``.

    python benchmarks/checks.py [--robots human panda baxter] [--nodes 50] [--repeats 5]
"""

from __future__ import annotations

import argparse
import time

import bimanual as bm
from bimanual.spatial import checks


def _best(function, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        function()
        times.append(time.perf_counter() - started)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=["human", "panda", "baxter"])
    parser.add_argument("--nodes", type=int, default=50)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    for name in args.robots:
        solution = bm.solve(bm.from_robot(name), bm.Task.between_targets(1, 3), nodes=args.nodes)
        total = _best(solution.check, args.repeats)
        residual = _best(lambda s=solution: checks.dynamics_residual(s), args.repeats)
        cone = _best(lambda s=solution: checks.cone_margin(s), args.repeats)
        values = solution.checks
        print(
            f"{name}: check() {total:.3f} s (dynamics_residual {residual:.3f} s, cone margins "
            f"{cone:.3f} s); dynamics_residual {values['dynamics_residual'].value:.10e}, "
            f"wrench_cone {values['wrench_cone'].value:.10e}"
        )


if __name__ == "__main__":
    main()
