"""A movement on its own interval, measured the same way for the model and the recording.

Model and trial go through **one** pipeline (`interval_profiles`): the model is resampled at the
trial's sample times inside the interval (cubic Hermite from the nodes' pose, velocity and
acceleration, `model_profiles`), and both are cut at the trial's onset and offset (5 % of each
component's peak speed), resampled on normalised time ``tau = (t - onset) / (offset - onset)``
(paper eq. 1), normalised in amplitude (eq. 2, ``(p - p_onset) / (p_offset - p_onset)``) and
velocity (eq. 5, ``v (offset - onset) / amplitude``), and their path's signed radius of
curvature [m] is the least-squares circle through the samples from onset to offset.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from .experiment.analysis import COMPONENTS, TrialResult
from .path_metrics import (
    max_perpendicular_deviation,
    normalized_amplitude,
    normalized_velocity,
    signed_radius_of_curvature,
)

if TYPE_CHECKING:
    from .solution import Solution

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
