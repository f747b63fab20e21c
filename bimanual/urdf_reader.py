"""Reading an arm's URDF into a Pinocchio model, checking its inertias, placing it in the world.

A file that is missing, is not URDF XML, or has a link no real body can have (negative mass,
an inertia that is not positive definite or breaks the triangle inequality) is a `ModelError`
naming the file and the link. Placement moves the model's root joints and frames to the
arm's base: an ``SE(3)`` transform, or ``(x, y, yaw)`` [m, m, rad] in the horizontal plane.
"""

from __future__ import annotations

import math
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pinocchio as pin

from .errors import ModelError


def load_urdf_model(urdf: str | Path, label: str) -> pin.Model:
    """A Pinocchio model from a URDF file; a missing, malformed or unphysical file names ``label``.

    The file is read as XML first (`check_urdf_inertials`), so that a file that is not a URDF
    gets one clear message instead of urdfdom's own lines on standard error.
    """
    urdf = Path(urdf)
    if not urdf.is_file():
        raise ModelError(f"{label}: URDF file {urdf} not found")
    check_urdf_inertials(urdf, label)
    try:
        return pin.buildModelFromUrdf(str(urdf))
    except (ValueError, RuntimeError) as error:  # what Pinocchio raises on a bad URDF
        first = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise ModelError(f"{label}: cannot read URDF {urdf}: {first}") from None


def _attribute(element, name: str, where: str, default: float | None = None) -> float:
    text = element.get(name) if element is not None else None
    if text is None:
        if default is None:
            raise ModelError(f"{where}: missing {name!r}")
        return default
    try:
        value = float(text)
    except ValueError:
        raise ModelError(f"{where}: {name}={text!r} is not a number") from None
    if not math.isfinite(value):
        raise ModelError(f"{where}: {name}={text!r} is not a finite number")
    return value


def check_urdf_inertials(urdf: Path, label: str) -> None:
    """Raise `ModelError` for a file that is not URDF XML, or a link that cannot exist physically.

    Each link with an ``<inertial>``: a finite mass ``m >= 0``; for ``m > 0`` a finite, positive
    definite rotational inertia whose principal moments obey the triangle inequality
    (``I_1 <= I_2 + I_3``, as for every real body); ``m = 0`` only with zero inertia (a massless
    link, as one without ``<inertial>``).
    """
    try:
        root = ElementTree.parse(urdf).getroot()
    except (ElementTree.ParseError, UnicodeDecodeError, ValueError) as error:
        raise ModelError(f"{label}: cannot read URDF {urdf}: not XML ({error})") from None
    if root.tag != "robot":
        raise ModelError(
            f"{label}: cannot read URDF {urdf}: root element <{root.tag}>, not <robot>"
        )
    for link in root.iter("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        where = f"{label}: link {link.get('name')!r} of {urdf.name}"
        mass = _attribute(inertial.find("mass"), "value", f"{where}, mass", 0.0)
        element = inertial.find("inertia")
        keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
        values = {k: _attribute(element, k, f"{where}, inertia", 0.0) for k in keys}
        inertia = np.array(
            [
                [values["ixx"], values["ixy"], values["ixz"]],
                [values["ixy"], values["iyy"], values["iyz"]],
                [values["ixz"], values["iyz"], values["izz"]],
            ]
        )
        if mass < 0:
            raise ModelError(f"{where}: mass {mass:g} kg is negative")
        if mass == 0:
            if np.any(inertia != 0):
                raise ModelError(f"{where}: mass 0 kg with a non-zero inertia")
            continue
        moments = np.linalg.eigvalsh(inertia)
        if moments[0] <= 0:
            raise ModelError(
                f"{where}: inertia is not positive definite (principal moments "
                f"{', '.join(f'{v:.3g}' for v in moments)} kg m^2)"
            )
        if moments[2] > moments[0] + moments[1] + 1e-9 * moments[2]:
            raise ModelError(
                f"{where}: inertia violates the triangle inequality (principal moments "
                f"{', '.join(f'{v:.3g}' for v in moments)} kg m^2: the largest exceeds the sum "
                "of the others, which no real body does)"
            )


def place_in_world(model: pin.Model, world_from_root: pin.SE3) -> pin.Model:
    """A copy of ``model`` whose root (universe) sits at ``world_from_root``: its root joints and
    root frames moved."""
    placed = pin.Model(model)
    for j in range(1, placed.njoints):
        if placed.parents[j] == 0:
            placed.jointPlacements[j] = world_from_root * placed.jointPlacements[j]
    for frame in placed.frames:
        if frame.parentJoint == 0 and frame.name != "universe":
            frame.placement = world_from_root * frame.placement
    return placed


def place_model(model: pin.Model, base: tuple[float, float, float]) -> pin.Model:
    """Copy of ``model`` whose root joints (and root frames) are moved to ``base = (x, y, yaw)``
    in the world's horizontal plane."""
    x, y, yaw = base
    return place_in_world(model, pin.SE3(pin.utils.rotate("z", yaw), np.array([x, y, 0.0])))
