"""Model against recording: predict a recorded trial from its own boundary state, measure the fit.

The prediction of a trial (paper section 4.2) is the optimal control solved with the trial's state
at its onset and offset (`Task.from_trial`) and lasting exactly that interval (`predict_trial`),
refused when that state cannot be measured or its grip lies outside a friction cone
(`check_recording`, `check_boundary_grip`). Model and trial are then measured by one pipeline on
the trial's interval (`bimanual.fit_profiles`), and compared on normalised time by the fit
measures of `bimanual.fit_metrics` (``path_rmse_m``, ``velocity_rmse_mps``, ``vaf``, peak speed
and time errors, internal-force errors, ``fit_error``, ``relative_to_sd``), written to
``fit.json`` by `TrialFit`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InfeasibleProblemError, InputError
from .experiment.analysis import TrialResult
from .experiment.trials import TrialError
from .fit_metrics import fit_metrics
from .fit_profiles import (
    FORCE_NAMES,  # noqa: F401 (re-exported: the force profiles compared)
    Profiles,
    interval_profiles,  # noqa: F401 (re-exported)
    model_profiles,
    trial_profiles,
)
from .json_text import jsonable
from .solution import Solution
from .system import BimanualSystem
from .task import Task

# -- checks of a recording ---------------------------------------------------------------------


def check_recording(trial: TrialResult) -> None:
    """Refuse a trial whose boundary state cannot be measured (`TrialError`, exit status 2).

    The start state needs rest before the onset: a component whose speed is already above the
    threshold at the first sample never crosses it; the same at the end.
    """
    t0, t1 = float(trial.t[0]), float(trial.t[-1])
    for name in trial.significant:
        if trial.onsets[name] <= t0:
            raise TrialError(
                f"{trial.file}: the speed of {name} never crosses the onset threshold (5 % of its "
                "peak) before its peak: the trial is moving at its first sample, so there is no "
                "rest to measure the start state"
            )
        if trial.offsets[name] >= t1:
            raise TrialError(
                f"{trial.file}: the speed of {name} never falls below the offset threshold (5 % of "
                "its peak) after its peak: the trial is still moving at its last sample, so the "
                "end state cannot be measured"
            )


def check_boundary_grip(system: BimanualSystem, task: Task, trial: TrialResult) -> None:
    """A measured boundary grip outside a friction cone is an `InfeasibleProblemError` naming the
    sample (exit status 3)."""
    for k, (where, time) in enumerate((("onset", trial.onset), ("offset", trial.offset))):
        end = task.end_state(k)
        if any(end[key] is None for key in ("fint", "shear", "twist")):
            continue
        tau = system.grip(
            end["pose"],
            end["velocity"],
            end["acceleration"],
            end["fint"],
            end["shear"],
            end["twist"],
        )
        forces = system.contact_forces(end["pose"], end["velocity"], tau)
        if forces.min_friction_margin < 0:
            sample = int(np.argmin(np.abs(trial.t - time)))
            raise InfeasibleProblemError(
                f"{trial.file}: friction constraint: the measured grip at the {where} (sample "
                f"{sample}, t = {time:.3f} s; fint = {end['fint']:.2f} N) is outside the friction "
                f"cone with mu = {system.mu:g} (by {-forces.min_friction_margin:.3g} N)"
            )


# -- prediction --------------------------------------------------------------------------------


@dataclass
class TrialFit:
    """A trial, the model's prediction from its boundary state, and the fit measures."""

    trial: TrialResult
    task: Task
    solution: Solution
    model: Profiles
    observed: Profiles
    metrics: dict[str, Any]
    cost: dict[str, float]
    group: list[Profiles] = field(default_factory=list)
    info: dict[str, Any] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        """The ``fit.json`` dictionary."""
        return jsonable(
            {
                "trial": self.trial.file,
                "cost": self.cost,
                "status": self.solution.status,
                "message": self.solution.message,
                **self.metrics,
                "trials_in_group": len(self.group),
                "task": self.task.to_dict(),
                **self.info,
            }
        )

    def save(self, out_dir: str | Path) -> Path:
        """The prediction's files as `Solution.save` writes them, plus ``fit.json`` (the
        figures, as paper Figs. 13-14: `bimanual.figures.save`, `bimanual.fit_figures.plot_fit`)."""
        out_dir = self.solution.save(out_dir)
        (out_dir / "fit.json").write_text(json.dumps(self.summary(), indent=2) + "\n")
        return out_dir


def substeps_for(durations, nodes: int) -> int:
    """RK4 steps per interval for the longest duration (one NLP for every trial)."""
    from .options import default_substeps

    return default_substeps(max(durations), nodes)


def predict_trial(
    system: BimanualSystem,
    trial: TrialResult,
    cost: str | dict[str, float] = "torque_change",
    fint: str | tuple | float | None = "auto",
    group: list[TrialResult] | None = None,
    nodes: int = 100,
    warm_start: Solution | None = None,
    **options: Any,
) -> TrialFit:
    """Predict ``trial`` from its own boundary state and compare (paper section 4.2).

    Args:
        system: the arms and the object.
        trial: a `bimanual.experiment.TrialResult`.
        cost: the model's cost (see `bimanual.solve`).
        fint: ``"measured"`` (from the force sensors; the default ``"auto"`` when the trial has
            them), ``"free"`` / ``None`` (chosen by the model; ``"auto"`` without sensors), or
            given ``(start, end)``.
        group: trials of the same motion, for the across-trial SD (the trial may be among them).
        nodes: shooting intervals.
        warm_start: a previous solution to start from.
        options: `bimanual.OcpOptions` fields.

    Raises:
        TrialError: the trial starts or ends moving (no rest to measure its boundary state), or
            ``fint="measured"`` without force columns.
        InfeasibleProblemError: the measured boundary grip is outside a friction cone.

    Examples:
        >>> import bimanual as bm
        >>> system = bm.BimanualSystem.default()
        >>> result = bm.experiment.analyze(bm.experiment.load_trials("session/S1/*.csv"), "1-3")
        >>> fit = bm.predict_trial(system, result.trials[0], group=result.trials, nodes=20,
        ...                        compile=False)
        >>> fit.solution.status
        'solved'
    """
    from .models import model_of
    from .ocp import solve

    if model_of(system).name != "planar":
        raise InputError(
            f"predict_trial is not supported by the {model_of(system).name} model: it solves "
            "tasks at rest with given internal forces only, and a recorded trial's boundary "
            "state (its velocities and measured grip at onset and offset) needs the planar model"
        )
    check_recording(trial)
    if fint == "auto":
        fint = "measured" if trial.normalized_forces else "free"
    task = Task.from_trial(trial, fint=fint)
    check_boundary_grip(system, task, trial)
    options.setdefault("substeps", substeps_for([task.duration], nodes))
    solution = solve(system, task, cost=cost, nodes=nodes, warm_start=warm_start, **options)
    return compare_trial(solution, trial, group)


def compare_trial(
    solution: Solution, trial: TrialResult, group: list[TrialResult] | None = None
) -> TrialFit:
    """The fit of a solution (solved on the trial's interval) to the trial."""
    observed = trial_profiles(trial)
    group_profiles = [trial_profiles(g) for g in (group or [])]
    model = model_profiles(solution, trial)
    metrics = fit_metrics(model, observed, group_profiles)
    return TrialFit(
        trial,
        solution.task,
        solution,
        model,
        observed,
        metrics,
        dict(solution.cost),
        group_profiles,
    )
