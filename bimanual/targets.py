"""Target sets: the named poses that motions ``"A-B"`` run between (``models/targets.toml``).

A target file is TOML (the format of the shipped ``models/targets.toml``):

```toml
duration_s = 1.0            # default movement time [s] (optional: 1.0)
interaction_force_N = 10.0  # default interaction force at both ends [N] (optional: 10.0)

[targets.1]
pose = [0.0, 0.35, 0.0]     # x [m], y [m], phi [rad] of the handle centre P, world frame
[targets.2]
pose = [-0.10, 0.45, 0.0]
```

The world frame is the toolkit's: origin midway between the shoulders, x to the subject's right,
y forward, z up; ``phi`` is the handle's rotation about +z. A set needs two targets at least, no
two at the same position (motion detection matches a recorded pose to the nearest target's
position), and ids without ``-`` (a motion is written ``START-GOAL``). The optional defaults,
left out, are the shipped set's.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError
from .readers import read_json_object, read_toml, refuse_unknown_keys
from .resources import model_path

TOP_KEYS = ("duration_s", "interaction_force_N", "targets")
DEFAULT_DURATION_S = 1.0
DEFAULT_INTERACTION_FORCE_N = 10.0


def _pose(values: Any, where: str) -> tuple[float, float, float]:
    """Three finite numbers ``[x, y, phi]``, else an `InputError` naming ``where``."""
    ok = isinstance(values, (list, tuple)) and len(values) == 3
    ok = ok and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
    if not ok or not all(math.isfinite(v) for v in values):
        raise InputError(f"{where}: pose must be three finite numbers [x, y, phi], got {values!r}")
    return tuple(float(v) for v in values)  # type: ignore[return-value]


@dataclass(frozen=True)
class TargetSet:
    """Named target poses and the defaults of a motion between them.

    Attributes:
        targets: pose ``(x [m], y [m], phi [rad])`` of each target id, world frame.
        duration_s: default movement time [s].
        interaction_force_N: default interaction force at both ends [N].
        source: the file it was read from (``""`` when made in Python).
    """

    targets: dict[str, tuple[float, float, float]]
    duration_s: float = DEFAULT_DURATION_S
    interaction_force_N: float = DEFAULT_INTERACTION_FORCE_N
    source: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        where = self.source or "target set"
        if not isinstance(self.targets, dict):
            raise InputError(f"{where}: targets must be a table of id = pose")
        poses = {str(k): _pose(v, f"{where}: target {k}") for k, v in self.targets.items()}
        object.__setattr__(self, "targets", poses)
        if len(poses) < 2:
            raise InputError(
                f"{where}: {len(poses)} target(s); a motion needs two targets at least"
            )
        bad = [k for k in poses if "-" in k or not k.strip()]
        if bad:
            raise InputError(f"{where}: target id {bad[0]!r} is empty or holds '-'")
        for (a, pose_a), (b, pose_b) in itertools.combinations(poses.items(), 2):
            if pose_a[:2] == pose_b[:2]:
                raise InputError(
                    f"{where}: targets {a} and {b} share the position "
                    f"({pose_a[0]:g}, {pose_a[1]:g}); motion detection needs distinct positions"
                )
        for name, unit in (("duration_s", "s"), ("interaction_force_N", "N")):
            value = getattr(self, name)
            number = isinstance(value, (int, float)) and not isinstance(value, bool)
            if not (number and math.isfinite(value) and value > 0):
                raise InputError(f"{where}: {name} must be a positive number of {unit}")
            object.__setattr__(self, name, float(value))

    def pose(self, target: int | str) -> np.ndarray:
        """Pose ``[x, y, phi]`` of a target; an unknown id is an `InputError`."""
        key = str(target)
        if key not in self.targets:
            raise InputError(
                f"unknown target {key!r}; known targets: {', '.join(sorted(self.targets))}"
                + (f" (from {self.source})" if self.source else "")
            )
        return np.array(self.targets[key])

    def motions(self) -> list[str]:
        """Every ordered motion ``"A-B"`` between two distinct targets (sorted ids)."""
        return [f"{a}-{b}" for a, b in itertools.permutations(sorted(self.targets), 2)]

    def check_motion(self, motion: str) -> str:
        """``motion`` if it names two distinct targets of the set as ``A-B``; else an error."""
        parts = str(motion).strip().split("-")
        if len(parts) != 2 or any(p not in self.targets for p in parts) or parts[0] == parts[1]:
            listed = ", ".join(sorted(self.targets))
            raise InputError(
                f"motion must be START-GOAL between two of the targets {listed}"
                + (f" of {self.source}" if self.source else "")
                + f" (e.g. {'-'.join(sorted(self.targets)[:2])}), got {motion!r}"
            )
        return "-".join(parts)

    def as_dict(self) -> dict[str, Any]:
        """``{"targets": {id: pose}, "duration_s": ..., "interaction_force_N": ...}``."""
        return {
            "targets": dict(self.targets),
            "duration_s": self.duration_s,
            "interaction_force_N": self.interaction_force_N,
        }

    def to_json(self) -> dict[str, Any]:
        """As `as_dict`, poses as lists (the inverse of ``TargetSet(**data)``)."""
        data = self.as_dict()
        data["targets"] = {k: list(v) for k, v in self.targets.items()}
        return data


def read_targets(path: str | Path) -> TargetSet:
    r"""Read a target file (see the module docstring); a bad one is an `InputError` naming it.

    Examples:
        A lab's own pair of targets, 20 cm apart along x:

        >>> import bimanual as bm
        >>> _ = open("lab.toml", "w").write(
        ...     "[targets.A]\npose = [-0.1, 0.4, 0.0]\n[targets.B]\npose = [0.1, 0.4, 0.0]\n")
        >>> targets = bm.read_targets("lab.toml")
        >>> targets.motions(), targets.pose("B").tolist()
        (['A-B', 'B-A'], [0.1, 0.4, 0.0])
    """
    path = Path(path)
    table = read_toml(path, "TOML text file (a target set)")
    refuse_unknown_keys(path, table, TOP_KEYS)
    entries = table.get("targets")
    if not isinstance(entries, dict):
        raise InputError(f"{path}: needs a table [targets.ID] with pose = [x, y, phi] per target")
    poses = {}
    for key, entry in entries.items():
        if not isinstance(entry, dict) or "pose" not in entry:
            raise InputError(f"{path}: [targets.{key}] needs pose = [x, y, phi]")
        if set(entry) != {"pose"}:
            unknown = ", ".join(sorted(set(entry) - {"pose"}))
            raise InputError(f"{path}: [targets.{key}]: unknown key(s) {unknown}; known: pose")
        poses[str(key)] = entry["pose"]
    defaults = {k: table[k] for k in ("duration_s", "interaction_force_N") if k in table}
    return TargetSet(poses, **defaults, source=str(path))


def read_target_record(path: str | Path) -> TargetSet:
    """The target set a result folder records (``targets.json``: `TargetSet.to_json`'s data,
    as ``bimanual solve`` writes it); a bad one is an `InputError` naming it."""
    data = read_json_object(path, "target record (targets.json)")
    refuse_unknown_keys(path, data, TOP_KEYS)
    if not isinstance(data.get("targets"), dict):
        raise InputError(f"{path}: needs an object targets of id: [x, y, phi]")
    return TargetSet(**data, source=str(path))


@lru_cache(maxsize=1)
def shipped_targets() -> TargetSet:
    """The shipped target set 1-4 (``models/targets.toml``)."""
    return read_targets(model_path("targets.toml"))


def resolve_targets(targets: TargetSet | str | Path | dict | None) -> TargetSet:
    """A `TargetSet` from a set, a target file (TOML; ``.json``: a result folder's
    ``targets.json``, `read_target_record`), its `TargetSet.to_json` data, or ``None`` (the
    shipped set)."""
    if targets is None:
        return shipped_targets()
    if isinstance(targets, TargetSet):
        return targets
    if isinstance(targets, dict):
        return TargetSet(**targets)
    if isinstance(targets, (str, Path)):
        if Path(targets).suffix.lower() == ".json":
            return read_target_record(targets)
        return read_targets(targets)
    raise InputError(f"targets must be a TargetSet or a target file, got {type(targets).__name__}")


__all__ = ["TargetSet", "read_target_record", "read_targets", "resolve_targets", "shipped_targets"]
