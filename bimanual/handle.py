"""The hand-held object: a handle with two parallel side plates, one for each palm.

Object frame: origin at the handle centre ``P``, x axis from the left palm to the right palm,
y axis forward when ``phi = 0``, z up. The left palm touches the handle at ``P - (w/2) e_x``,
the right palm at ``P + (w/2) e_x``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from .errors import InputError
from .readers import read_toml
from .resources import model_path


def _handle_values(name: str) -> dict:
    """The `Handle` fields of one entry of ``models/handles.toml``."""
    table = read_toml(model_path("handles.toml"))
    if name not in table:
        raise InputError(f"handle {name!r} not in models/handles.toml; known: {sorted(table)}")
    row = table[name]
    return dict(
        mass=row["mass_kg"],
        inertia_zz=row["inertia_zz_kgm2"],
        width=row["width_m"],
        palm_half_width=row["palm_half_width_m"],
        sensor_left=tuple(row["sensor_left_m"]),
        sensor_right=tuple(row["sensor_right_m"]),
        name=name,
        inertia_xx=row.get("inertia_xx_kgm2"),
        inertia_yy=row.get("inertia_yy_kgm2"),
        object_damping=row.get("object_damping_Nspm", 0.0),
    )


OBJECT_DAMPING_RANGE = (0.0, 100.0)
"""Admitted viscous drag ``c`` of the manipulandum [N s/m] (a robot manipulandum's damping
rarely exceeds a few tens of N s/m)."""


def check_object_damping(value, name: str = "object_damping") -> float:
    """``value`` as the drag ``c`` [N s/m], checked: a finite number in `OBJECT_DAMPING_RANGE`."""
    low, high = OBJECT_DAMPING_RANGE
    ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    if not (ok and math.isfinite(value) and low <= value <= high):
        raise InputError(f"{name} must be a number in [{low:g}, {high:g}] N s/m, got {value!r}")
    return float(value)


_DEFAULT = _handle_values("light")  # the defaults live in models/handles.toml only


@dataclass(frozen=True)
class Handle:
    """Inertia and geometry of the handle.

    Attributes:
        mass: [kg]; its weight ``mass * g`` is carried by friction at the palms.
        inertia_zz: inertia about the vertical axis through ``P`` [kg m^2].
        width: distance ``w`` between the two contact planes [m].
        palm_half_width: half-width ``a`` of a palm's contact patch [m]; the centre of pressure
            stays on the palm, ``|mz| <= a fn``.
        sensor_left: origin of the left F/T sensor frame in the object frame [m].
        sensor_right: origin of the right F/T sensor frame in the object frame [m].
        name: label.
        inertia_xx: inertia about the object's x axis (left to right palm) through ``P``
            [kg m^2]; only the handle free in SE(3) needs it (`bimanual.spatial.motion`).
        inertia_yy: inertia about the object's y axis through ``P`` [kg m^2]; idem.
        object_damping: viscous drag ``c`` of the manipulandum on the handle's linear velocity
            [N s/m], in `OBJECT_DAMPING_RANGE`: the object's equation of motion becomes
            ``M_obj pdd = F_left + F_right - c [v; 0]`` (``v`` the velocity of ``P``; no drag on
            the rotation). Default 0, the paper's free handle.
    """

    mass: float = _DEFAULT["mass"]
    inertia_zz: float = _DEFAULT["inertia_zz"]
    width: float = _DEFAULT["width"]
    palm_half_width: float = _DEFAULT["palm_half_width"]
    sensor_left: tuple[float, float] = _DEFAULT["sensor_left"]
    sensor_right: tuple[float, float] = _DEFAULT["sensor_right"]
    name: str = _DEFAULT["name"]
    inertia_xx: float | None = _DEFAULT["inertia_xx"]
    inertia_yy: float | None = _DEFAULT["inertia_yy"]
    object_damping: float = _DEFAULT["object_damping"]

    def __post_init__(self) -> None:
        check_object_damping(self.object_damping)
        for key in ("mass", "inertia_zz", "width", "palm_half_width", "inertia_xx", "inertia_yy"):
            value = getattr(self, key)
            if value is None and key in ("inertia_xx", "inertia_yy"):
                continue
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise InputError(f"object.{key} must be a positive number, got {value!r}")

    @classmethod
    def named(cls, name: str = "light") -> Handle:
        """A handle of ``models/handles.toml`` (``"light"``: 0.85 kg, ``"heavy"``: 1.95 kg)."""
        return cls(**_handle_values(name))

    def with_mass(self, mass: float) -> Handle:
        """The same handle with another mass [kg]; the inertias scale with it."""
        if not (
            isinstance(mass, (int, float))
            and not isinstance(mass, bool)
            and math.isfinite(mass)
            and mass > 0
        ):
            raise InputError(f"mass must be a positive number of kg, got {mass!r}")
        values = asdict(self)
        for key in ("inertia_zz", "inertia_xx", "inertia_yy"):
            if values[key] is not None:
                values[key] = values[key] * mass / self.mass
        values.update(mass=mass)
        return Handle(**values)

    def with_object_damping(self, damping: float) -> Handle:
        """The same handle with the drag ``c`` = ``damping`` [N s/m] of the manipulandum."""
        values = asdict(self)
        values.update(object_damping=check_object_damping(damping))
        return Handle(**values)

    def to_dict(self) -> dict:
        data = asdict(self)
        data["sensor_left"] = list(self.sensor_left)
        data["sensor_right"] = list(self.sensor_right)
        return data
