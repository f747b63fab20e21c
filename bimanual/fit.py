"""Model against recording: predict a recorded trial from its own boundary state, measure the fit.

The prediction of a trial (paper section 4.2) is the optimal control solved with the trial's state
at its onset and offset (`Task.from_trial`) and lasting exactly that interval. Model and trial then
go through **one** pipeline (`interval_profiles`): the model is resampled at the trial's sample
times inside the interval (cubic Hermite from the nodes' pose, velocity and acceleration), and both
are cut at the trial's onset and offset (5 % of each component's peak speed), resampled on
normalised time (eq. 1), normalised in amplitude (eq. 2) and velocity (eq. 5), and their path's
signed radius of curvature is the least-squares circle through the samples from onset to offset.

Fit measures (`fit.json`), model minus trial on normalised time:

- ``path_rmse_m``: RMS of the distance between the two paths [m];
- ``velocity_rmse_mps``: RMS velocity error per component and overall (``|v_model - v_trial|``);
- ``vaf``: variance accounted for per component, ``1 - sum (v_t - v_m)^2 / sum (v_t - mean v_t)^2``;
- ``peak_speed_error``: ``(peak_model - peak_trial) / peak_trial``; ``peak_time_error_s``;
- ``fint_rmse_N``, ``fint_range_ratio`` (model's range of ``fint`` over the trial's), and
  ``fint_speed_correlation`` (Pearson correlation of ``fint`` and speed, model and trial), where
  the trial has forces;
- ``fit_error``: the scalar that `bimanual.identify` minimises,
  ``velocity_rmse / peak speed + path_rmse / path length`` (+ ``fint_rmse / mean fint`` with forces);
- ``relative_to_sd``: with several trials of the motion, each error over the trial-to-trial SD of
  the same quantity (RMS over normalised time of the across-trial SD for profiles).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from .errors import InfeasibleProblemError, InputError
from .experiment.analysis import COMPONENTS, TrialResult
from .experiment.trials import TrialError
from .path_metrics import (
    max_perpendicular_deviation,
    normalized_amplitude,
    normalized_velocity,
    signed_radius_of_curvature,
)
from .solution import Solution, _jsonable
from .system import BimanualSystem
from .task import Task

FORCE_NAMES = ("fint", "fn_left", "fn_right")


@dataclass
class Profiles:
    """One movement on its interval, as the analysis pipeline measures it (model or trial).

    ``t`` are sample times [s] from ``onset`` to ``offset`` (both included); profiles on
    normalised time have ``points`` samples.
    """

    t: np.ndarray
    pose: np.ndarray
    velocity: np.ndarray
    onset: float
    offset: float
    significant: list[str]
    normalized_time: np.ndarray
    path: np.ndarray  # (points, 2) x, y [m]
    velocity_profile: np.ndarray  # (points, 3) [m/s, m/s, rad/s]
    normalized_amplitude: dict[str, np.ndarray]  # eq. 2
    normalized_velocity: dict[str, np.ndarray]  # eq. 5
    forces: dict[str, np.ndarray]  # fint, fn_left, fn_right on normalised time [N]
    radius_of_curvature: float | None
    path_deviation_max: float
    peak_speed: float
    peak_time: float  # from onset [s]

    @property
    def duration(self) -> float:
        return self.offset - self.onset

    @property
    def speed(self) -> np.ndarray:
        """Planar speed on normalised time [m/s]."""
        return np.hypot(self.velocity_profile[:, 0], self.velocity_profile[:, 1])

    @property
    def path_length(self) -> float:
        return float(np.sum(np.linalg.norm(np.diff(self.path, axis=0), axis=1)))


def interval_profiles(
    t: np.ndarray,
    pose: np.ndarray,
    velocity: np.ndarray,
    onset: float,
    offset: float,
    significant: list[str],
    points: int = 101,
    forces: dict[str, np.ndarray] | None = None,
    forces_on_normalized_time: dict[str, np.ndarray] | None = None,
) -> Profiles:
    """The measures of a movement sampled at ``t`` between ``onset`` and ``offset``.

    The same resampling as `bimanual.experiment.analyze_trial` (linear interpolation at
    ``onset + tau (offset - onset)``), the same curvature and deviation code, eq. 2 and eq. 5.
    ``forces`` are sampled at ``t``; ``forces_on_normalized_time`` are already resampled.
    """
    tau = np.linspace(0.0, 1.0, points)
    times = onset + tau * (offset - onset)
    at = lambda values: np.interp(times, t, values)  # noqa: E731
    on_grid = np.column_stack([at(pose[:, j]) for j in range(3)])
    velocity_grid = np.column_stack([at(velocity[:, j]) for j in range(3)])
    start, end = on_grid[0], on_grid[-1]
    amplitude, normalized = {}, {}
    for name in significant:
        j = COMPONENTS.index(name)
        amplitude[name] = normalized_amplitude(on_grid[:, j], start[j], end[j])
        normalized[name] = normalized_velocity(
            velocity_grid[:, j], offset - onset, end[j] - start[j]
        )
    inside = (t > onset) & (t < offset)
    path = np.vstack([start[:2], pose[inside, :2], end[:2]])
    sample_times = np.r_[onset, t[inside], offset]
    sample_velocity = np.vstack([velocity_grid[0], velocity[inside], velocity_grid[-1]])
    speed = np.hypot(sample_velocity[:, 0], sample_velocity[:, 1])
    peak = int(np.argmax(speed))
    grid_forces = dict(forces_on_normalized_time or {})
    for name, values in (forces or {}).items():
        grid_forces[name] = at(values)
    return Profiles(
        t=sample_times,
        pose=np.vstack([start, pose[inside], end]),
        velocity=sample_velocity,
        onset=onset,
        offset=offset,
        significant=list(significant),
        normalized_time=tau,
        path=on_grid[:, :2],
        velocity_profile=velocity_grid,
        normalized_amplitude=amplitude,
        normalized_velocity=normalized,
        forces={k: v for k, v in grid_forces.items() if k in FORCE_NAMES},
        radius_of_curvature=signed_radius_of_curvature(path),
        path_deviation_max=max_perpendicular_deviation(path),
        peak_speed=float(speed[peak]),
        peak_time=float(sample_times[peak] - onset),
    )


def trial_profiles(trial: TrialResult) -> Profiles:
    """The trial's measures on its own interval (its filtered signals, its onset and offset)."""
    points = len(trial.normalized_time)
    return interval_profiles(
        trial.t,
        trial.pose,
        trial.velocity,
        trial.onset,
        trial.offset,
        trial.significant,
        points,
        forces_on_normalized_time=trial.normalized_forces or None,
    )


