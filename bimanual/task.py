"""A motion task: start and goal pose, duration, and the internal force at both ends.

Targets 1-4 come from ``models/targets.toml`` (world frame, see DESIGN.md): 1 = (0, 0.55) and
4 = (0, 0.35) form the sagittal pair, 2 = (-0.10, 0.45) and 3 = (0.10, 0.45) the frontal pair.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import asdict, dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np

from .errors import InputError
from .path_metrics import minimum_jerk
from .resources import model_path, read_toml


@lru_cache(maxsize=1)
def target_set() -> dict[str, Any]:
    """The shipped target set: ``{"targets": {id: pose}, "duration_s": ..., ...}``."""
    table = read_toml(model_path("targets.toml"))
    targets = {
        str(k): tuple(float(v) for v in entry["pose"]) for k, entry in table["targets"].items()
    }
    return {
        "targets": targets,
        "duration_s": float(table["duration_s"]),
        "interaction_force_N": float(table["interaction_force_N"]),
    }


def target_pose(target: int | str) -> np.ndarray:
    """Pose ``[x, y, phi]`` of a shipped target; an unknown id is an `InputError`."""
    targets = target_set()["targets"]
    key = str(target)
    if key not in targets:
        raise InputError(f"unknown target {key!r}; known targets: {', '.join(sorted(targets))}")
    return np.array(targets[key])


def _pose(values, name: str) -> tuple[float, float, float]:
    try:
        if isinstance(values, (str, bytes)):
            raise TypeError
        array = np.asarray(values, dtype=float).ravel()
    except (TypeError, ValueError):
        raise InputError(f"{name} must be three finite numbers x, y, phi; got {values!r}") from None
    if array.size != 3 or not np.all(np.isfinite(array)):
        raise InputError(
            f"{name} must be three finite numbers x, y, phi; got {list(np.ravel(values))}"
        )
    return tuple(float(v) for v in array)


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
        fint: interaction force ``fn_left + fn_right`` at the start and at the end [N].
        shear: internal shear ``ft_left - ft_right`` at the start and end [N].
        twist: internal twist ``mz_left - mz_right`` at the start and end [N m].
        name: label of the motion (``"1-3"``).
    """

    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    duration: float = 1.0
    fint: tuple[float, float] = (10.0, 10.0)
    shear: tuple[float, float] = (0.0, 0.0)
    twist: tuple[float, float] = (0.0, 0.0)
    name: str = field(default="motion")

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", _pose(self.start, "start"))
        object.__setattr__(self, "goal", _pose(self.goal, "goal"))
        if not (_is_real(self.duration) and math.isfinite(self.duration) and self.duration > 0):
            raise InputError(
                f"duration must be a positive number of seconds, got {self.duration!r}"
            )
        object.__setattr__(self, "duration", float(self.duration))
        for key in ("fint", "shear", "twist"):
            pair = getattr(self, key)
            if _is_real(pair):
                pair = (float(pair), float(pair))
            try:
                if isinstance(pair, (str, bytes)) or not all(_is_real(v) for v in pair):
                    raise TypeError
                pair = tuple(float(v) for v in pair)
            except TypeError:
                raise InputError(
                    f"{key} must be one or two finite numbers (start, end), got {pair!r}"
                ) from None
            if len(pair) != 2 or not all(math.isfinite(v) for v in pair):
                raise InputError(
                    f"{key} must be one or two finite numbers (start, end), got {pair!r}"
                )
            object.__setattr__(self, key, pair)
        if min(self.fint) < 0:
            raise InputError(f"fint must be >= 0 N (the palms can only push), got {self.fint}")

    @classmethod
    def between_targets(
        cls, start: int | str, goal: int | str, duration: float | None = None, **kwargs: Any
    ) -> Task:
        """The motion between two shipped targets, e.g. ``Task.between_targets(1, 3)``."""
        defaults = target_set()
        if str(start) == str(goal):
            raise InputError(f"start and goal are the same target {start!r}")
        kwargs.setdefault("fint", defaults["interaction_force_N"])
        return cls(
            start=target_pose(start),
            goal=target_pose(goal),
            duration=defaults["duration_s"] if duration is None else duration,
            name=f"{start}-{goal}",
            **kwargs,
        )

    @classmethod
    def parse_motion(cls, motion: str, **kwargs: Any) -> Task:
        """``"1-3"`` to the task between targets 1 and 3."""
        parts = motion.split("-")
        if len(parts) != 2 or not all(parts):
            raise InputError(
                f"motion must look like START-GOAL with target ids (e.g. 1-3), got {motion!r}"
            )
        return cls.between_targets(parts[0], parts[1], **kwargs)

    def minimum_jerk(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Minimum-jerk pose, velocity and acceleration at ``times`` (straight line, rest to rest).

        ``p(s) = start + (goal - start)(10 s^3 - 15 s^4 + 6 s^5)``, ``s = t / duration``.
        """
        s = np.clip(np.asarray(times, dtype=float) / self.duration, 0.0, 1.0)[:, None]
        delta = np.array(self.goal) - np.array(self.start)
        shape, rate, curvature = minimum_jerk(s)
        rate, curvature = rate / self.duration, curvature / self.duration**2
        return np.array(self.start) + delta * shape, delta * rate, delta * curvature

    def to_dict(self) -> dict[str, Any]:
        data = asdict(self)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in data.items()}
