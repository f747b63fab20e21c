"""URDF files of planar arms and of the experiment's manipulandum, written and checked with yourdfpy.

An arm is a planar chain ``shoulder -> elbow -> wrist`` of revolute joints about +z, with a
fixed ``palm`` frame on the hand. Its root frame sits at the shoulder joint centre; the system
places it in the world (``system.json``: ``arms.<side>.base``). In the root frame x points
forward (the arm straight ahead at ``q = 0``) and y to the arm's left.

The palm frame's x axis is the palm normal pointing into the object, z is up. For the left
arm the palm faces the subject's right (the object), for the right arm the left; the right
arm is the mirror image of the left, so mirrored postures have ``q_right = -q_left``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import yourdfpy

from .anthropometry import Segment, Subject
from .errors import ModelError

PALM_FRAME = "palm"

# Joint limits of the LEFT arm in this posture [rad] (horizontal plane, palm facing medially).
# Shoulder: horizontal adduction across the chest to horizontal abduction past lateral
# (AAOS normal ranges: 135 deg adduction, 45 deg abduction from the lateral position).
# Elbow: 0 (straight) to 150 deg flexion, flexion turning the forearm medially (negative).
# Wrist: flexion (palm side, medial, negative) 80 deg; extension (lateral) 80 deg.
LEFT_ARM_LIMITS = {
    "shoulder": (math.radians(-45.0), math.radians(135.0)),
    "elbow": (math.radians(-150.0), math.radians(0.0)),
    "wrist": (math.radians(-80.0), math.radians(80.0)),
}
EFFORT_LIMIT = {"shoulder": 120.0, "elbow": 80.0, "wrist": 20.0}  # N m, generous human values
VELOCITY_LIMIT = 10.0  # rad/s


def _origin(x: float = 0.0, y: float = 0.0, yaw: float = 0.0) -> np.ndarray:
    transform = np.eye(4)
    transform[:2, :2] = [[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]]
    transform[:2, 3] = [x, y]
    return transform


def _segment_link(segment: Segment) -> yourdfpy.Link:
    """A link whose x axis runs along the segment, centre of mass on it."""
    inertia = np.diag(
        [segment.inertia_longitudinal, segment.inertia_sagittal, segment.inertia_transverse]
    )
    return yourdfpy.Link(
        name=segment.name,
        inertial=yourdfpy.Inertial(origin=_origin(segment.com), mass=segment.mass, inertia=inertia),
    )


def arm_robot(subject: Subject, side: str) -> yourdfpy.Robot:
    """The planar 3R arm of ``subject`` on ``side`` (``"left"`` or ``"right"``)."""
    if side not in ("left", "right"):
        raise ModelError(f"side must be 'left' or 'right', got {side!r}")
    mirror = 1.0 if side == "left" else -1.0
    segments = subject.segments()
    links = [yourdfpy.Link(name="shoulder_base")] + [
        _segment_link(segments[name]) for name in ("upper_arm", "forearm", "hand")
    ]
    links.append(yourdfpy.Link(name=PALM_FRAME))
    joints = []
    chain = [
        ("shoulder", "shoulder_base", "upper_arm", 0.0),
        ("elbow", "upper_arm", "forearm", segments["upper_arm"].length),
        ("wrist", "forearm", "hand", segments["forearm"].length),
    ]
    for name, parent, child, offset in chain:
        lower, upper = LEFT_ARM_LIMITS[name]
        if side == "right":
            lower, upper = -upper, -lower
        joints.append(
            yourdfpy.Joint(
                name=name,
                type="revolute",
                parent=parent,
                child=child,
                origin=_origin(offset),
                axis=np.array([0.0, 0.0, 1.0]),
                limit=yourdfpy.Limit(
                    effort=EFFORT_LIMIT[name], velocity=VELOCITY_LIMIT, lower=lower, upper=upper
                ),
            )
        )
    joints.append(
        yourdfpy.Joint(
            name="palm_joint",
            type="fixed",
            parent="hand",
            child=PALM_FRAME,
            origin=_origin(
                subject.palm_position_on_hand(),
                -mirror * subject.palm_offset_m,
                -mirror * math.pi / 2,
            ),
        )
    )
    return yourdfpy.Robot(name=f"{subject.name}_{side}_arm", links=links, joints=joints)


DE_LEVA = "de Leva P (1996) J Biomech 29:1223-1230, Table 4"


def write_urdf(robot: yourdfpy.Robot, path: str | Path, comment: str = "") -> Path:
    """Write ``robot`` to ``path`` after yourdfpy's validation; read it back as a check.

    ``comment`` goes into an XML comment after the declaration (the file's provenance).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    urdf = yourdfpy.URDF(robot=robot, build_scene_graph=False, load_meshes=False)
    if not urdf.validate():
        raise ModelError(f"URDF of {robot.name!r} does not validate: {urdf.errors}")
    urdf.write_xml_file(path)
    if comment:
        declaration, _, body = path.read_text().partition("\n")
        path.write_text(f"{declaration}\n<!-- {comment.replace('--', '-')} -->\n{body}")
    check = yourdfpy.URDF.load(path, build_scene_graph=False, load_meshes=False)
    if not check.validate() or len(check.robot.joints) != len(robot.joints):
        raise ModelError(f"{path}: written URDF does not read back")
    return path


def write_arm_urdfs(subject: Subject, out_dir: str | Path) -> dict[str, Path]:
    """Write ``left_arm.urdf`` and ``right_arm.urdf`` of ``subject`` into ``out_dir``."""
    out_dir = Path(out_dir)
    return {
        side: write_urdf(
            arm_robot(subject, side),
            out_dir / f"{side}_arm.urdf",
            comment=f"{side} arm of subject {subject.name!r} ({subject.height_m} m, "
            f"{subject.mass_kg} kg, {subject.sex}), written by bimanual. Segment lengths, masses, "
            f"centres of mass and inertias: {DE_LEVA}.",
        )
        for side in ("left", "right")
    }
