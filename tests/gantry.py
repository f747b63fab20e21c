"""Test models: Cartesian gantry arms (PPR chains) written with yourdfpy."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import yourdfpy

from bimanual.urdf_writer import write_urdf


def _origin(x=0.0, y=0.0, yaw=0.0):
    t = np.eye(4)
    t[:2, :2] = [[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]]
    t[:2, 3] = [x, y]
    return t


def gantry_robot(side: str, width: float, mass: float = 0.0) -> yourdfpy.Robot:
    """Prismatic x, prismatic y, revolute z at the object centre; palm at -+ w/2."""
    sign = -1.0 if side == "left" else 1.0

    def link(name):
        if mass <= 0:
            return yourdfpy.Link(name=name)
        return yourdfpy.Link(
            name=name,
            inertial=yourdfpy.Inertial(origin=_origin(), mass=mass, inertia=np.eye(3) * 1e-3),
        )

    links = [yourdfpy.Link(name="base"), link("carriage_x"), link("carriage_y"), link("tool")]
    links.append(yourdfpy.Link(name="palm"))
    limit = yourdfpy.Limit(effort=100.0, velocity=10.0, lower=-2.0, upper=2.0)
    joints = [
        yourdfpy.Joint(
            "slide_x",
            "prismatic",
            "base",
            "carriage_x",
            _origin(),
            np.array([1.0, 0, 0]),
            limit=limit,
        ),
        yourdfpy.Joint(
            "slide_y",
            "prismatic",
            "carriage_x",
            "carriage_y",
            _origin(),
            np.array([0, 1.0, 0]),
            limit=limit,
        ),
        yourdfpy.Joint(
            "turn", "revolute", "carriage_y", "tool", _origin(), np.array([0, 0, 1.0]), limit=limit
        ),
        yourdfpy.Joint(
            "palm_joint",
            "fixed",
            "tool",
            "palm",
            _origin(sign * width / 2, 0.0, 0.0 if side == "left" else math.pi),
        ),
    ]
    return yourdfpy.Robot(name=f"gantry_{side}", links=links, joints=joints)


def write_gantry_system(folder: Path, width: float = 0.30, mass: float = 0.0) -> Path:
    """A system.json whose arms are gantries with bases at the world origin."""
    import json

    for side in ("left", "right"):
        write_urdf(gantry_robot(side, width, mass), folder / f"gantry_{side}.urdf")
    description = {
        "arms": {
            side: {"urdf": f"gantry_{side}.urdf", "base": [0.0, 0.0, 0.0], "palm_frame": "palm"}
            for side in ("left", "right")
        },
        "object": {"mass": 0.85, "inertia_zz": 0.0068, "width": width, "palm_half_width": 0.04},
        "mu": 1.0,
        "gravity": 9.81,
        "weight_share": 0.5,
    }
    path = folder / "system.json"
    path.write_text(json.dumps(description))
    return path


def rpr_robot(name: str = "rpr") -> yourdfpy.Robot:
    """Revolute shoulder, prismatic extension (0-0.4 m), revolute wrist: no closed-form IK here."""

    def link(link_name):
        return yourdfpy.Link(
            name=link_name,
            inertial=yourdfpy.Inertial(origin=_origin(), mass=1.0, inertia=np.eye(3) * 1e-2),
        )

    def limit(lower, upper):
        return yourdfpy.Limit(effort=100.0, velocity=10.0, lower=lower, upper=upper)

    z, x = np.array([0, 0, 1.0]), np.array([1.0, 0, 0])
    links = [
        yourdfpy.Link(name="base"),
        link("a"),
        link("b"),
        link("c"),
        yourdfpy.Link(name="palm"),
    ]
    joints = [
        yourdfpy.Joint("j1", "revolute", "base", "a", _origin(), z, limit=limit(-1.5, 1.5)),
        yourdfpy.Joint("j2", "prismatic", "a", "b", _origin(0.2), x, limit=limit(0.0, 0.4)),
        yourdfpy.Joint("j3", "revolute", "b", "c", _origin(0.1), z, limit=limit(-1.5, 1.5)),
        yourdfpy.Joint("palm_joint", "fixed", "c", "palm", _origin(0.05)),
    ]
    return yourdfpy.Robot(name=name, links=links, joints=joints)
