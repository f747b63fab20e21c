"""Fit measures of a model's profiles against a trial's (`fit.json`), in NumPy only.

Model minus trial on normalised time (both `bimanual.fit_profiles.Profiles`):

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

from typing import Any

import numpy as np

from .fit_profiles import Profiles


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(values))))


def _correlation(a: np.ndarray, b: np.ndarray) -> float | None:
    if np.std(a) < 1e-12 or np.std(b) < 1e-12:
        return None
    return float(np.corrcoef(a, b)[0, 1])


def fit_metrics(
    model: Profiles, trial: Profiles, group: list[Profiles] | None = None
) -> dict[str, Any]:
    """The fit measures of the module docstring (model against one trial; ``group``: the
    profiles of the trials of the same motion, for ``relative_to_sd``)."""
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
