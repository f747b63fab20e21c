"""The result of a force distribution: palm forces, torques and the status of every instant, its
summary and its files."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..contact import PALM_COLUMNS, ContactForces
from ..system import BimanualSystem


@dataclass
class Distribution:
    """Per-instant palm forces and joint torques along a trajectory.

    ``status_per_instant`` is ``"solved"``, ``"infeasible"`` or ``"failed"`` (ProxSuite did not
    converge on a feasible instant). ``missing_margin`` [N] is how much the friction facets must
    be relaxed to hold the required forces: 0 where solved, NaN where no margin would do (the
    torque limits, ``fn_min`` or the centre of pressure cannot be met). Forces and torques are
    those of the relaxed problem at an instant missing friction margin, NaN where none exists.
    ``iterations`` counts ProxSuite's iterations at each instant (retries included): about 3 for
    an instant warm started from the one before, about 12 for one started cold.
    """

    t: np.ndarray
    forces: ContactForces
    tau: np.ndarray
    status_per_instant: np.ndarray
    missing_margin: np.ndarray
    objective: str
    facets: int
    solve_time: float
    build_time: float
    equality_residual: np.ndarray
    iterations: np.ndarray
    system: BimanualSystem
    settings: dict[str, Any] = field(default_factory=dict)
    dual_residual: np.ndarray | None = None  # per instant, NaN where not solved
    duality_gap: np.ndarray | None = None

    @property
    def infeasible_instants(self) -> list[dict[str, Any]]:
        """Every instant not solved: its time, status, missing margin (None if none) and cause."""
        rows = []
        for i in np.flatnonzero(self.status_per_instant != "solved"):
            margin = float(self.missing_margin[i])
            if self.status_per_instant[i] == "failed":
                cause = "ProxSuite did not converge on a feasible QP"
            elif math.isnan(margin):
                cause = "torque limits, fn_min or centre of pressure cannot be met, whatever the friction"
            else:
                cause = "friction"
            rows.append(
                {
                    "t": float(self.t[i]),
                    "status": str(self.status_per_instant[i]),
                    "missing_margin_N": None if math.isnan(margin) else margin,
                    "cause": cause,
                }
            )
        return rows

    def summary(self) -> dict[str, Any]:
        solved = self.status_per_instant == "solved"
        forces = self.forces
        margins = np.minimum(forces.friction_margin_left, forces.friction_margin_right)
        qps = len(self.t)
        total = self.solve_time + self.build_time
        return {
            "objective": self.objective,
            "facets": self.facets,
            "qps": qps,
            "infeasible": int(np.sum(self.status_per_instant == "infeasible")),
            "failed": int(np.sum(self.status_per_instant == "failed")),
            "infeasible_instants": self.infeasible_instants,
            "build_time_s": self.build_time,
            "solve_time_s": self.solve_time,
            "qps_per_s": qps / total if total > 0 else None,
            "max_equality_residual_N": float(np.max(self.equality_residual[solved], initial=0.0)),
            "max_dual_residual": _largest(self.dual_residual, solved),
            "max_duality_gap": _largest(self.duality_gap, solved),
            "min_friction_margin_N": float(np.min(margins[solved])) if solved.any() else None,
            "min_cop_margin_Nm": float(
                np.min(np.minimum(forces.cop_margin_left, forces.cop_margin_right)[solved])
            )
            if solved.any()
            else None,
            "fint_N": {  # over the solved instants
                "min": float(np.min(forces.fint[solved])) if solved.any() else None,
                "max": float(np.max(forces.fint[solved])) if solved.any() else None,
            },
            "proxsuite_iterations": {
                "mean": float(np.mean(self.iterations)),
                "max": int(np.max(self.iterations)),
            },
            "settings": self.settings,
        }

    def save(self, out_dir: str | Path) -> Path:
        """Write ``distribution.csv`` and ``dist_summary.json`` (and ``system.json`` if absent).

        ``out_dir`` is a new folder or one the toolkit wrote (a solve's result folder, say); the
        files are written all or none (`bimanual.output.write_files`), so a failure leaves the
        earlier files as they were.
        """
        from ..json_text import json_text
        from ..output import check_output_dir, write_files
        from ..solution import csv_text

        out_dir = check_output_dir(out_dir, "--out", replace=False)
        columns = (
            ["t"]
            + list(PALM_COLUMNS)
            + [f"tau_{s}_{j}" for s in ("left", "right") for j in (1, 2, 3)]
        )
        columns.append("missing_margin_N")
        palm = np.column_stack(list(self.forces.columns().values()))
        table = np.column_stack([self.t, palm, self.tau, self.missing_margin])
        files = {
            "distribution.csv": csv_text(
                columns, table, extra={"status": list(self.status_per_instant)}
            ),
            "dist_summary.json": json_text(self.summary()),
        }
        if not (out_dir / "system.json").exists():
            files.update(self.system.files())
        write_files(out_dir, files)
        return out_dir


def _largest(values: np.ndarray | None, solved: np.ndarray) -> float | None:
    if values is None or not solved.any():
        return None
    return float(np.max(values[solved]))
