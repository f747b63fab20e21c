"""The files of a planar `bimanual.solution.Solution`, and reading them back (contracts).

- ``solution.csv``: one row per node, columns `CSV_COLUMNS`: time [s]; pose ``x, y`` [m],
  ``phi`` [rad], its velocity and acceleration [SI]; joint torques ``tau_<arm>_<j>`` [N m], their
  rates ``dtau_<arm>_<j>`` [N m/s] (piecewise constant, the last node repeats the last interval),
  joint angles ``q_<arm>_<j>`` [rad]; the palm forces (`bimanual.contact.PALM_COLUMNS`);
- ``summary.json``: status, timings, the measures of the movement and the checks
  (`bimanual.solution.Solution.summary`);
- ``system.json`` and the URDF copies, so that ``--system DIR/system.json`` reproduces it.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from .checks import checks_from_summary
from .contact import PALM_COLUMNS, ContactForces
from .csv_table import read_csv, write_csv
from .errors import InputError
from .json_text import json_text
from .protocols import stacked
from .readers import read_json
from .system import BimanualSystem
from .task import Task

PlanarSolution = Any
"""A planar `bimanual.solution.Solution` (not imported here: that module imports this one)."""

POSE = ("x", "y", "phi")
CSV_COLUMNS = (
    ["t"]
    + list(POSE)
    + ["vx", "vy", "vphi", "ax", "ay", "aphi"]
    + [f"tau_{s}_{j}" for s in ("left", "right") for j in (1, 2, 3)]
    + [f"dtau_{s}_{j}" for s in ("left", "right") for j in (1, 2, 3)]
    + [f"q_{s}_{j}" for s in ("left", "right") for j in (1, 2, 3)]
    + list(PALM_COLUMNS)
)
BOUNDARY_MOTION = ("start_velocity", "goal_velocity", "start_acceleration", "goal_acceleration")


def solution_table(solution: PlanarSolution) -> np.ndarray:
    """The ``solution.csv`` rows as an array (columns `CSV_COLUMNS`)."""
    palm = np.column_stack([c for c in solution.forces.columns().values()])
    return np.column_stack(
        [
            solution.t,
            solution.p,
            solution.pd,
            solution.pdd,
            stacked(solution.tau),
            stacked(solution.taudot),
            solution.q["left"],
            solution.q["right"],
            palm,
        ]
    )


def write_solution_files(solution: PlanarSolution, folder: str | Path) -> None:
    """Write ``solution.csv``, ``system.json`` with the URDFs and ``summary.json`` into an
    existing ``folder`` (no checks, not atomic)."""
    folder = Path(folder)
    write_csv(folder / "solution.csv", CSV_COLUMNS, solution_table(solution))
    solution.system.save(folder)
    (folder / "summary.json").write_text(json_text(solution.summary()))


def read_solution(cls: type[PlanarSolution], result_dir: str | Path) -> PlanarSolution:
    """A ``cls`` (`bimanual.solution.Solution`) from a result folder (``solution.csv``,
    ``system.json`` and, when present, ``summary.json``); a missing or malformed file is an
    `InputError` naming it."""
    result_dir = Path(result_dir)
    for name in ("solution.csv", "system.json", "summary.json"):
        if not (result_dir / name).is_file():
            raise InputError(
                f"{result_dir}: {name} not found (not a result folder of bimanual solve)"
            )
    system = BimanualSystem.from_json(result_dir / "system.json")
    columns = read_csv(result_dir / "solution.csv", CSV_COLUMNS)
    if len(columns["t"]) < 2:
        raise InputError(
            f"{result_dir / 'solution.csv'}: {len(columns['t'])} rows; a solution has "
            "at least two nodes"
        )
    summary = _read_summary(result_dir / "summary.json")
    t = columns["t"]
    stack = lambda names: np.column_stack([columns[n] for n in names])  # noqa: E731
    joints = lambda prefix, side: stack([f"{prefix}_{side}_{j}" for j in (1, 2, 3)])  # noqa: E731
    palm = np.column_stack([columns[c] for c in PALM_COLUMNS])
    return cls(
        t=t - t[0],
        p=stack(POSE),
        pd=stack(("vx", "vy", "vphi")),
        pdd=stack(("ax", "ay", "aphi")),
        tau={side: joints("tau", side) for side in ("left", "right")},
        taudot={side: joints("dtau", side) for side in ("left", "right")},
        q={side: joints("q", side) for side in ("left", "right")},
        forces=ContactForces.from_columns(palm, system.mu, system.handle.palm_half_width),
        system=system,
        task=_task_of(columns, summary, result_dir.name),
        cost=summary.get("cost", {}),
        solver=summary.get("solver", ""),
        objective=summary.get("objective", math.nan),
        status=summary.get("status", "failed"),
        message=summary.get("message", ""),
        solver_status=summary.get("solver_status", ""),
        iterations=summary.get("iterations", -1),
        options=summary.get("options", {}),
        checks=checks_from_summary(summary.get("checks", {}), str(result_dir / "summary.json")),
    )


def _task_of(columns: dict[str, np.ndarray], summary: dict[str, Any], name: str) -> Task:
    """The task of a saved solution: its ends from the first and last rows, the rest from the
    summary's ``task`` (a summary without one: internal forces from the table, at rest)."""
    t = columns["t"]
    task_info = summary.get("task", {})
    pose = np.column_stack([columns[n] for n in POSE])
    return Task(
        start=pose[0],
        goal=pose[-1],
        duration=float(t[-1] - t[0]),
        fint=tuple(task_info.get("fint", (columns["fint"][0], columns["fint"][-1]))),
        shear=tuple(task_info.get("shear", (0.0, 0.0))),
        twist=tuple(task_info.get("twist", (0.0, 0.0))),
        name=summary.get("motion", name),
        **{key: tuple(task_info.get(key, (0.0, 0.0, 0.0))) for key in BOUNDARY_MOTION},
    )


def _read_summary(path: Path) -> dict[str, Any]:
    """A ``summary.json`` as a dict; malformed JSON or another type is an `InputError`."""
    summary = read_json(path, "summary.json file")
    if not isinstance(summary, dict) or not isinstance(summary.get("task", {}), dict):
        raise InputError(f"{path}: not a summary of bimanual solve (expected a JSON object)")
    return summary
