"""A motion task: the state at both ends (pose, velocity, acceleration, internal forces), duration.

Targets 1-4 come from ``models/targets.toml`` (world frame, see the docs' concepts/model page):
1 near the body and 4 far from it form the sagittal pair, 2 left of 3 the frontal pair.

Each end carries the three internal conditions ``fint`` (squeeze), ``shear`` and ``twist``, each
given or free (``None``: the optimal control chooses it). With the pose, velocity and
acceleration, the given ones fix the end torques (inverse dynamics). The internal twist must be
given at one end at least: for arms whose joint axes are all vertical, a constant twist adds the
same constant to every revolute joint's torque at every instant, which changes neither the motion
nor a torque-change cost, so with the twist free at both ends the optimum would not be unique.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError
from .path_metrics import minimum_jerk
from .targets import TargetSet, resolve_targets, shipped_targets

INTERNAL = ("fint", "shear", "twist")
ZERO3 = (0.0, 0.0, 0.0)
END_DERIVATIVES = ("start_velocity", "goal_velocity", "start_acceleration", "goal_acceleration")


def target_set() -> dict[str, Any]:
    """The shipped target set: ``{"targets": {id: pose}, "duration_s": ..., ...}``."""
    return shipped_targets().as_dict()


def target_pose(target: int | str, targets: TargetSet | str | Path | None = None) -> np.ndarray:
    """Pose ``[x, y, phi]`` of a target of ``targets`` (default the shipped set); an unknown
    id is an `InputError`."""
    return resolve_targets(targets).pose(target)


def _pose(values, name: str) -> tuple[float, float, float]:
    """``values`` as three floats: a sequence of three real numbers (no bools, no nesting)."""
    try:
        raw = np.asarray(values)
    except (TypeError, ValueError):
        raw = np.asarray(None)
    if raw.shape != (3,) or raw.dtype.kind not in "iuf":
        raise InputError(
            f"{name} must be three finite numbers x, y, phi (a sequence of 3); got {values!r}"
        )
    array = raw.astype(float)
    if not np.all(np.isfinite(array)):
        raise InputError(
            f"{name} must be three finite numbers x, y, phi; got {list(np.ravel(values))}"
        )
    return tuple(float(v) for v in array)


class DefaultFint(tuple):
    """The end squeezes a task takes when none is given (the toolkit's 10 N at both ends,
    ``interaction_force_N`` of ``models/targets.toml``): a grip model other than Coulomb
    replaces them by the least it admits at rest (`Task.with_default_fint`)."""

    __slots__ = ()


DEFAULT_FINT = DefaultFint((10.0, 10.0))


def _end_pair(value, key: str) -> tuple[float | None, float | None]:
    """``value`` as a (start, end) pair of floats or ``None`` (free)."""
    if value is None or _is_real(value) or isinstance(value, str):
        value = (value, value)
    try:
        pair = tuple(value)
    except TypeError:
        raise InputError(f"{key} must be one or two values (start, end), got {value!r}") from None
    if len(pair) != 2:
        raise InputError(f"{key} must be one or two values (start, end), got {value!r}")
    out: list[float | None] = []
    for v in pair:
        if v is None or (isinstance(v, str) and v.strip().lower() == "free"):
            out.append(None)
            continue
        if not _is_real(v):  # a number as text ("10") is misuse, not a number
            raise InputError(f"{key} must be numbers or free (None), got {value!r}")
        number = float(v)
        if not math.isfinite(number):
            raise InputError(f"{key} must be finite numbers or free (None), got {value!r}")
        out.append(number)
    return out[0], out[1]


def _is_real(value: Any) -> bool:
    """A real number, NumPy scalars included (not a bool)."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


