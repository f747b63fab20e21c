"""Synthetic trials: a model prediction turned into the recordings a real experiment would give.

Noise model (every draw from one seeded ``numpy.random.Generator``), for trial ``k``:

- movement time ``T_k = T (1 + e_T)``, ``e_T ~ N(0, duration_sd)``, clipped to [0.7 T, 1.3 T];
- amplitude ``a_k ~ N(1, amplitude_sd)``, scaling the model's displacement from the start:
  ``p_k(s) = p_0 + a_k (p_model(s) - p_0) + m(s) (bias + d_k)``, where ``m(s)`` is the
  minimum-jerk shape, ``bias`` a systematic endpoint error [m] shared by all trials and
  ``d_k ~ N(0, endpoint_sd)`` per axis;
- rest before and after the movement, uniform in ``rest_s`` [s] each;
- sampling at ``rate_hz`` (200 Hz as in the paper);
- kinematics as encoder angles quantised to ``encoder_resolution_rad`` (a 14-bit encoder by
  default), or as the pose with Gaussian noise ``pose_noise`` (m, m, rad);
- sensor readings: the model's palm forces at the same normalised time (the end values during
  rest) with Gaussian noise ``force_noise_N`` on forces and ``moment_noise_Nm`` on moments.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..choices import KINEMATICS
from ..contact import PALM_SIGN, contact_point_in_object
from ..errors import InputError
from ..output import json_text
from ..path_metrics import minimum_jerk
from .trials import SENSOR_COLUMNS, Manipulandum


@dataclass(frozen=True)
class NoiseModel:
    """Variability and sensor noise of synthetic trials (see the module docstring)."""

    duration_sd: float = 0.08
    amplitude_sd: float = 0.04
    endpoint_bias_m: tuple[float, float] = (0.004, -0.003)
    endpoint_sd_m: float = 0.003
    rest_s: tuple[float, float] = (0.3, 0.6)
    rate_hz: float = 200.0
    encoder_resolution_rad: float = 2 * math.pi / 2**14
    pose_noise: tuple[float, float, float] = (1e-4, 1e-4, 5e-4)
    force_noise_N: float = 0.05
    moment_noise_Nm: float = 0.002


def _minimum_jerk(s: np.ndarray) -> np.ndarray:
    return minimum_jerk(s)[0]


def _sensor_readings(forces: dict[str, np.ndarray], handle) -> dict[str, np.ndarray]:
    """Sensor-frame readings that `palm_forces` inverts."""
    out = {}
    for side, origin in (("left", handle.sensor_left), ("right", handle.sensor_right)):
        sign = PALM_SIGN[side]  # sensor axes = palm axes (contact.py)
        contact = contact_point_in_object(side, handle.width)
        offset = np.asarray(origin) - contact
        fn, ft, fz, mz = (forces[f"{k}_{side}"] for k in ("fn", "ft", "fz", "mz"))
        fx_obj, fy_obj = sign * fn, ft
        moment = mz - (offset[0] * fy_obj - offset[1] * fx_obj)
        zero = np.zeros_like(fn)
        out[side] = np.column_stack([fn, sign * ft, fz, zero, zero, moment])
    return out


def simulate_trials(
    solution,
    out_dir: str | Path,
    trials: int = 10,
    seed: int = 0,
    noise: NoiseModel | None = None,
    kinematics: str = "encoders",
) -> list[Path]:
    """Write ``trials`` CSV files made from a model `Solution`.

    Files are ``out_dir/trial_001.csv`` ...; ``out_dir/truth.json`` records every draw, and
    ``out_dir/system.json`` (with the URDF copies) the system that made the prediction.
    """
    if kinematics not in KINEMATICS:
        raise InputError(f"kinematics must be one of {KINEMATICS}, got {kinematics!r}")
    if not isinstance(trials, int) or trials < 1:
        raise InputError(f"trials must be a positive integer, got {trials!r}")
    noise = noise or NoiseModel()
    rng = np.random.default_rng(seed)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    manipulandum = Manipulandum()
    start = np.array(solution.task.start)
    s_model = solution.t / solution.t[-1]
    palm = solution.forces.columns()
    truth, paths = [], []
    for k in range(trials):
        duration = solution.task.duration * float(
            np.clip(1 + rng.normal(0, noise.duration_sd), 0.7, 1.3)
        )
        amplitude = float(rng.normal(1.0, noise.amplitude_sd))
        endpoint = np.r_[
            np.asarray(noise.endpoint_bias_m) + rng.normal(0, noise.endpoint_sd_m, 2), 0.0
        ]
        rest_before, rest_after = rng.uniform(*noise.rest_s, size=2)
        t = np.arange(0.0, rest_before + duration + rest_after, 1.0 / noise.rate_hz)
        s = np.clip((t - rest_before) / duration, 0.0, 1.0)
        model = np.column_stack([np.interp(s, s_model, solution.p[:, j]) for j in range(3)])
        pose = start + amplitude * (model - start) + _minimum_jerk(s)[:, None] * endpoint
        forces = {name: np.interp(s, s_model, values) for name, values in palm.items()}
        readings = _sensor_readings(forces, solution.system.handle)
        columns = {"t": t}
        if kinematics == "encoders":
            encoders = manipulandum.encoders(pose)
            encoders = (
                np.round(encoders / noise.encoder_resolution_rad) * noise.encoder_resolution_rad
            )
            columns.update({f"q{j + 1}": encoders[:, j] for j in range(3)})
        else:
            noisy = pose + rng.normal(0, 1, pose.shape) * np.asarray(noise.pose_noise)
            columns.update({name: noisy[:, j] for j, name in enumerate(("x", "y", "phi"))})
        for side in ("left", "right"):
            scale = np.r_[[noise.force_noise_N] * 3, [noise.moment_noise_Nm] * 3]
            noisy = readings[side] + rng.normal(0, 1, readings[side].shape) * scale
            columns.update({name: noisy[:, j] for j, name in enumerate(SENSOR_COLUMNS[side])})
        path = out_dir / f"trial_{k + 1:03d}.csv"
        header = list(columns)
        table = np.column_stack([columns[c] for c in header])
        np.savetxt(path, table, delimiter=",", header=",".join(header), comments="", fmt="%.10g")
        paths.append(path)
        truth.append(
            {
                "file": path.name,
                "duration_s": duration,
                "amplitude": amplitude,
                "endpoint_offset_m": endpoint[:2].tolist(),
                "movement_onset_s": float(rest_before),
                "movement_offset_s": float(rest_before + duration),
            }
        )
    solution.system.save(out_dir)
    (out_dir / "truth.json").write_text(
        json_text(
            {
                "motion": solution.task.name,
                "seed": seed,
                "kinematics": kinematics,
                "noise": asdict(noise),
                "trials": truth,
            }
        )
    )
    return paths
