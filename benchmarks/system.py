"""Accuracy and speed of the system layer.

Prints the largest error of the symbolic dynamics against Pinocchio's numeric algorithms for each
model (100 random states), the largest error of the reduced dynamics and contact forces against the
full-coordinate closed-chain solve (100 random states), the time to build the CasADi functions,
and the time per call of ``forward_dynamics`` (numeric API and the CasADi function).

    python benchmarks/system.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from test_symbolic import _models, max_errors  # noqa: E402
from test_system import full_coordinate_solve, random_states  # noqa: E402

from bimanual.system import BimanualSystem  # noqa: E402


def main() -> None:
    for name, model in _models():
        frame = {"left_arm": "palm", "right_arm": "palm", "manipulandum": "handle"}.get(
            name, model.frames[model.nframes - 1].name
        )
        errors = max_errors(model, frame)
        print(
            f"symbolic vs Pinocchio, {name:<13} max error {max(errors.values()):.1e}  "
            + ", ".join(f"{k} {v:.0e}" for k, v in errors.items())
        )
    started = time.perf_counter()
    system = BimanualSystem.default()
    load = time.perf_counter() - started
    started = time.perf_counter()
    functions = system.functions
    build = time.perf_counter() - started
    print(
        f"\nBimanualSystem.default(): {load:.3f} s (URDFs, per-arm CasADi functions, IK); "
        f"system CasADi functions: {build:.3f} s; "
        f"motion function {functions.motion.n_instructions()} instructions"
    )
    worst_pdd = worst_palm = 0.0
    for p, pd, tau in random_states(100):
        pdd_full, palm_full = full_coordinate_solve(system, p, pd, tau)
        worst_pdd = max(worst_pdd, np.abs(system.forward_dynamics(p, pd, tau) - pdd_full).max())
        forces = system.contact_forces(p, pd, tau)
        palm = np.array(list(forces.columns().values()))
        worst_palm = max(worst_palm, np.abs(palm - palm_full).max())
    print(
        f"reduced dynamics vs full-coordinate KKT solve: pdd {worst_pdd:.1e}, palm forces {worst_palm:.1e}"
    )
    p, pd, tau = next(random_states(1))
    calls = 2000
    started = time.perf_counter()
    for _ in range(calls):
        system.forward_dynamics(p, pd, tau)
    numeric = (time.perf_counter() - started) / calls
    started = time.perf_counter()
    for _ in range(calls):
        functions.motion(p, pd, tau)
    casadi_call = (time.perf_counter() - started) / calls
    mapped = functions.motion.map(1000)
    P, PD, TAU = (np.tile(v[:, None], (1, 1000)) for v in (p, pd, tau))
    started = time.perf_counter()
    for _ in range(20):
        mapped(P, PD, TAU)
    per_instant = (time.perf_counter() - started) / 20 / 1000
    print(
        f"forward_dynamics (checked numeric API): {1e6 * numeric:.1f} us/call; CasADi function: "
        f"{1e6 * casadi_call:.1f} us/call; mapped over 1000 instants: {1e6 * per_instant:.2f} us/instant"
    )


if __name__ == "__main__":
    main()