@dataclass(frozen=True)
class Task:
    """Move the object from ``start`` to ``goal`` in ``duration`` seconds.

    Attributes:
        start: pose ``[x, y, phi]`` at the start [m, m, rad].
        goal: pose at the end.
        duration: movement time [s].
        fint: interaction force ``fn_left + fn_right`` at the start and at the end [N];
            ``None`` at an end leaves it free.
        shear: internal shear ``ft_left - ft_right`` at the start and end [N] (or ``None``).
        twist: internal twist ``mz_left - mz_right`` at the start and end [N m] (``None`` at one
            end at most: see the module docstring).
        name: label of the motion (``"1-3"``).
        start_velocity: ``pd`` at the start [m/s, m/s, rad/s] (default rest).
        goal_velocity: ``pd`` at the end.
        start_acceleration: ``pdd`` at the start [m/s^2, m/s^2, rad/s^2] (default zero).
        goal_acceleration: ``pdd`` at the end.

    Examples:
        >>> import bimanual as bm
        >>> task = bm.Task.parse_motion("1-3", duration=1.2)  # between the shipped targets 1 and 3
        >>> task.start, task.goal, task.duration
        ((0.0, 0.35, 0.0), (0.1, 0.45, 0.0), 1.2)
        >>> bm.Task.between_targets(1, 3, fint=(None, 10.0)).free_conditions
        ['fint at the start']
    """

    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    duration: float = 1.0
    fint: tuple[float | None, float | None] = DEFAULT_FINT
    shear: tuple[float | None, float | None] = (0.0, 0.0)
    twist: tuple[float | None, float | None] = (0.0, 0.0)
    name: str = field(default="motion")
    start_velocity: tuple[float, float, float] = ZERO3
    goal_velocity: tuple[float, float, float] = ZERO3
    start_acceleration: tuple[float, float, float] = ZERO3
    goal_acceleration: tuple[float, float, float] = ZERO3

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", _pose(self.start, "start"))
        object.__setattr__(self, "goal", _pose(self.goal, "goal"))
        for key in END_DERIVATIVES:
            object.__setattr__(self, key, _pose(getattr(self, key), key))
        if not (_is_real(self.duration) and math.isfinite(self.duration) and self.duration > 0):
            raise InputError(
                f"duration must be a positive number of seconds, got {self.duration!r}"
            )
        object.__setattr__(self, "duration", float(self.duration))
        default_fint = isinstance(self.fint, DefaultFint)
        for key in INTERNAL:
            object.__setattr__(self, key, _end_pair(getattr(self, key), key))
        if default_fint:  # not given: kept marked, for the grip models (`with_default_fint`)
            object.__setattr__(self, "fint", DefaultFint(self.fint))
        if any(v is not None and v < 0 for v in self.fint):
            raise InputError(f"fint must be >= 0 N (the palms can only push), got {self.fint}")
        if self.twist == (None, None):
            raise InputError(
                "twist is free at both ends, which leaves the optimum non-unique (a constant "
                "internal twist changes the torques but neither the motion nor the cost); "
                "give it at one end at least"
            )

    @classmethod
    def between_targets(
        cls,
        start: int | str,
        goal: int | str,
        duration: float | None = None,
        targets: TargetSet | str | Path | None = None,
        **kwargs: Any,
    ) -> Task:
        """The motion between two targets, e.g. ``Task.between_targets(1, 3)``: of the shipped
        set, or of ``targets`` (a `bimanual.targets.TargetSet` or a target file), whose
        ``duration_s`` and ``interaction_force_N`` are the defaults."""
        defaults = resolve_targets(targets)
        if str(start) == str(goal):
            raise InputError(f"start and goal are the same target {start!r}")
        kwargs.setdefault("fint", DefaultFint((defaults.interaction_force_N,) * 2))
        return cls(
            start=defaults.pose(start),
            goal=defaults.pose(goal),
            duration=defaults.duration_s if duration is None else duration,
            name=f"{start}-{goal}",
            **kwargs,
        )

    @classmethod
    def parse_motion(cls, motion: str, **kwargs: Any) -> Task:
        """``"1-3"`` to the task between targets 1 and 3 (``targets=`` another set, as
        `between_targets`)."""
        if not isinstance(motion, str):
            raise InputError(f"motion must be a string START-GOAL (e.g. '1-3'), got {motion!r}")
        parts = motion.split("-")
        if len(parts) != 2 or not all(parts):
            raise InputError(
                f"motion must look like START-GOAL with target ids (e.g. 1-3), got {motion!r}"
            )
        return cls.between_targets(parts[0], parts[1], **kwargs)

    @classmethod
    def from_trial(
        cls,
        trial: Any,
        fint: str | tuple | float | None = "measured",
        name: str | None = None,
    ) -> Task:
        """The task of a recorded trial: its state at onset and offset, duration offset - onset.

        Args:
            trial: a `bimanual.experiment.TrialResult` (filtered pose, velocity, acceleration;
                the palm forces when the file had sensor columns).
            fint: ``"measured"`` (``fint``, ``shear`` and ``twist`` from the force sensors at
                onset and offset), ``None`` or ``"free"`` (squeeze free; shear and twist measured
                when the trial has forces, else zero), or given values ``(start, end)`` (either
                may be ``None``).
            name: label (default the trial's file name).

        Raises:
            InputError: ``fint="measured"`` for a trial without force columns.
        """
        onset, offset = float(trial.onset), float(trial.offset)
        at = lambda values, time: np.array(  # noqa: E731
            [np.interp(time, trial.t, values[:, j]) for j in range(values.shape[1])]
        )
        forces = getattr(trial, "normalized_forces", None) or {}
        if isinstance(fint, str) and fint == "measured":
            if not forces:
                raise InputError(
                    f"{trial.file}: no force columns (fl_x ... mr_z) to measure the boundary "
                    "interaction force; use fint free or give START,END"
                )
        measured = {}
        if forces:
            ends = (0, -1)
            measured = {
                "fint": tuple(float(forces["fint"][k]) for k in ends),
                "shear": tuple(float(forces["ft_left"][k] - forces["ft_right"][k]) for k in ends),
                "twist": tuple(float(forces["mz_left"][k] - forces["mz_right"][k]) for k in ends),
            }
        if isinstance(fint, str) and fint == "measured":
            internal = measured
        else:
            chosen = (None, None) if fint is None or fint == "free" else fint
            internal = {
                "fint": chosen,
                "shear": measured.get("shear", (0.0, 0.0)),
                "twist": measured.get("twist", (0.0, 0.0)),
            }
        return cls(
            start=at(trial.pose, onset),
            goal=at(trial.pose, offset),
            duration=offset - onset,
            name=name or Path(str(trial.file)).stem,
            start_velocity=at(trial.velocity, onset),
            goal_velocity=at(trial.velocity, offset),
            start_acceleration=at(trial.acceleration, onset),
            goal_acceleration=at(trial.acceleration, offset),
            **internal,
        )

    @property
    def at_rest(self) -> bool:
        """Zero velocity and acceleration at both ends."""
        return all(getattr(self, key) == ZERO3 for key in END_DERIVATIVES)

    def end_state(self, end: int) -> dict[str, Any]:
        """The state of end 0 (start) or 1 (goal): ``pose, velocity, acceleration`` (arrays)
        and ``fint, shear, twist`` (numbers, or ``None`` when free)."""
        where = ("start", "goal")[end]
        return {
            "pose": np.array(getattr(self, where)),
            "velocity": np.array(getattr(self, f"{where}_velocity")),
            "acceleration": np.array(getattr(self, f"{where}_acceleration")),
            **{key: getattr(self, key)[end] for key in INTERNAL},
        }

    @property
    def fint_is_default(self) -> bool:
        """Whether the end squeezes are the default ones (not given)."""
        return isinstance(self.fint, DefaultFint)

    def with_default_fint(self, start: float, goal: float | None = None) -> Task:
        """This task with the squeezes ``start`` and ``goal`` [N] (default ``start``) at its ends
        when its end squeezes were not given (a grip model's least there); else this task."""
        if not self.fint_is_default:
            return self
        return replace(self, fint=(start, start if goal is None else goal))

    @property
    def free_conditions(self) -> list[str]:
        """The free internal conditions, as ``"fint at the start"``, ..."""
        return [
            f"{key} at the {where}"
            for key in INTERNAL
            for value, where in zip(getattr(self, key), ("start", "goal"))
            if value is None
        ]

    def minimum_jerk(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Minimum-jerk pose, velocity and acceleration at ``times``.

        The quintic through both end states (pose, velocity, acceleration), the exact minimiser
        of the integral of the squared jerk with those ends (Flash & Hogan). With ``s = t / T``:
        ``p = p0 + (p1 - p0)(10 s^3 - 15 s^4 + 6 s^5) + T v0 (s - 6 s^3 + 8 s^4 - 3 s^5)
        + T v1 (-4 s^3 + 7 s^4 - 3 s^5) + T^2 a0 (s^2 - 3 s^3 + 3 s^4 - s^5) / 2
        + T^2 a1 (s^3 - 2 s^4 + s^5) / 2``; at rest at both ends, the straight minimum jerk.
        """
        duration = self.duration
        s = np.clip(np.asarray(times, dtype=float) / duration, 0.0, 1.0)[:, None]
        delta = np.array(self.goal) - np.array(self.start)
        shape, rate, curvature = minimum_jerk(s)
        rate, curvature = rate / duration, curvature / duration**2
        pose = np.array(self.start) + delta * shape
        velocity, acceleration = delta * rate, delta * curvature
        if self.at_rest:
            return pose, velocity, acceleration
        # Hermite basis of v0, v1 (times T) and a0, a1 (times T^2): value, d/ds, d2/ds2
        basis = {
            "start_velocity": (
                duration,
                s - 6 * s**3 + 8 * s**4 - 3 * s**5,
                1 - 18 * s**2 + 32 * s**3 - 15 * s**4,
                -36 * s + 96 * s**2 - 60 * s**3,
            ),
            "goal_velocity": (
                duration,
                -4 * s**3 + 7 * s**4 - 3 * s**5,
                -12 * s**2 + 28 * s**3 - 15 * s**4,
                -24 * s + 84 * s**2 - 60 * s**3,
            ),
            "start_acceleration": (
                duration**2 / 2,
                s**2 - 3 * s**3 + 3 * s**4 - s**5,
                2 * s - 9 * s**2 + 12 * s**3 - 5 * s**4,
                2 - 18 * s + 36 * s**2 - 20 * s**3,
            ),
            "goal_acceleration": (
                duration**2 / 2,
                s**3 - 2 * s**4 + s**5,
                3 * s**2 - 8 * s**3 + 5 * s**4,
                6 * s - 24 * s**2 + 20 * s**3,
            ),
        }
        for key, (scale, value, d1, d2) in basis.items():
            end = np.array(getattr(self, key)) * scale
            pose = pose + end * value
            velocity = velocity + end * d1 / duration
            acceleration = acceleration + end * d2 / duration**2
        return pose, velocity, acceleration

    def to_dict(self) -> dict[str, Any]:
        data = asdict(self)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in data.items()}
