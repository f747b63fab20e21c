"""The links' shapes of a 3-D system for its replay: convex hulls of their visual meshes.

Each visual geometry of the robot's URDF (example-robot-data's models, as Pinocchio's visual
`GeometryModel` loads them: meshes with their scale, boxes, cylinders, spheres) is replaced by
the convex hull of its support points along `HULL_DIRECTIONS` directions spread over the sphere
(the vertex farthest along each): at most that many vertices per link, so that a replay of 60
frames stays well under a megabyte of mesh data. A link's hull is tied to the joint of the held
chain that moves it (`pinocchio.Model` of `bimanual.spatial.arm.SpatialArm`), with its
placement in that joint's frame at the robot's locked configuration; links no held joint moves
(torso, pedestal, legs, the base of a Panda) are fixed in the world.

A 3-D system without robot meshes (one made from planar arms) has no hulls: its arms are drawn
as segments through their joint origins.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

HULL_DIRECTIONS = 64
"""Directions whose support points make a link's convex hull."""


@dataclass(frozen=True)
class LinkHull:
    """A link's convex hull: ``vertices`` (n x 3) [m] in the frame of ``joint`` (a joint name
    of the arm's model, or ``None``: in the world), ``triangles`` (m x 3 vertex indices)."""

    name: str
    joint: str | None
    vertices: np.ndarray
    triangles: np.ndarray


def sphere_directions(count: int = HULL_DIRECTIONS) -> np.ndarray:
    """``count`` unit vectors spread evenly over the sphere (Fibonacci lattice)."""
    k = np.arange(count) + 0.5
    z = 1.0 - 2.0 * k / count
    azimuth = np.pi * (1.0 + 5**0.5) * k
    r = np.sqrt(1.0 - z**2)
    return np.column_stack([r * np.cos(azimuth), r * np.sin(azimuth), z])


def hull(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and triangles of the convex hull of ``points``' support points."""
    from scipy.spatial import ConvexHull

    points = np.asarray(points, dtype=float)
    support = np.unique(np.argmax(points @ sphere_directions().T, axis=0))
    chosen = points[support]
    faces = ConvexHull(chosen).simplices
    used, triangles = np.unique(faces, return_inverse=True)
    return chosen[used], triangles.reshape(-1, 3)


def shape_points(geometry) -> np.ndarray | None:
    """Points of a visual geometry in its own frame [m]: a mesh's vertices, or points on a
    box, cylinder or sphere; ``None`` for other shapes."""
    kind = type(geometry).__name__
    if hasattr(geometry, "vertices"):
        return np.asarray(geometry.vertices(), dtype=float)
    directions = sphere_directions()
    if kind == "Box":
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        return corners * np.asarray(geometry.halfSide, dtype=float)
    if kind == "Sphere":
        return geometry.radius * directions
    if kind == "Cylinder":
        ring = directions[:, :2] / np.linalg.norm(directions[:, :2], axis=1, keepdims=True)
        ends = [np.column_stack([geometry.radius * ring, np.full(len(ring), h)]) for h in (-1, 1)]
        return np.vstack(ends) * [1.0, 1.0, geometry.halfLength]
    return None


def _reference(robot, spec) -> np.ndarray:
    """The robot's locked configuration (`bimanual.robots.load_arm`): neutral, with the spec's
    locked values."""
    q = pin.neutral(robot.model)
    for joint, value in spec.locked.items():
        if robot.model.existJointName(joint):
            q[robot.model.joints[robot.model.getJointId(joint)].idx_q] = value
    return q


@functools.lru_cache(maxsize=8)
def _robot_hulls(
    name: str, base: tuple[float, ...], side: str, chain: tuple[str, ...], other: tuple[str, ...]
):
    from ..robots import _load_full, _placement, robot_spec

    spec = robot_spec(name)
    robot = _load_full(spec.loader)
    model, data = robot.model, robot.model.createData()
    pin.forwardKinematics(model, data, _reference(robot, spec))
    chain_ids = {model.getJointId(j) for j in chain}
    other_ids = {model.getJointId(j) for j in other}
    world_from_robot = _placement(base)
    out = []
    for geometry in robot.visual_model.geometryObjects:
        points = shape_points(geometry.geometry)
        if points is None or len(points) < 4:
            continue
        supports = list(model.supports[geometry.parentJoint])
        held = [j for j in supports if j in chain_ids]
        if held:
            joint = held[-1]
            placement = data.oMi[joint].actInv(data.oMi[geometry.parentJoint] * geometry.placement)
            name_in_arm = model.names[joint]
        elif other_ids.isdisjoint(supports):
            placement = world_from_robot * data.oMi[geometry.parentJoint] * geometry.placement
            name_in_arm = None
        else:
            continue
        vertices, triangles = hull(points)
        vertices = (placement.rotation @ vertices.T).T + placement.translation
        out.append(LinkHull(geometry.name, name_in_arm, vertices, triangles))
    return tuple(out)


def system_hulls(system) -> dict[str, list[LinkHull]]:
    """The hulls of each arm of a 3-D system, and under ``"world"`` the links fixed in the world
    (drawn once for a two-armed robot, once per copy of a single-arm one); empty lists when the
    system's arms come from planar URDFs."""
    robots = (system.source or {}).get("robots")
    out: dict[str, list[LinkHull]] = {"left": [], "right": [], "world": []}
    if not robots:
        return out
    from ..robots import robot_spec

    same_robot = (
        robots["left"]["robot"] == robots["right"]["robot"]
        and not robot_spec(robots["left"]["robot"]).single_arm
    )
    for side in ("left", "right"):
        entry = robots[side]
        chain = tuple(system.arms[side].joint_names)
        other_side = "right" if side == "left" else "left"
        other = tuple(system.arms[other_side].joint_names) if same_robot else ()
        hulls = _robot_hulls(entry["robot"], tuple(entry["base"]), side, chain, other)
        for link in hulls:
            if link.joint is not None:
                out[side].append(link)
            elif not same_robot or side == "left":
                out["world"].append(link)
    return out
