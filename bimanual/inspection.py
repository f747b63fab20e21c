"""A readable report of a bimanual system: segments, inertias, shoulders, reach, target postures."""

from __future__ import annotations

import math

import numpy as np

from .choices import IkMethod
from .errors import UnreachablePoseError
from .system import SIDES, BimanualSystem
from .task import target_set


def arm_rows(system: BimanualSystem, side: str) -> list[str]:
    """One line per joint: type, link length to the next joint, link mass and inertia."""
    arm = system.arms[side]
    model = arm.model
    points = arm.joint_positions(np.zeros(arm.nq))
    rows = []
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        length = float(np.linalg.norm(points[j] - points[j - 1]))
        target = "to palm" if j == model.njoints - 1 else "to next"
        limits = (arm.lower[j - 1], arm.upper[j - 1])
        scale = 180 / math.pi if arm.kinds[j - 1] == "revolute" else 1.0
        unit = "deg" if scale != 1.0 else "m"
        rows.append(
            f"  {model.names[j]:<10} {arm.kinds[j - 1]:<9} {target:<8} {length:6.4f} m  "
            f"mass {inertia.mass:6.3f} kg  Izz {inertia.inertia[2, 2]:.5f} kg m^2  "
            f"limits [{limits[0] * scale:7.1f}, {limits[1] * scale:7.1f}] {unit}"
        )
    return rows


def describe_system(system: BimanualSystem) -> str:
    """The text printed by ``bimanual inspect``."""
    lines = []
    if system.subject is not None:
        s = system.subject
        lines.append(
            f"subject {s.name}: {s.height_m} m, {s.mass_kg} kg, {s.sex}; "
            f"shoulder distance {s.shoulder_distance:.3f} m (segments: de Leva 1996)"
        )
        for segment in s.segments().values():
            lines.append(
                f"  {segment.name:<10} length {segment.length:.4f} m, mass {segment.mass:.3f} kg, "
                f"centre of mass {segment.com:.4f} m from the proximal joint, "
                f"I_transverse {segment.inertia_transverse:.5f} kg m^2"
            )
    h = system.handle
    lines.append(
        f"object {h.name}: mass {h.mass} kg (weight {system.weight:.2f} N), Izz {h.inertia_zz} kg m^2, "
        f"palm distance w {h.width} m, palm half-width a {h.palm_half_width} m"
    )
    lines.append(
        f"friction mu {system.mu}, gravity {system.gravity} m/s^2, left palm carries "
        f"{100 * system.weight_share:.0f} % of the weight; static hold needs fint >= "
        f"{system.minimum_interaction_force():.2f} N"
    )
    for side in SIDES:
        arm = system.arms[side]
        x, y, yaw = arm.base
        lines.append(
            f"\n{side} arm: {arm.urdf.name}, shoulder at ({x:+.3f}, {y:+.3f}) m, yaw "
            f"{math.degrees(yaw):.1f} deg, palm frame {arm.palm_frame!r}, IK {arm.ik_method}"
        )
        lines += arm_rows(system, side)
        if arm.ik_method is IkMethod.CLOSED_FORM_3R:
            _, inner, outer = arm.reach_limits()
            lines.append(f"  wrist reach from the shoulder: {inner:.3f} to {outer:.3f} m")
    lines.append(
        "\ntargets (joint angles in deg; reach margin = reach - shoulder-to-wrist distance):"
    )
    for name, pose in target_set()["targets"].items():
        lines.append(f"  target {name} {tuple(round(v, 3) for v in pose)}")
        for side in SIDES:
            lines.append("    " + _target_line(system, side, np.array(pose)))
    return "\n".join(lines)


def _target_line(system: BimanualSystem, side: str, pose: np.ndarray) -> str:
    arm = system.arms[side]
    palm = np.array(system.palm_pose(pose, side)).ravel()
    try:
        q = arm.ik(palm, f"target {tuple(pose)}")
    except UnreachablePoseError as error:
        return f"{side:<5}: unreachable: {error}"
    angles = ", ".join(
        f"{math.degrees(v):7.1f}" if kind == "revolute" else f"{v:7.3f}"
        for v, kind in zip(q, arm.kinds)
    )
    text = f"{side:<5}: q = [{angles}]  joint-limit margin {math.degrees(arm.limit_margin(q).min()):5.1f} deg"
    if arm.ik_method is IkMethod.CLOSED_FORM_3R:
        shoulder, _, outer = arm.reach_limits()
        margin = outer - float(np.linalg.norm(arm.wrist_centre(palm) - shoulder))
        text += f"  reach margin {margin:.3f} m"
    return text
