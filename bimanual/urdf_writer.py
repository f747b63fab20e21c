"""URDF files of planar arms and of the experiment's manipulandum.

An arm is a planar chain ``shoulder -> elbow -> wrist`` of revolute joints about +z, with a
fixed ``palm`` frame on the hand. Its root frame sits at the shoulder joint centre; the system
places it in the world (``system.json``: ``arms.<side>.base``). In the root frame x points
forward (the arm straight ahead at ``q = 0``) and y to the arm's left.

The palm frame's x axis is the palm normal pointing into the object, z is up. For the left
arm the palm faces the subject's right (the object), for the right arm the left; the right
arm is the mirror image of the left, so mirrored postures have ``q_right = -q_left``.

A subject's arms (`write_arm_urdfs`, which every ``--subject`` solve calls) are written directly
with lxml, element for element and number for number as yourdfpy writes them (the tests hold
the two byte for byte): importing yourdfpy (and trimesh with it) took 0.7 s of a 3-4 s
command (measured with ``python -X importtime``). `arm_robot` and `write_urdf` keep yourdfpy
for robots built by hand. Its validation checks only that required attributes exist, which the
description here always gives; the written file is read back (its links and joints, by name)
and then loaded by Pinocchio when the system is built.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .anthropometry import Segment, Subject
from .errors import ModelError

if TYPE_CHECKING:
    import yourdfpy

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


@dataclass(frozen=True)
class LinkSpec:
    """A link: its name and, for a segment, its inertial (frame at the centre of mass
    ``com_origin``, a 4x4 transform in the link frame [m]; ``mass`` [kg]; ``inertia`` 3x3 about
    the centre of mass [kg m^2])."""

    name: str
    com_origin: np.ndarray | None = None
    mass: float | None = None
    inertia: np.ndarray | None = None


@dataclass(frozen=True)
class JointSpec:
    """A joint: type, parent and child links, ``origin`` (4x4, parent frame [m]), ``axis``
    (unit vector, ``None`` for a fixed joint) and ``limit`` (effort [N m], velocity [rad/s],
    lower and upper [rad]; ``None`` for a fixed joint)."""

    name: str
    type: str
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray | None = None
    limit: tuple[float, float, float, float] | None = None


def _segment_link(segment: Segment) -> LinkSpec:
    """A link whose x axis runs along the segment, centre of mass on it."""
    inertia = np.diag(
        [segment.inertia_longitudinal, segment.inertia_sagittal, segment.inertia_transverse]
    )
    return LinkSpec(segment.name, _origin(segment.com), segment.mass, inertia)


def arm_description(subject: Subject, side: str) -> tuple[str, list[LinkSpec], list[JointSpec]]:
    """The planar 3R arm of ``subject`` on ``side``: robot name, links, joints."""
    if side not in ("left", "right"):
        raise ModelError(f"side must be 'left' or 'right', got {side!r}")
    mirror = 1.0 if side == "left" else -1.0
    segments = subject.segments()
    links = [LinkSpec("shoulder_base")] + [
        _segment_link(segments[name]) for name in ("upper_arm", "forearm", "hand")
    ]
    links.append(LinkSpec(PALM_FRAME))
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
            JointSpec(
                name,
                "revolute",
                parent,
                child,
                _origin(offset),
                axis=np.array([0.0, 0.0, 1.0]),
                limit=(EFFORT_LIMIT[name], VELOCITY_LIMIT, lower, upper),
            )
        )
    palm = _origin(
        subject.palm_position_on_hand(), -mirror * subject.palm_offset_m, -mirror * math.pi / 2
    )
    joints.append(JointSpec("palm_joint", "fixed", "hand", PALM_FRAME, palm))
    return f"{subject.name}_{side}_arm", links, joints


def arm_robot(subject: Subject, side: str) -> yourdfpy.Robot:
    """The planar 3R arm of ``subject`` on ``side`` (``"left"`` or ``"right"``), for yourdfpy."""
    import yourdfpy

    name, links, joints = arm_description(subject, side)
    return yourdfpy.Robot(
        name=name,
        links=[
            yourdfpy.Link(name=link.name)
            if link.mass is None
            else yourdfpy.Link(
                name=link.name,
                inertial=yourdfpy.Inertial(
                    origin=link.com_origin, mass=link.mass, inertia=link.inertia
                ),
            )
            for link in links
        ],
        joints=[
            yourdfpy.Joint(
                name=joint.name,
                type=joint.type,
                parent=joint.parent,
                child=joint.child,
                origin=joint.origin,
                axis=joint.axis,
                limit=None
                if joint.limit is None
                else yourdfpy.Limit(
                    effort=joint.limit[0],
                    velocity=joint.limit[1],
                    lower=joint.limit[2],
                    upper=joint.limit[3],
                ),
            )
            for joint in joints
        ],
    )


def _origin_attributes(transform: np.ndarray) -> dict[str, str]:
    """``xyz`` and ``rpy`` of a 4x4 transform as yourdfpy writes them (trimesh's
    ``translation_from_matrix`` and static-xyz ``euler_from_matrix``, ``str`` of each number)."""
    m = np.asarray(transform, dtype=np.float64)[:3, :3]
    cy = np.sqrt(m[0, 0] * m[0, 0] + m[1, 0] * m[1, 0])
    if cy > np.finfo(float).eps * 4.0:
        rpy = (np.arctan2(m[2, 1], m[2, 2]), np.arctan2(-m[2, 0], cy), np.arctan2(m[1, 0], m[0, 0]))
    else:
        rpy = (np.arctan2(-m[1, 2], m[1, 1]), np.arctan2(-m[2, 0], cy), 0.0)
    xyz = np.asarray(transform)[:3, 3]
    return {"xyz": " ".join(map(str, xyz)), "rpy": " ".join(map(str, rpy))}


def _arm_xml(name: str, links: list[LinkSpec], joints: list[JointSpec]):
    """The URDF element tree of an arm, as yourdfpy's ``URDF.write_xml`` builds it."""
    from lxml import etree

    robot = etree.Element("robot", attrib={"name": name})
    for link in links:
        element = etree.SubElement(robot, "link", attrib={"name": link.name})
        if link.mass is not None:
            inertial = etree.SubElement(element, "inertial")
            etree.SubElement(inertial, "origin", attrib=_origin_attributes(link.com_origin))
            etree.SubElement(inertial, "mass", attrib={"value": str(link.mass)})
            keys = {"ixx": (0, 0), "ixy": (0, 1), "ixz": (0, 2), "iyy": (1, 1), "iyz": (1, 2)}
            keys["izz"] = (2, 2)
            etree.SubElement(
                inertial, "inertia", attrib={k: str(link.inertia[ij]) for k, ij in keys.items()}
            )
    for joint in joints:
        element = etree.SubElement(robot, "joint", attrib={"name": joint.name, "type": joint.type})
        etree.SubElement(element, "parent", attrib={"link": joint.parent})
        etree.SubElement(element, "child", attrib={"link": joint.child})
        etree.SubElement(element, "origin", attrib=_origin_attributes(joint.origin))
        if joint.axis is not None:
            etree.SubElement(element, "axis", attrib={"xyz": " ".join(map(str, joint.axis))})
        if joint.limit is not None:
            values = dict(zip(("effort", "velocity", "lower", "upper"), joint.limit))
            etree.SubElement(element, "limit", attrib={k: str(v) for k, v in values.items()})
    return etree.ElementTree(robot)


