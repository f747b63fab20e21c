"""What every system and every solution of the toolkit offers, whichever model made it.

The planar `bimanual.system.BimanualSystem` and the 3-D `bimanual.spatial.SpatialSystem`
implement `System`; the planar `bimanual.solution.Solution` and the 3-D
`bimanual.spatial.SpatialSolution` implement `Result`. Code above the models (the entry points
of `bimanual.api`, the command line, sweeps) relies on these members only, and asks
`bimanual.models` for the rest. ``tests/test_protocols.py`` holds both models to them.

Per-arm quantities are mappings from ``"left"`` / ``"right"`` to arrays whose rows are the
nodes: `Result.joint_positions` and `Result.joint_torques`.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from .checks import Check

SIDES = ("left", "right")


@runtime_checkable
class System(Protocol):
    """Two arms, the handle, friction and gravity, of one model."""

    model: ClassVar[str]
    """The key of the system's model in `bimanual.models.MODELS`."""
    mu: float
    gravity: float
    weight_share: float

    @property
    def weight(self) -> float:
        """The handle's weight ``m g`` [N]."""
        ...

    def describe(self) -> dict[str, Any]:
        """The ``system.json`` dictionary, whose ``kind`` names the model."""
        ...


@runtime_checkable
class Result(Protocol):
    """A solved (or attempted) movement at the ``N + 1`` nodes, with its checks."""

    status: str
    """``"solved"``, ``"failed"`` or ``"infeasible"``."""
    message: str
    checks: Mapping[str, Check]
    t: np.ndarray
    p: np.ndarray
    objective: float
    iterations: int

    @property
    def nodes(self) -> int: ...

    @property
    def joint_positions(self) -> Mapping[str, np.ndarray]:
        """Each arm's joint positions by node [rad or m]."""
        ...

    @property
    def joint_torques(self) -> Mapping[str, np.ndarray]:
        """Each arm's joint torques by node [N m or N]."""
        ...

    def failed_checks(self) -> list[Check]: ...

    def summary(self) -> dict[str, Any]: ...

    def save(self, out_dir: str | Path) -> Path: ...

    def write_into(self, folder: str | Path) -> None:
        """Write the result's files into an existing folder (the command line's temporary one)."""
        ...


class PerArmQuantities:
    """`Result.joint_positions` and `Result.joint_torques` from a result's ``q`` and ``tau``
    mappings (a base class of both models' solutions)."""

    q: dict[str, np.ndarray]
    tau: dict[str, np.ndarray]

    @property
    def joint_positions(self) -> dict[str, np.ndarray]:
        return self.q

    @property
    def joint_torques(self) -> dict[str, np.ndarray]:
        return self.tau


def stacked(per_arm: Mapping[str, np.ndarray]) -> np.ndarray:
    """The left arm's columns, then the right arm's: ``(nodes, n_left + n_right)``."""
    return np.hstack([per_arm[side] for side in SIDES])
