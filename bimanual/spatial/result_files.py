"""The files of a 3-D result folder, and reading one back.

A folder holds ``solution.csv`` (time, the handle's coordinates [m, rad], joints [rad or m],
torques [N m] and palm wrench components [N, N m] by node), ``nodes.npz`` (states, controls,
corner forces and end wrenches, to reload the solution exactly), ``summary.json`` (status,
solver figures, checks, options) and ``system.json`` (`SpatialSystem.describe`).

The functions take the solution (a `SpatialSolution`) as their first argument.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np

from ..checks import checks_from_summary
from ..errors import InputError
from ..json_text import json_text
from ..readers import read_json_object, read_npz
from ..task import Task
from .contact_frames import SIDES
from .system import SpatialSystem


def summary(solution) -> dict[str, Any]:
    """The ``summary.json`` dictionary."""
    return {
        "status": solution.status,
        "message": solution.message,
        "kind": "spatial",
        "object_motion": solution.system.motion.name,
        "task": solution.task.to_dict(),
        "objective": solution.objective,
        "iterations": solution.iterations,
        "solver_status": solution.solver_status,
        "build_time_s": solution.build_time,
        "solve_time_s": solution.solve_time,
        "check_time_s": solution.check_time,
        "nodes": solution.nodes,
        "joints": {side: solution.system.arms[side].joint_names for side in SIDES},
        "fint_max_N": float(solution.fint.max()),
        "checks": {name: vars(check) for name, check in solution.checks.items()},
        "options": solution.options,
    }


def columns(solution) -> dict[str, np.ndarray]:
    """``solution.csv`` columns: time, pose, joints, torques and palm wrench components."""
    out = {"t": solution.t}
    for j, name in enumerate(solution.system.motion.coordinates):
        out[name] = solution.p[:, j]
    for side in SIDES:
        for j, joint in enumerate(solution.system.arms[side].joint_names):
            out[f"q_{side}_{joint}"] = solution.q[side][:, j]
            out[f"tau_{side}_{joint}"] = solution.tau[side][:, j]
        for key, values in solution.palm_components(side).items():
            out[f"{key}_{side}"] = values
    out["fint"] = solution.fint
    return out


def result_files(solution) -> dict[str, str | bytes]:
    """``solution.csv``, ``nodes.npz``, ``summary.json``, ``system.json`` as
    ``{file name: content}``."""
    table_columns = solution.columns()
    names = list(table_columns)
    rows = np.column_stack([table_columns[n] for n in names])
    table = io.StringIO()
    np.savetxt(table, rows, delimiter=",", header=",".join(names), comments="")
    nodes = io.BytesIO()
    np.savez(
        nodes,
        states=solution.state_matrix().T,
        controls=np.hstack([solution.taudot["left"], solution.taudot["right"]]).T,
        corners=solution.corner_forces.T,
        wrench_start=solution.wrenches_at_ends[0],
        wrench_goal=solution.wrenches_at_ends[1],
    )
    return {
        "solution.csv": table.getvalue(),
        "nodes.npz": nodes.getvalue(),
        "summary.json": json_text(solution.summary()),
        "system.json": json_text(solution.system.describe()),
    }


def load_result(solution_class, result_dir: str | Path):
    """A ``solution_class`` (`SpatialSolution`) read from a result folder: the system rebuilt
    from ``system.json``, the nodes from ``nodes.npz``, status, checks and solver figures from
    ``summary.json`` (the checks are not re-run). A missing file or a state size that does not
    match the system is an `InputError`."""
    result_dir = Path(result_dir)
    for name in ("system.json", "summary.json", "nodes.npz"):
        if not (result_dir / name).is_file():
            raise InputError(
                f"{result_dir}: {name} not found (not a result folder of bimanual solve --robot)"
            )
    system = SpatialSystem.from_description(
        read_json_object(result_dir / "system.json", "system.json file"), result_dir
    )
    recorded = read_json_object(result_dir / "summary.json", "summary.json file")
    nodes = read_npz(result_dir / "nodes.npz", ("states", "controls", "corners"))
    states = nodes["states"]
    if states.shape[0] != system.nx:
        raise InputError(
            f"{result_dir}: nodes.npz holds {states.shape[0]} states per node, the system "
            f"of system.json has {system.nx}"
        )
    solution = solution_class.from_nodes(
        system,
        Task(**recorded["task"]),
        states,
        nodes["controls"],
        nodes["corners"],
        objective=recorded["objective"],
        iterations=recorded["iterations"],
        solver_status=recorded["solver_status"],
        build_time=recorded["build_time_s"],
        solve_time=recorded["solve_time_s"],
        options=recorded["options"],
        wrenches_at_ends=(nodes["wrench_start"], nodes["wrench_goal"]),
    )
    solution.status, solution.message = recorded["status"], recorded["message"]
    solution.check_time = recorded.get("check_time_s", 0.0)
    solution.checks = checks_from_summary(recorded.get("checks", {}))
    return solution
