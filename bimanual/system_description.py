"""The ``system.json`` description of a planar system: reading, checking and writing it.

A description holds the two arms (URDF path, base ``[x, y, yaw]`` [m, m, rad], palm frame), the
handle (``mass`` [kg], ``inertia_zz`` [kg m^2], ``width`` and ``palm_half_width`` [m], force
sensor positions [m], the manipulandum's drag ``object_damping`` [N s/m], 0 when missing),
``mu``, ``gravity`` [m/s^2], ``weight_share`` and, optionally, the
anthropometric subject. Reading checks every entry for its type; a wrong one is a `ModelError`
naming its key (`BimanualSystem` then checks the ranges).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from .anthropometry import Subject
from .arm import Arm
from .errors import ModelError
from .handle import Handle
from .readers import read_json
from .system_functions import SIDES


class _Entries:
    """Typed look-ups in a ``system.json`` dictionary; a missing or wrong entry names its key."""

    _MISSING = object()

    def __init__(self, description: Any, label: str):
        if not isinstance(description, dict):
            raise ModelError(f"{label}: expected a JSON object, got {type(description).__name__}")
        self.description, self.label = description, label

    def get(self, key: str, default: Any = _MISSING) -> Any:
        value: Any = self.description
        for part in key.split("."):
            if not isinstance(value, dict):
                raise ModelError(f"{self.label}: {key} is not inside a JSON object")
            if part not in value:
                if default is self._MISSING:
                    raise ModelError(f"{self.label}: missing key {part!r} ({key})")
                return default
            value = value[part]
        return value

    def number(self, key: str, default: Any = _MISSING) -> float:
        value = self.get(key, default)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ModelError(f"{self.label}: {key} must be a number, got {value!r}")
        return float(value)

    def numbers(self, key: str, size: int, default: Any = _MISSING) -> list[float]:
        value = self.get(key, default)
        if (
            not isinstance(value, (list, tuple))
            or len(value) != size
            or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value)
        ):
            raise ModelError(f"{self.label}: {key} must be a list of {size} numbers, got {value!r}")
        return [float(v) for v in value]

    def text(self, key: str, default: Any = _MISSING) -> str:
        value = self.get(key, default)
        if not isinstance(value, str) or not value:
            raise ModelError(f"{self.label}: {key} must be a non-empty string, got {value!r}")
        return value


def read_system_json(path: Path) -> dict:
    """The dictionary of a ``system.json`` file; a missing or malformed file is an `InputError`."""
    return read_json(path, "system.json file")


def system_arguments(description: dict, folder: Path, label: str = "system") -> dict[str, Any]:
    """The `BimanualSystem` arguments (``left``, ``right``, ``handle``, ``mu``, ``gravity``,
    ``weight_share``, ``subject``) of a description; relative URDF paths from ``folder``."""
    entries = _Entries(description, label)
    arms = {}
    for side in SIDES:
        urdf = Path(entries.text(f"arms.{side}.urdf"))
        arms[side] = Arm(
            side,
            urdf if urdf.is_absolute() else Path(folder) / urdf,
            tuple(entries.numbers(f"arms.{side}.base", 3)),
            entries.text(f"arms.{side}.palm_frame", "palm"),
        )
    width = entries.number("object.width")
    handle = Handle(
        mass=entries.number("object.mass"),
        inertia_zz=entries.number("object.inertia_zz"),
        width=width,
        palm_half_width=entries.number("object.palm_half_width"),
        sensor_left=tuple(entries.numbers("object.sensor_left", 2, (-width / 2, 0.0))),
        sensor_right=tuple(entries.numbers("object.sensor_right", 2, (width / 2, 0.0))),
        name=entries.text("object.name", "handle"),
        object_damping=entries.number("object.object_damping", 0.0),
    )
    subject = entries.get("subject", None)
    if subject is not None and not isinstance(subject, dict):
        raise ModelError(f"{label}: subject must be a JSON object, got {subject!r}")
    if subject is not None:
        known = set(Subject.__dataclass_fields__) - {"extra"}
        unknown = sorted(set(subject) - known)
        if unknown:
            raise ModelError(f"{label}: unknown subject key(s) {', '.join(unknown)}")
    return dict(
        left=arms["left"],
        right=arms["right"],
        handle=handle,
        mu=entries.number("mu", 1.0),
        gravity=entries.number("gravity", 9.81),
        weight_share=entries.number("weight_share", 0.5),
        subject=Subject(**subject) if subject else None,
    )


def describe_system(system, urdf_names: dict[str, str] | None = None) -> dict[str, Any]:
    """The ``system.json`` dictionary of a `BimanualSystem` (URDF paths as given in
    ``urdf_names``, else the arms' own)."""
    urdf_names = urdf_names or {side: str(system.arms[side].urdf) for side in SIDES}
    obj = system.handle.to_dict()
    description = {
        "kind": "planar",
        "arms": {
            side: {
                "urdf": urdf_names[side],
                "base": list(system.arms[side].base),
                "palm_frame": system.arms[side].palm_frame,
            }
            for side in SIDES
        },
        "object": {
            "name": obj["name"],
            "mass": obj["mass"],
            "inertia_zz": obj["inertia_zz"],
            "width": obj["width"],
            "palm_half_width": obj["palm_half_width"],
            "sensor_left": obj["sensor_left"],
            "sensor_right": obj["sensor_right"],
            "object_damping": obj["object_damping"],
        },
        "mu": system.mu,
        "gravity": system.gravity,
        "weight_share": system.weight_share,
    }
    if system.subject is not None:
        description["subject"] = system.subject.to_dict()
    return description


def system_files(system) -> dict[str, str]:
    """``system.json`` and the two URDF copies it names, as ``{file name: text}``."""
    names = {side: f"{side}_arm.urdf" for side in SIDES}
    files = {names[side]: system.arms[side].urdf_text for side in SIDES}
    files["system.json"] = json.dumps(system.describe(names), indent=2) + "\n"
    return files
