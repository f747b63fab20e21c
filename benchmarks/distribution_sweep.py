"""Per-instant QPs of bimanual against quadprog on many random instants, status by status.

For every objective, ``bimanual.distribute`` solves the random instants and quadprog (a dual
active-set method, exact on these small QPs) solves the same QP data. The sweep counts the
instants where the two agree (relative cost difference <= 1e-6), where they disagree, where
quadprog finds the QP infeasible but bimanual reports it solved, and the other way round.

    python benchmarks/distribution_sweep.py [--instants 5000] [--mu 0.03] [--acceleration 8]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import qpsolvers

from bimanual.distribution import OBJECTIVES, Trajectory, build_qps, distribute
from bimanual.system import BimanualSystem


def random_instants(count: int, acceleration: float, seed: int) -> Trajectory:
    """Poses inside the default arms' reach and joint limits, random velocities and accelerations."""
    rng = np.random.default_rng(seed)
    pose = np.column_stack(
        [
            rng.uniform(-0.1, 0.1, count),
            rng.uniform(0.4, 0.54, count),
            rng.uniform(-0.1, 0.1, count),
        ]
    )
    return Trajectory(
        np.arange(count) * 0.01,
        pose,
        rng.normal(scale=0.5, size=(count, 3)),
        rng.normal(scale=acceleration, size=(count, 3)),
    )


def quadprog_optimum(data, k: int) -> np.ndarray | None:
    """quadprog's solution of instant ``k``, None where it finds the constraints inconsistent."""
    upper, lower = data.u[k] < 1e19, data.l[k] > -1e19
    G = np.vstack([data.C[k][upper], -data.C[k][lower]])
    h = np.r_[data.u[k][upper], -data.l[k][lower]]
    return qpsolvers.solve_qp(
        data.H[k], data.g[k], G, h, data.A[k], data.b[k], solver="quadprog"
    )  # None where quadprog finds the constraints inconsistent


def sweep(system: BimanualSystem, trajectory: Trajectory, objective: str) -> dict[str, float]:
    started = time.perf_counter()
    dist = distribute(system, trajectory, objective=objective)
    elapsed = time.perf_counter() - started
    data = build_qps(system, trajectory, objective)
    f = dist.forces
    z = np.column_stack([f.fn_left, f.ft_left, f.mz_left, f.fn_right, f.ft_right, f.mz_right])
    counts = dict.fromkeys(["agree", "disagree", "both infeasible", "only quadprog solved"], 0)
    counts["only bimanual solved"], worst = 0, 0.0
    for k in range(len(trajectory.t)):
        reference = quadprog_optimum(data, k)
        solved = dist.status_per_instant[k] == "solved"
        if reference is None:
            counts["only bimanual solved" if solved else "both infeasible"] += 1
        elif not solved:
            counts["only quadprog solved"] += 1
        else:
            cost = [0.5 * x @ data.H[k] @ x + data.g[k] @ x for x in (z[k], reference)]
            relative = abs(cost[0] - cost[1]) / max(1e-9, abs(cost[1]))
            worst = max(worst, relative)
            counts["agree" if relative <= 1e-6 else "disagree"] += 1
    return counts | {"worst relative cost": worst, "QPs/s": len(trajectory.t) / elapsed}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--instants", type=int, default=5000)
    parser.add_argument("--mu", type=float, default=0.03, help="friction (small: some infeasible)")
    parser.add_argument(
        "--acceleration", type=float, default=8.0, help="SD of pdd [m/s^2, rad/s^2]"
    )
    parser.add_argument("--seed", type=int, default=42)
    args = parser.parse_args()
    system = BimanualSystem.default().replace(mu=args.mu)
    trajectory = random_instants(args.instants, args.acceleration, args.seed)
    print(f"{args.instants} random instants, mu = {args.mu}, pdd SD {args.acceleration}")
    for objective in OBJECTIVES:
        result = sweep(system, trajectory, objective)
        print(
            f"  {objective:<16} "
            + ", ".join(
                f"{key} {value:.1e}" if key == "worst relative cost" else f"{key} {value:.0f}"
                for key, value in result.items()
            )
        )


if __name__ == "__main__":
    main()