def _with_comment(path: Path, comment: str) -> None:
    """Put ``comment`` into an XML comment after the file's declaration line."""
    if comment:
        declaration, _, body = path.read_text().partition("\n")
        path.write_text(f"{declaration}\n<!-- {comment.replace('--', '-')} -->\n{body}")


def write_arm_urdf(subject: Subject, side: str, path: str | Path, comment: str = "") -> Path:
    """Write the arm of ``subject`` on ``side`` to ``path`` (no yourdfpy); read it back.

    The file is the one `write_urdf` writes for `arm_robot` (same bytes). The check reads it
    back with lxml and compares the link and joint names with the description.
    """
    from lxml import etree

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    name, links, joints = arm_description(subject, side)
    _arm_xml(name, links, joints).write(str(path), xml_declaration=True, pretty_print=True)
    _with_comment(path, comment)
    try:
        robot = etree.parse(str(path)).getroot()
    except etree.XMLSyntaxError as error:
        raise ModelError(f"{path}: written URDF does not read back ({error})") from None
    read = (
        robot.get("name"),
        [e.get("name") for e in robot.findall("link")],
        [(e.get("name"), e.get("type")) for e in robot.findall("joint")],
    )
    if read != (name, [k.name for k in links], [(j.name, j.type) for j in joints]):
        raise ModelError(f"{path}: written URDF does not read back")
    return path


DE_LEVA = "de Leva P (1996) J Biomech 29:1223-1230, Table 4"


def write_urdf(robot: yourdfpy.Robot, path: str | Path, comment: str = "") -> Path:
    """Write ``robot`` to ``path`` after yourdfpy's validation; read it back as a check.

    ``comment`` goes into an XML comment after the declaration (the file's provenance).
    """
    import yourdfpy

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    urdf = yourdfpy.URDF(robot=robot, build_scene_graph=False, load_meshes=False)
    if not urdf.validate():
        raise ModelError(f"URDF of {robot.name!r} does not validate: {urdf.errors}")
    urdf.write_xml_file(path)
    _with_comment(path, comment)
    check = yourdfpy.URDF.load(path, build_scene_graph=False, load_meshes=False)
    if not check.validate() or len(check.robot.joints) != len(robot.joints):
        raise ModelError(f"{path}: written URDF does not read back")
    return path


def write_arm_urdfs(subject: Subject, out_dir: str | Path) -> dict[str, Path]:
    """Write ``left_arm.urdf`` and ``right_arm.urdf`` of ``subject`` into ``out_dir``."""
    out_dir = Path(out_dir)
    return {
        side: write_arm_urdf(
            subject,
            side,
            out_dir / f"{side}_arm.urdf",
            comment=f"{side} arm of subject {subject.name!r} ({subject.height_m} m, "
            f"{subject.mass_kg} kg, {subject.sex}), written by bimanual. Segment lengths, masses, "
            f"centres of mass and inertias: {DE_LEVA}.",
        )
        for side in ("left", "right")
    }
