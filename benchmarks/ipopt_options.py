"""IPOPT's barrier and scaling options on the 3-D solve (1-3, N = 50): iterations, solver call
and objective, each option added to the toolkit's own settings (`ipopt_options`) in a process of
its own (the NLP's solver is built once per process).

    python benchmarks/ipopt_options.py [--robot human]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

VARIANTS = (
    {},
    {"ipopt.mu_strategy": "monotone"},
    {"ipopt.mu_oracle": "probing"},
    {"ipopt.mu_oracle": "loqo"},
    {"ipopt.nlp_scaling_method": "none"},
    {"ipopt.mehrotra_algorithm": "yes"},
    {"ipopt.adaptive_mu_globalization": "never-monotone-mode"},
    {"ipopt.bound_push": 1e-6, "ipopt.bound_frac": 1e-6},
    {"ipopt.fixed_variable_treatment": "make_constraint"},
)


def one(robot: str, extra: dict) -> None:
    """Solve once with ``extra`` added to IPOPT's settings; print a JSON line."""
    import bimanual as bm
    import bimanual.transcription.shooting as shooting
    from bimanual.spatial import SpatialOptions, SpatialSystem, ocp

    shipped = shooting.ipopt_options
    shooting.ipopt_options = lambda options: {**shipped(options), **extra}
    system = SpatialSystem.from_robot(robot)
    solution = ocp.solve(system, bm.Task.between_targets(1, 3), options=SpatialOptions(nodes=50))
    print(json.dumps({"iterations": solution.iterations, "objective": solution.objective,
                      "solve": solution.solve_time, "status": solution.status}))  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="human")
    parser.add_argument("--one", help=argparse.SUPPRESS)  # a variant's JSON, in the child
    args = parser.parse_args()
    if args.one is not None:
        one(args.robot, json.loads(args.one))
        return
    print(f"{args.robot}; load average {os.getloadavg()[0]:.2f} (1 min)")
    for extra in VARIANTS:
        command = [sys.executable, __file__, "--robot", args.robot, "--one", json.dumps(extra)]
        child = subprocess.run(command, capture_output=True, text=True, check=True)
        row = json.loads(child.stdout.strip().splitlines()[-1])
        name = ", ".join(f"{k[6:]} {v}" for k, v in extra.items()) or "as shipped"
        print(
            f"{name}: {row['status']}, {row['iterations']} iterations, solver call "
            f"{row['solve']:.2f} s, objective {row['objective']!r}"
        )


if __name__ == "__main__":
    main()