def model_profiles(solution: Solution, trial: TrialResult) -> Profiles:
    """The model's measures on the trial's interval, resampled at the trial's sample times."""
    onset, offset = trial.onset, trial.offset
    inside = (trial.t > onset) & (trial.t < offset)
    local = np.clip(np.r_[0.0, trial.t[inside] - onset, offset - onset], 0.0, solution.t[-1])
    pose = CubicHermiteSpline(solution.t, solution.p, solution.pd)(local)
    velocity = CubicHermiteSpline(solution.t, solution.pd, solution.pdd)(local)
    columns = solution.forces.columns()
    forces = {name: np.interp(local, solution.t, columns[name]) for name in FORCE_NAMES}
    return interval_profiles(
        np.r_[onset, trial.t[inside], offset],
        pose,
        velocity,
        onset,
        offset,
        trial.significant,
        len(trial.normalized_time),
        forces=forces,
    )


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(values))))


def _correlation(a: np.ndarray, b: np.ndarray) -> float | None:
    if np.std(a) < 1e-12 or np.std(b) < 1e-12:
        return None
    return float(np.corrcoef(a, b)[0, 1])


def fit_metrics(
    model: Profiles, trial: Profiles, group: list[Profiles] | None = None
) -> dict[str, Any]:
    """The fit measures of the module docstring (model against one trial)."""
    path_error = np.linalg.norm(model.path - trial.path, axis=1)
    velocity_error = model.velocity_profile - trial.velocity_profile
    metrics: dict[str, Any] = {
        "path_rmse_m": _rms(path_error),
        "velocity_rmse_mps": {
            "x": _rms(velocity_error[:, 0]),
            "y": _rms(velocity_error[:, 1]),
            "overall": _rms(np.hypot(velocity_error[:, 0], velocity_error[:, 1])),
        },
        "vaf": {},
        "peak_speed_mps": {"model": model.peak_speed, "trial": trial.peak_speed},
        "peak_speed_error": (model.peak_speed - trial.peak_speed) / trial.peak_speed,
        "peak_speed_error_mps": model.peak_speed - trial.peak_speed,
        "peak_time_error_s": model.peak_time - trial.peak_time,
        "radius_of_curvature_m": {
            "model": model.radius_of_curvature,
            "trial": trial.radius_of_curvature,
        },
        "path_deviation_max_m": {
            "model": model.path_deviation_max,
            "trial": trial.path_deviation_max,
        },
        "normalized_peak_velocity": {
            "model": max(float(np.max(np.abs(v))) for v in model.normalized_velocity.values()),
            "trial": max(float(np.max(np.abs(v))) for v in trial.normalized_velocity.values()),
        },
        "duration_s": trial.duration,
    }
    for j, name in enumerate(("x", "y")):
        spread = np.sum((trial.velocity_profile[:, j] - trial.velocity_profile[:, j].mean()) ** 2)
        if spread > 1e-12 * len(trial.velocity_profile):
            metrics["vaf"][name] = float(1 - np.sum(velocity_error[:, j] ** 2) / spread)
    fit_error = metrics["velocity_rmse_mps"]["overall"] / trial.peak_speed + metrics[
        "path_rmse_m"
    ] / max(trial.path_length, 1e-9)
    if "fint" in trial.forces and "fint" in model.forces:
        fint_model, fint_trial = model.forces["fint"], trial.forces["fint"]
        trial_range = float(np.ptp(fint_trial))
        metrics.update(
            {
                "fint_rmse_N": _rms(fint_model - fint_trial),
                "fint_range_N": {"model": float(np.ptp(fint_model)), "trial": trial_range},
                "fint_range_ratio": float(np.ptp(fint_model)) / trial_range
                if trial_range > 0
                else None,
                "fint_speed_correlation": {
                    "model": _correlation(fint_model, model.speed),
                    "trial": _correlation(fint_trial, trial.speed),
                },
            }
        )
        fit_error += metrics["fint_rmse_N"] / max(float(np.mean(fint_trial)), 1e-9)
    metrics["fit_error"] = float(fit_error)
    if group and len(group) > 1:
        metrics["relative_to_sd"], metrics["trial_sd"] = _relative_to_sd(metrics, group)
    return metrics


