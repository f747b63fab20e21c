"""The paper's analysis of recorded trials (section 2), one call for a batch.

Per trial: low-pass filter (encoder angles, or the pose, and the sensor readings), the handle
pose by forward kinematics, velocities by the five-point stencil, the significant components
(non-zero prescribed amplitude, from the motion's targets; or, without a motion, a measured
amplitude above a threshold), onset and offset of each at 5 % of its peak speed (linear
interpolation between samples; the motion's onset is the earliest, its offset the latest),
normalised time, amplitude (eq. 2) and velocity (eq. 5) resampled to a fixed number of points,
the signed radius of curvature and the maximum perpendicular deviation of the path from onset
to offset, the normalised peak velocity, and the interaction force. Across trials: means and standard
deviations, and a per-subject table in the shape of the paper's Table 1.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..json_text import json_text
from ..path_metrics import (
    max_perpendicular_deviation,
    normalized_amplitude,
    signed_radius_of_curvature,
)
from ..path_metrics import significant_components as prescribed_components
from ..task import target_pose
from .analysis_options import AnalysisOptions, options_dict
from .signals import five_point_derivative, low_pass
from .trials import Manipulandum, Trial, TrialError, palm_forces

COMPONENTS = ("x", "y", "phi")


@dataclass
class TrialResult:
    """The measures of one trial (times in s, lengths in m)."""

    file: str
    subject: str
    significant: list[str]
    onsets: dict[str, float]
    offsets: dict[str, float]
    onset: float
    offset: float
    radius_of_curvature: float | None
    path_deviation_max: float
    normalized_peak_velocity: float
    fint_peak: float | None
    normalized_time: np.ndarray
    normalized_path: np.ndarray  # (points, 2): x, y resampled on normalised time
    normalized_velocity: dict[str, np.ndarray]
    normalized_forces: dict[str, np.ndarray]
    t: np.ndarray
    pose: np.ndarray  # filtered [m, m, rad]
    velocity: np.ndarray  # five-point derivative of the filtered pose
    acceleration: np.ndarray  # five-point derivative of the velocity
    motion: str | None = None  # "A-B" when known
    manipulandum: Manipulandum | None = None  # the kinematics that made the poses
    normalized_amplitude: dict[str, np.ndarray] = field(default_factory=dict)  # eq. 2

    @property
    def name(self) -> str:
        """The file name without its folder."""
        return Path(self.file).name

    @property
    def duration(self) -> float:
        return self.offset - self.onset

    # the trial's kinematics under the names of a trajectory, so that
    # ``bimanual.distribute(system, result)`` takes a trial as it takes a Solution
    @property
    def p(self) -> np.ndarray:
        return self.pose

    @property
    def pd(self) -> np.ndarray:
        return self.velocity

    @property
    def pdd(self) -> np.ndarray:
        return self.acceleration

    def row(self) -> dict[str, Any]:
        return {
            "file": self.file,
            "subject": self.subject,
            "motion": self.motion,
            "trial": self.name,
            "onset_s": self.onset,
            "offset_s": self.offset,
            "duration_s": self.duration,
            "significant": "+".join(self.significant),
            "radius_of_curvature_m": self.radius_of_curvature,
            "path_deviation_max_m": self.path_deviation_max,
            "normalized_peak_velocity": self.normalized_peak_velocity,
            "fint_peak_N": self.fint_peak,
        }


def crossing_times(t: np.ndarray, speed: np.ndarray, threshold: float) -> tuple[float, float]:
    """Times where ``speed`` rises above and falls below ``threshold * peak`` around its peak."""
    peak = int(np.argmax(speed))
    level = threshold * speed[peak]
    below = np.flatnonzero(speed[:peak] < level)
    if below.size:
        i = below[-1]
        onset = t[i] + (level - speed[i]) / (speed[i + 1] - speed[i]) * (t[i + 1] - t[i])
    else:
        onset = t[0]
    after = np.flatnonzero(speed[peak:] < level)
    if after.size:
        i = peak + after[0]
        offset = t[i - 1] + (speed[i - 1] - level) / (speed[i - 1] - speed[i]) * (t[i] - t[i - 1])
    else:
        offset = t[-1]
    return float(onset), float(offset)


def significant_components(
    trial: Trial, pose: np.ndarray, motion: str | None, options: AnalysisOptions
) -> list[int]:
    """Components with a non-zero prescribed amplitude (or a large measured one)."""
    if motion:
        start, goal = (target_pose(k, options.targets) for k in motion.split("-"))
        chosen = prescribed_components(start, goal)
    else:
        amplitude = np.abs(pose[-1] - pose[0])
        chosen = [j for j in range(3) if amplitude[j] > options.amplitude_threshold[j]]
    if not chosen:
        raise TrialError(
            f"{trial.file}: no significant motion (no component moves beyond its threshold)"
        )
    return chosen


def analyze_trial(
    trial: Trial, motion: str | None = None, options: AnalysisOptions | None = None
) -> TrialResult:
    """Every measure of one trial (see the module docstring).

    ``motion`` defaults to the trial's own (``trial.motion``). Encoder angles are filtered and
    turned into poses by the trial's manipulandum, the one that read them.
    """
    options = options or AnalysisOptions()
    motion = motion or trial.motion
    rate = trial.rate_hz
    dt = 1.0 / rate
    filtering = dict(
        rate_hz=rate,
        cutoff_hz=options.cutoff_hz,
        order=options.order,
        zero_phase=options.zero_phase,
    )
    manipulandum = None
    if trial.encoders is not None:
        manipulandum = trial.manipulandum or Manipulandum()
        pose = manipulandum.pose(low_pass(trial.encoders, **filtering))
    else:
        pose = low_pass(trial.pose, **filtering)
    velocity = five_point_derivative(pose, dt)
    chosen = significant_components(trial, pose, motion, options)
    onsets, offsets = {}, {}
    for j in chosen:
        onsets[COMPONENTS[j]], offsets[COMPONENTS[j]] = crossing_times(
            trial.t, np.abs(velocity[:, j]), options.threshold
        )
    t0, tf = min(onsets.values()), max(offsets.values())
    tau = np.linspace(0.0, 1.0, options.points)
    times = t0 + tau * (tf - t0)
    at = lambda values: np.interp(times, trial.t, values)  # noqa: E731
    start, end = (
        np.array([at(pose[:, j])[0] for j in range(3)]),
        np.array([at(pose[:, j])[-1] for j in range(3)]),
    )
    normalized_velocity, amplitudes = {}, {}
    for j in chosen:
        amplitude = end[j] - start[j]
        if abs(amplitude) < 1e-9:
            raise TrialError(
                f"{trial.file}: component {COMPONENTS[j]} does not move between onset and offset"
            )
        normalized_velocity[COMPONENTS[j]] = at(velocity[:, j]) * (tf - t0) / amplitude
        amplitudes[COMPONENTS[j]] = normalized_amplitude(at(pose[:, j]), start[j], end[j])
    inside = (trial.t >= t0) & (trial.t <= tf)
    path = np.vstack([start[:2], pose[inside, :2], end[:2]])
    forces, fint_peak = {}, None
    if trial.sensors is not None:
        filtered = {side: low_pass(values, **filtering) for side, values in trial.sensors.items()}
        palm = palm_forces(filtered, pose, options.handle)
        forces = {name: at(values) for name, values in palm.items()}
        fint_peak = float(np.max(palm["fint"][inside])) if inside.any() else None
    return TrialResult(
        file=trial.file,
        subject=trial.subject,
        significant=[COMPONENTS[j] for j in chosen],
        onsets=onsets,
        offsets=offsets,
        onset=t0,
        offset=tf,
        radius_of_curvature=signed_radius_of_curvature(path),
        path_deviation_max=max_perpendicular_deviation(path),
        normalized_peak_velocity=max(
            float(np.max(np.abs(v))) for v in normalized_velocity.values()
        ),
        fint_peak=fint_peak,
        normalized_time=tau,
        normalized_path=np.column_stack([at(pose[:, 0]), at(pose[:, 1])]),
        normalized_velocity=normalized_velocity,
        normalized_forces=forces,
        t=trial.t,
        pose=pose,
        velocity=velocity,
        acceleration=five_point_derivative(velocity, dt),
        motion=motion,
        manipulandum=manipulandum,
        normalized_amplitude=amplitudes,
    )


def mean_sd(values: list[float | None]) -> dict[str, float | None]:
    """Mean, sample SD (``ddof=1``) and count of the values that exist (``None`` and NaN
    left out); the SD of a single value is ``None``, not 0."""
    numbers = np.array([v for v in values if v is not None], dtype=float)
    numbers = numbers[np.isfinite(numbers)]
    if numbers.size == 0:
        return {"mean": None, "sd": None, "n": 0}
    sd = float(np.std(numbers, ddof=1)) if numbers.size > 1 else None
    return {"mean": float(np.mean(numbers)), "sd": sd, "n": int(numbers.size)}


def _mean_and_sd(stack: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """Mean and sample SD along the trials (axis 0); no SD (``None``) for one trial."""
    return stack.mean(axis=0), (stack.std(axis=0, ddof=1) if len(stack) > 1 else None)


def copy_manipulanda(trials: list[TrialResult], out_dir: Path) -> list[str]:
    """Copy the URDF of every manipulandum that made the trials' poses into ``out_dir``
    (``manipulandum.urdf``, then ``manipulandum-2.urdf`` ... if trials used different ones);
    without encoder trials, the shipped one, which `read_trial` would use. Returns the names."""
    sources: list[Path] = []
    for trial in trials:
        if trial.manipulandum is not None:
            source = Path(trial.manipulandum.urdf).resolve()
            if source not in sources:
                sources.append(source)
    if not sources:
        sources = [Path(Manipulandum().urdf)]
    names = []
    for k, source in enumerate(sources):
        name = "manipulandum.urdf" if k == 0 else f"manipulandum-{k + 1}.urdf"
        shutil.copyfile(source, out_dir / name)
        names.append(name)
    return names


@dataclass
class AnalysisResult:
    """Per-trial and across-trial results of a batch."""

    trials: list[TrialResult]
    rejected: list[dict[str, str]]
    motion: str | None
    options: AnalysisOptions

    @property
    def table(self) -> list[dict[str, Any]]:
        """One row per trial (the columns of ``trials.csv``)."""
        return [trial.row() for trial in self.trials]

    @property
    def normalized_time(self) -> np.ndarray:
        return np.linspace(0.0, 1.0, self.options.points)

    def _stack(self, get) -> np.ndarray:
        return np.array([get(trial) for trial in self.trials])

    @property
    def mean_path(self) -> np.ndarray:
        return self._stack(lambda r: r.normalized_path).mean(axis=0)

    @property
    def sd_path(self) -> np.ndarray | None:
        """SD of the paths across trials at each normalised time; ``None`` for one trial."""
        return _mean_and_sd(self._stack(lambda r: r.normalized_path))[1]

    def _check_one_motion(self) -> None:
        kinds = {(r.motion, tuple(r.significant)) for r in self.trials}
        if len({k[1] for k in kinds}) > 1:
            shown = "; ".join(
                f"{motion or 'no motion'}: {'+'.join(names)}" for motion, names in sorted(kinds)
            )
            raise InputError(
                "the trials have different significant components and cannot be averaged "
                f"together ({shown}); analyse them as a session "
                "(bimanual.experiment.load_session) to group them by subject and motion"
            )

    @property
    def normalized_velocity(self) -> dict[str, tuple[np.ndarray, np.ndarray | None]]:
        """Mean and SD (``None`` for one trial) of each significant component's normalised
        velocity profile; trials whose significant components differ are refused."""
        self._check_one_motion()
        names = self.trials[0].significant if self.trials else []
        return {
            name: _mean_and_sd(self._stack(lambda r, name=name: r.normalized_velocity[name]))
            for name in names
        }

    def force_profiles(self) -> dict[str, tuple[np.ndarray, np.ndarray | None]]:
        with_forces = [r for r in self.trials if r.normalized_forces]
        out = {}
        for name in ("fint", "fn_left", "fn_right"):
            if with_forces:
                stack = np.array([r.normalized_forces[name] for r in with_forces])
                out[name] = _mean_and_sd(stack)
        return out

    def curvature_table(self) -> dict[str, dict[str, dict[str, float | None]]]:
        """Radius of curvature by subject and motion, mean and SD (the shape of Table 1)."""
        table: dict[str, dict[str, list]] = {}
        for r in self.trials:
            table.setdefault(r.motion or self.motion or "all", {}).setdefault(r.subject, []).append(
                r.radius_of_curvature
            )
        return {m: {s: mean_sd(v) for s, v in row.items()} for m, row in table.items()}

    def summary(self) -> dict[str, Any]:
        measures = {
            key: mean_sd([row[key] for row in self.table])
            for key in (
                "radius_of_curvature_m",
                "duration_s",
                "normalized_peak_velocity",
                "path_deviation_max_m",
                "fint_peak_N",
            )
        }
        options = options_dict(self.options)
        return {
            "trials": len(self.trials),
            "rejected": self.rejected,
            "motion": self.motion,
            **measures,
            "curvature_table": self.curvature_table(),
            "options": options,
        }

    def save(self, out_dir: str | Path) -> Path:
        """``trials.csv``, ``summary.json`` (options and handle included) and the manipulandum
        URDF that turned encoder angles into poses (the figures: `bimanual.figures.save`,
        `bimanual.experiment.figures.analysis_figures`)."""
        import csv

        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        columns = list(self.table[0]) if self.table else ["file"]
        with (out_dir / "trials.csv").open("w", newline="") as stream:
            writer = csv.DictWriter(stream, fieldnames=columns)
            writer.writeheader()
            for row in self.table:
                writer.writerow({k: ("" if v is None else v) for k, v in row.items()})
        (out_dir / "summary.json").write_text(json_text(self.summary()))  # NaN as null
        copy_manipulanda(self.trials, out_dir)  # the kinematics used
        return out_dir
