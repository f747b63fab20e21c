"""Anthropometric arm models: segment lengths, masses and inertias from stature and body mass.

Segment parameters follow de Leva (1996), *Adjustments to Zatsiorsky-Seluyanov's segment
inertia parameters*, J Biomech 29:1223-1230, Table 4 (shipped as
``models/anthropometry_de_leva_1996.toml``). For a segment of length
``L = length_ref * height / stature_ref`` and mass ``m = mass_percent / 100 * body_mass``:

- centre of mass at ``com_percent / 100 * L`` from the proximal joint centre;
- inertia about the vertical axis through the centre of mass ``m (r_transverse L)^2``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from .errors import InputError
from .readers import read_toml
from .resources import model_path

SEGMENTS = ("upper_arm", "forearm", "hand")
# (key, (low, high), what the value must be): ranges that hold for every adult
PLAUSIBLE_RANGES = (
    ("height_m", (0.5, 2.5), "a human stature in m"),
    ("mass_kg", (10.0, 400.0), "a human body mass in kg"),
    # the distance between the shoulder joint centres is about 0.2 of stature (biacromial
    # breadth is about 0.23)
    ("shoulder_distance_fraction", (0.05, 0.4), "a fraction of stature a shoulder width can be"),
)


def _is_real(value: Any) -> bool:
    """A real number, not a bool (TOML's ``true`` is not a stature of 1 m)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


@dataclass(frozen=True)
class Segment:
    """Inertial parameters of one arm segment, in SI units.

    Attributes:
        name: ``upper_arm``, ``forearm`` or ``hand``.
        length: joint-to-joint length [m] (wrist to 3rd metacarpale for the hand).
        mass: [kg].
        com: distance of the centre of mass from the proximal joint centre [m].
        inertia_sagittal: moment of inertia about the sagittal axis through the centre of
            mass [kg m^2].
        inertia_transverse: about the transverse axis (the vertical axis in this posture).
        inertia_longitudinal: about the segment's long axis.
    """

    name: str
    length: float
    mass: float
    com: float
    inertia_sagittal: float
    inertia_transverse: float
    inertia_longitudinal: float


@dataclass(frozen=True)
class Subject:
    """A subject's body size and the choices that place the arms and the palms.

    Attributes:
        height_m: stature [m].
        mass_kg: body mass [kg].
        sex: ``"male"`` or ``"female"`` (selects de Leva's column).
        shoulder_distance_fraction: shoulder joint centre distance / stature.
        palm_fraction: palm contact centre along the hand, fraction of the hand length.
        palm_offset_m: offset of the contact centre from the hand axis towards the palm [m].
        name: a label written into files.
    """

    height_m: float
    mass_kg: float
    sex: str = "male"
    shoulder_distance_fraction: float = 0.20
    palm_fraction: float = 0.60
    palm_offset_m: float = 0.015
    name: str = "subject"
    extra: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str):
            raise InputError(f"subject name must be a string, got {self.name!r}")
        for key in ("height_m", "mass_kg", "shoulder_distance_fraction", "palm_fraction"):
            value = getattr(self, key)
            if not (_is_real(value) and math.isfinite(value) and value > 0):
                raise InputError(
                    f"subject {self.name!r}: {key} must be a positive number, got {value!r}"
                )
        for key, (low, high), what in PLAUSIBLE_RANGES:
            value = getattr(self, key)
            if not low <= value <= high:
                raise InputError(
                    f"subject {self.name!r}: {key}={value!r} is not {what} "
                    f"(expected {low:g} to {high:g})"
                )
        if self.sex not in ("male", "female"):
            raise InputError(
                f"subject {self.name!r}: sex must be 'male' or 'female', got {self.sex!r}"
            )
        if not (0.0 < self.palm_fraction <= 1.5):
            raise InputError(f"subject {self.name!r}: palm_fraction must be in (0, 1.5]")
        offset = self.palm_offset_m
        if not (_is_real(offset) and math.isfinite(offset) and offset >= 0):
            raise InputError(
                f"subject {self.name!r}: palm_offset_m must be a number >= 0 m, got {offset!r}"
            )

    @classmethod
    def from_toml(cls, path: str | Path) -> Subject:
        """Read a subject file such as ``models/subjects/default.toml``."""
        values = read_toml(path)
        known = {k: values[k] for k in cls.__dataclass_fields__ if k in values and k != "extra"}
        for required in ("height_m", "mass_kg"):
            if required not in known:
                raise InputError(f"{path}: missing key {required!r}")
        known.setdefault("name", Path(path).stem)
        return cls(**known)

    @classmethod
    def default(cls) -> Subject:
        """The shipped default subject (1.75 m, 70 kg, male)."""
        return cls.from_toml(model_path("subjects/default.toml"))

    @property
    def shoulder_distance(self) -> float:
        """Distance between the shoulder joint centres [m]."""
        return self.shoulder_distance_fraction * self.height_m

    def segments(self) -> dict[str, Segment]:
        """The three segments of one arm by de Leva (1996)."""
        table = read_toml(model_path("anthropometry_de_leva_1996.toml"))[self.sex]
        scale = self.height_m / (table["reference_stature_mm"] / 1000.0)
        segments = {}
        for name in SEGMENTS:
            row = table[name]
            length = row["length_mm"] / 1000.0 * scale
            mass = row["mass_percent"] / 100.0 * self.mass_kg

            def moment(radius_percent: float, length: float = length, mass: float = mass) -> float:
                return mass * (radius_percent / 100.0 * length) ** 2

            segments[name] = Segment(
                name=name,
                length=length,
                mass=mass,
                com=row["com_percent"] / 100.0 * length,
                inertia_sagittal=moment(row["gyration_sagittal_percent"]),
                inertia_transverse=moment(row["gyration_transverse_percent"]),
                inertia_longitudinal=moment(row["gyration_longitudinal_percent"]),
            )
        return segments

    def palm_position_on_hand(self) -> float:
        """Distance of the palm contact centre from the wrist along the hand [m]."""
        return self.palm_fraction * self.segments()["hand"].length

    def to_dict(self) -> dict[str, Any]:
        data = asdict(self)
        data.pop("extra")
        return data
