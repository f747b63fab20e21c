"""Synthetic trials: a model prediction turned into the recordings a real experiment would give.

Noise model (every draw from one seeded ``numpy.random.Generator``), for trial ``k``:

- movement time ``T_k = T (1 + e_T)``, ``e_T ~ N(0, duration_sd)``, clipped to [0.7 T, 1.3 T];
- the model's pose between its nodes: the cubic Hermite spline through the nodes' poses and
  velocities;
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

Departures from the model (`Bend`), applied before the noise, so that the recordings hold what no
model of the toolkit produces:

- **timing skew**: the model is played on a warped time ``w(s) = s**alpha``,
  ``alpha = 1 / (1 + skew)``, ``-0.5 < skew <= 0.5``; a positive skew brings the velocity peak
  early. On a minimum-jerk model the peak lies at
  ``s* = ((3 alpha - 1) / (5 alpha - 1)) ** (1 / alpha)`` of the movement time (0.5 without
  skew), and speed and acceleration stay finite (``alpha >= 2/3``);
- **bowed path**: the model's path is replaced by the arc of the circle of signed radius
  ``radius_m`` through its start and goal (counter-clockwise positive seen from above, as the
  toolkit's curvature: a positive radius bows to the right of the direction of travel), keeping
  the model's progress along the chord; ``|radius_m|`` must be at least half the chord;
- **speed- or acceleration-dependent grip**: the interaction force becomes
  ``fint(t) = f0 + k |v(t)|`` (``grip_on="speed"``, ``k`` in N s/m) or ``f0 + k |a(t)|``
  (``"acceleration"``, N s^2/m), with ``|v|``, ``|a|`` the handle's translational speed and
  acceleration in the trial (before noise) and ``f0`` the model's interaction force at the start
  unless given; the change is shared equally by the two palms' normal forces, so the net force
  on the handle stays the model's.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from ..choices import KINEMATICS
from ..contact import PALM_SIGN, contact_point_in_object
from ..errors import InputError
from ..json_text import json_text
from ..path_metrics import minimum_jerk
from .trials import SENSOR_COLUMNS, Manipulandum

GRIP_ON = ("speed", "acceleration")


@dataclass(frozen=True)
class Bend:
    """How synthetic trials depart from the model (see the module docstring).

    Attributes:
        skew: timing skew, ``-0.5 < skew <= 0.5`` (0: the model's timing; > 0: early peak).
        radius_m: signed radius of the bowed path [m], or ``None`` for the model's path.
        grip_gain: ``k`` of ``fint = f0 + k |v|`` [N s/m] or ``f0 + k |a|`` [N s^2/m]; 0: the
            model's interaction force.
        grip_on: ``"speed"`` or ``"acceleration"``.
        grip_base_N: ``f0`` [N]; ``None``: the model's interaction force at the start.
    """

    skew: float = 0.0
    radius_m: float | None = None
    grip_gain: float = 0.0
    grip_on: Literal["speed", "acceleration"] = "speed"
    grip_base_N: float | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.skew) and -0.5 < self.skew <= 0.5):
            raise InputError(f"skew must lie in (-0.5, 0.5], got {self.skew}")
        if self.radius_m is not None and not (math.isfinite(self.radius_m) and self.radius_m):
            raise InputError(f"radius must be a non-zero finite number of m, got {self.radius_m}")
        if not (math.isfinite(self.grip_gain) and self.grip_gain >= 0):
            raise InputError(f"grip gain must be a non-negative number, got {self.grip_gain}")
        if self.grip_on not in GRIP_ON:
            raise InputError(f"grip_on must be one of {GRIP_ON}, got {self.grip_on!r}")
        if self.grip_base_N is not None and not (
            math.isfinite(self.grip_base_N) and self.grip_base_N >= 0
        ):
            raise InputError(
                f"grip base force must be a non-negative number of N, got {self.grip_base_N}"
            )

    @property
    def alpha(self) -> float:
        """Exponent of the time warp ``w(s) = s**alpha``."""
        return 1.0 / (1.0 + self.skew)

    def peak_time_minimum_jerk(self) -> float:
        """Normalised time of the speed peak of a skewed minimum-jerk movement (closed form)."""
        a = self.alpha
        return ((3 * a - 1) / (5 * a - 1)) ** (1 / a)


def bow_path(points: np.ndarray, start: np.ndarray, goal: np.ndarray, radius: float) -> np.ndarray:
    """Points (n x 2) moved onto the arc of signed ``radius`` [m] through ``start`` and ``goal``,
    each keeping its projection on the chord (counter-clockwise positive: the centre lies left
    of the direction of travel, the arc bows to its right)."""
    start, goal = np.asarray(start, float)[:2], np.asarray(goal, float)[:2]
    chord = goal - start
    length = float(np.linalg.norm(chord))
    if length == 0:
        raise InputError("a bowed path needs a start and a goal apart")
    if abs(radius) < length / 2:
        raise InputError(
            f"radius {radius:+g} m is smaller than half the chord ({length / 2:.3g} m) of the motion"
        )
    along = chord / length
    left = np.array([-along[1], along[0]])
    progress = (np.asarray(points, float)[:, :2] - start) @ along
    u = np.clip(progress - length / 2, -abs(radius), abs(radius))
    height = np.sqrt(radius**2 - u**2) - math.sqrt(radius**2 - length**2 / 4)
    return start + progress[:, None] * along - math.copysign(1.0, radius) * height[:, None] * left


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
    bend: Bend | None = None,
) -> list[Path]:
    """Write ``trials`` CSV files made from a model `Solution`, departing from it by ``bend``.

    Files are ``out_dir/trial_001.csv`` ...; ``out_dir/truth.json`` records every draw and the
    bend, and ``out_dir/system.json`` (with the URDF copies) the system that made the prediction.

    Examples:
        >>> import bimanual as bm
        >>> system = bm.BimanualSystem.default()
        >>> solution = bm.solve(system, bm.Task.parse_motion("1-3"), nodes=20, compile=False)
        >>> files = bm.experiment.simulate_trials(solution, "session/S1", trials=3, seed=1)
        >>> [path.name for path in files]
        ['trial_001.csv', 'trial_002.csv', 'trial_003.csv']
    """
    if kinematics not in KINEMATICS:
        raise InputError(f"kinematics must be one of {KINEMATICS}, got {kinematics!r}")
    if not isinstance(trials, int) or trials < 1:
        raise InputError(f"trials must be a positive integer, got {trials!r}")
    noise = noise or NoiseModel()
    bend = bend or Bend()
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed must be an integer >= 0, got {seed!r}")
    rng = np.random.default_rng(seed)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    manipulandum = Manipulandum()
    start = np.array(solution.task.start)
    s_model = solution.t / solution.t[-1]
    palm = solution.forces.columns()
    f0 = float(palm["fint"][0]) if bend.grip_base_N is None else bend.grip_base_N
    # the model's pose over normalised time, C1 between nodes (its velocity as the slopes), so
    # that the trial's speed and acceleration are the model's, not kinks of a linear interpolation
    model_path = CubicHermiteSpline(s_model, solution.p, solution.pd * solution.t[-1], axis=0)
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
        s = np.clip((t - rest_before) / duration, 0.0, 1.0) ** bend.alpha
        model = model_path(s)
        if bend.radius_m is not None:
            model[:, :2] = bow_path(model, solution.p[0], solution.p[-1], bend.radius_m)
        pose = start + amplitude * (model - start) + _minimum_jerk(s)[:, None] * endpoint
        forces = {name: np.interp(s, s_model, values) for name, values in palm.items()}
        if bend.grip_gain:
            velocity = np.gradient(pose[:, :2], t, axis=0)
            signal = velocity if bend.grip_on == "speed" else np.gradient(velocity, t, axis=0)
            change = f0 + bend.grip_gain * np.linalg.norm(signal, axis=1) - forces["fint"]
            forces["fn_left"] = forces["fn_left"] + change / 2
            forces["fn_right"] = forces["fn_right"] + change / 2
            forces["fint"] = forces["fint"] + change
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
                "bend": asdict(bend),
                "trials": truth,
            }
        )
    )
    return paths
