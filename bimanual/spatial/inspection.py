"""Text description of a 3-D system (``bimanual inspect --robot NAME``)."""

from __future__ import annotations

import math

import numpy as np

from ..errors import UnreachablePoseError
from ..task import target_set
from .system import SIDES, SpatialSystem


def describe_spatial_system(system: SpatialSystem) -> str:
    """Arms (robot, base, joints and their limits, palm frame), handle, and for every shipped
    target whether each palm reaches it (IK) and how far its joints stay from their limits."""
    lines = []
    robots = system.source.get("robots", {})
    for side in SIDES:
        arm = system.arms[side]
        where = robots.get(side, {})
        base = where.get("base")
        placed = (
            f"base x={base[0]:+.3f} y={base[1]:+.3f} z={base[2]:+.3f} m, "
            f"yaw={math.degrees(base[3]):+.1f} deg"
            if base
            else "placed as in its model"
        )
        lines.append(f"{side} arm: {where.get('robot', 'model')} ({placed})")
        redundant = " (1 redundant)" if arm.redundancy else ""
        lines.append(f"  palm frame {arm.palm_frame!r}, {arm.nq} joints{redundant}")
        for j, name in enumerate(arm.joint_names):
            lines.append(
                f"  {name:<20} [{math.degrees(arm.lower[j]):+7.1f}, {math.degrees(arm.upper[j]):+7.1f}] deg"
                f"  |qd| <= {arm.velocity_limit[j]:.2f} rad/s  |tau| <= {arm.effort_limit[j]:.0f} N m"
            )
    handle = system.handle
    lines.append(
        f"handle: {handle.mass:.2f} kg, palms {handle.width:.3f} m apart, palm rectangle "
        f"{2 * handle.palm_half_width:.3f} x {2 * system.palm_half_height:.3f} m, mu = {system.mu:g}"
    )
    moves = {
        "plane": "in the horizontal plane, held level by the palms (p = x, y, phi)",
        "se3": "free in SE(3), gravity along -z (p = x, y, phi, z, pitch, roll)",
    }
    lines.append(f"handle motion: {moves[system.motion.name]}")
    lines.append("targets (handle plane z = 0):")
    for key, pose in sorted(target_set()["targets"].items()):
        cells = []
        for side in SIDES:
            arm = system.arms[side]
            try:
                q = arm.ik(system.palm_target_se3(system.motion.embed(pose), side))
                margin = float(np.min(np.minimum(q - arm.lower, arm.upper - q)))
                cells.append(
                    f"{side} reaches it, joints >= {math.degrees(margin):.1f} deg from limits"
                )
            except UnreachablePoseError as error:
                cells.append(f"{side} does not reach it ({error.distance_m:.3f} m short)")
        lines.append(f"  {key} ({pose[0]:+.2f}, {pose[1]:+.2f}): " + "; ".join(cells))
    return "\n".join(lines)
