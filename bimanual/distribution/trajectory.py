"""The trajectory whose instants the force distribution solves: ``t, p, pd, pdd``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import InputError


@dataclass(frozen=True)
class Trajectory:
    """Object kinematics at instants ``t`` [s]: pose, velocity, acceleration (n x 3 each)."""

    t: np.ndarray
    p: np.ndarray
    pd: np.ndarray
    pdd: np.ndarray

    def __post_init__(self) -> None:
        try:
            n = len(self.t)
        except TypeError:
            raise InputError(
                f"trajectory.t must be a sequence of times [s], got {self.t!r}"
            ) from None
        if n < 1:
            raise InputError("the trajectory has no instants")
        for name in ("p", "pd", "pdd"):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != (n, 3):
                raise InputError(f"trajectory.{name} must have shape ({n}, 3), got {value.shape}")
            if not np.all(np.isfinite(value)):
                raise InputError(f"trajectory.{name} contains NaN or infinity")
            object.__setattr__(self, name, value)
        object.__setattr__(self, "t", np.asarray(self.t, dtype=float))


def as_trajectory(source: Any) -> Trajectory:
    """A `Trajectory` from a Solution, a trial's kinematics, a dict or a Trajectory."""
    if isinstance(source, Trajectory):
        return source
    if isinstance(source, dict):
        missing = [k for k in ("t", "p", "pd", "pdd") if k not in source]
        if missing:
            raise InputError(
                f"the trajectory dict has no {', '.join(missing)} (it needs t, p, pd, pdd)"
            )
        return Trajectory(*(source[k] for k in ("t", "p", "pd", "pdd")))
    if all(hasattr(source, k) for k in ("t", "p", "pd", "pdd")):
        return Trajectory(source.t, source.p, source.pd, source.pdd)
    raise InputError("trajectory must be a Solution, a Trajectory or a dict with t, p, pd, pdd")
