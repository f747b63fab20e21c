"""How a 3-D system is made and described: its arms from a planar system or from the robot
registry, and its ``system.json`` dictionary (``kind: "spatial"``).

A description holds its source (the planar system's own description, or per side the robot,
its base ``(x, y, z, yaw)`` [m, rad] and the subject that resized it), the arms' joints, palm
frames and active rows, the handle (mass [kg], ``inertia_zz`` [kg m^2], width and palm
half-width [m]), ``palm_half_height`` [m], the handle's motion and coordinates, ``mu``,
``gravity`` [m/s^2] and ``weight_share``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..errors import InputError
from ..handle import Handle
from .arm import SpatialArm
from .contact_frames import SIDES

ROW_NAMES = ["vx", "vy", "vz", "wx", "wy", "wz"]


def planar_arms(system) -> tuple[dict[str, SpatialArm], dict[str, Any]]:
    """The full-coordinate arms of a planar `BimanualSystem` and the ``source`` entry that
    rebuilds it (its description with absolute URDF paths)."""
    arms = {
        side: SpatialArm(
            side,
            system.arms[side].model,
            system.arms[side].palm_frame,
            nominal=system.arms[side]._reference_configuration(),
            gravity=system.gravity,
            label=f"{side} arm",
        )
        for side in SIDES
    }
    # absolute URDF paths: the description must rebuild the arms from any folder
    source = {
        "planar": system.describe(
            {side: str(Path(system.arms[side].urdf).resolve()) for side in SIDES}
        )
    }
    return arms, source


def robot_arms(
    left: str, right: str | None, bases, subject, gravity: float
) -> tuple[dict[str, SpatialArm], dict[str, Any]]:
    """Arms from the robot registry (`bimanual.robots`) and their ``source`` entry: both arms
    of robot ``left`` when ``right`` is None or the same two-armed robot, else two single-arm
    robots at ``bases`` (``(x, y, z, yaw)`` each; their defaults when None); ``subject`` (a
    `Subject` or a subject TOML file) resizes the human model."""
    from ..anthropometry import Subject
    from ..robots import load_arm, robot_spec

    if subject is not None and not isinstance(subject, Subject):
        subject = Subject.from_toml(subject)
    right = left if right is None else right
    specs = {"left": robot_spec(left), "right": robot_spec(right)}
    if bases is not None:
        if isinstance(bases, (str, bytes)) or len(bases) != 2:
            raise InputError(f"bases must be two placements (left, right), got {bases!r}")
    if not specs["left"].single_arm and left != right:
        raise InputError(
            f"{left!r} has two arms of its own: give it once (from_robot), or pair "
            "single-arm robots"
        )
    arms, described = {}, {}
    for k, side in enumerate(SIDES):
        name = left if side == "left" else right
        base = None if bases is None else bases[k]
        robot_arm = load_arm(name, side, base, subject)
        arms[side] = SpatialArm(
            side,
            robot_arm.model,
            "palm_contact",
            nominal=robot_arm.nominal,
            gravity=gravity,
            label=f"{side} arm ({name})",
        )
        described[side] = {"robot": name, "base": list(robot_arm.base), "urdf": robot_arm.urdf}
        if subject is not None:
            described[side]["subject"] = subject.to_dict()
    return arms, {"robots": described}


def read_description(description: dict[str, Any], folder=None):
    """What a ``system.json`` dictionary of a 3-D system is made from: the planar
    `BimanualSystem` of its source (paths relative to ``folder``), or the keyword arguments of
    `SpatialSystem.from_robots`. A description that is not of a 3-D system is an `InputError`."""
    from ..robots import robot_spec

    if not isinstance(description, dict) or description.get("kind") != "spatial":
        raise InputError("system.json: not the description of a 3-D system (kind 'spatial')")
    source = description.get("source", {})
    if "planar" in source:
        from ..system import BimanualSystem

        return BimanualSystem.from_description(source["planar"], Path(folder or "."))
    robots = source.get("robots")
    if not isinstance(robots, dict) or set(robots) != set(SIDES):
        raise InputError("system.json: source.robots must name the left and right robots")
    obj = dict(description["object"])
    for key in ("sensor_left", "sensor_right"):
        obj[key] = tuple(obj[key])
    names = [robots[side]["robot"] for side in SIDES]
    single = all(robot_spec(name).single_arm for name in names)  # placed by their bases
    subject = robots["left"].get("subject")
    if subject is not None:
        from ..anthropometry import Subject

        subject = Subject(**subject)
    return dict(
        left=names[0],
        right=names[1],
        bases=[robots[side]["base"] for side in SIDES] if single else None,
        handle=Handle(**obj),
        mu=description["mu"],
        subject=subject,
        gravity=description["gravity"],
        weight_share=description["weight_share"],
        palm_half_height=description["palm_half_height"],
        object_motion=description.get("object_motion", "plane"),
    )


def spatial_description(system) -> dict[str, Any]:
    """The ``system.json`` dictionary of a 3-D system (a `SpatialSystem`)."""
    obj = system.handle.to_dict()
    return {
        "kind": "spatial",
        "source": system.source,
        "arms": {
            side: {
                "joints": arm.joint_names,
                "palm_frame": arm.palm_frame,
                "active_rows": [ROW_NAMES[i] for i in arm.active_rows],
            }
            for side, arm in system.arms.items()
        },
        "object": obj,
        "palm_half_height": system.palm_half_height,
        "object_motion": system.motion.name,
        "coordinates": list(system.motion.coordinates),
        "mu": system.mu,
        "gravity": system.gravity,
        "weight_share": system.weight_share,
    }