def _relative_to_sd(metrics: dict[str, Any], group: list[Profiles]):
    """Each error over the trial-to-trial SD of the same quantity."""
    paths = np.array([g.path for g in group])
    velocities = np.array([g.velocity_profile[:, :2] for g in group])
    sd = {
        "path_m": _rms(np.sqrt(paths.var(axis=0, ddof=1).sum(axis=1))),
        "velocity_mps": _rms(np.sqrt(velocities.var(axis=0, ddof=1).sum(axis=1))),
        "peak_speed_mps": float(np.std([g.peak_speed for g in group], ddof=1)),
        "peak_time_s": float(np.std([g.peak_time for g in group], ddof=1)),
    }
    with_forces = [g for g in group if "fint" in g.forces]
    if len(with_forces) > 1:
        fints = np.array([g.forces["fint"] for g in with_forces])
        sd["fint_N"] = _rms(fints.std(axis=0, ddof=1))
    ratio = lambda value, spread: abs(value) / spread if spread > 0 else None  # noqa: E731
    relative = {
        "path_rmse": ratio(metrics["path_rmse_m"], sd["path_m"]),
        "velocity_rmse": ratio(metrics["velocity_rmse_mps"]["overall"], sd["velocity_mps"]),
        "peak_speed_error": ratio(metrics["peak_speed_error_mps"], sd["peak_speed_mps"]),
        "peak_time_error": ratio(metrics["peak_time_error_s"], sd["peak_time_s"]),
    }
    if "fint_N" in sd and "fint_rmse_N" in metrics:
        relative["fint_rmse"] = ratio(metrics["fint_rmse_N"], sd["fint_N"])
    return relative, sd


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
        return _jsonable(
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
