"""Robot arms from example-robot-data, reduced to the chains that hold the handle.

A `RobotSpec` says, for one robot of example-robot-data, which chain is each arm (the joints
from the arm's first joint to its palm link), which frame is the palm and how the contact frame
sits on it, which configuration the locked joints (fingers, head, legs, torso, the other arm, a
floating base) keep, and where the robot stands in the toolkit's world frame, so that the handle
plane ``z = 0`` and the targets 1-4 are reachable. `load_arm` returns the arm as a placed
`pinocchio.Model` with a ``palm_contact`` frame.

Contact frame (the docs' conventions, 3-D): origin at the centre of the palm's flat contact
surface, ``x`` along the inward normal (into the handle), ``z`` along the palm's "up" direction
when it holds the handle; the palm rectangle spans ``y`` (half-size ``a``) and ``z`` (``b``).

Robots that work out of the box (`ROBOTS`):

============ ============================ ===================================================
name         arms                         placement in the world (handle plane ``z = 0``)
============ ============================ ===================================================
``baxter``   both arms of one robot       base 0.20 m behind the world origin, handle plane
             (palm: ``*_hand_link``,      0.10 m above the base frame (just below the arm
             flange face, fingers locked)  mounts); robot x forward = world y
``panda``    one arm per robot; two are   default bases ``(-0.55, 0.25, -0.20, 0)`` (left)
             placed with ``bases``        and ``(0.55, 0.25, -0.20, pi)`` (right): each base
             (palm: ``panda_hand``, the   0.20 m below the handle plane, beside the targets
             hand's face, fingers locked)
``human``    both arms of the whole-body  shoulders at ``x = -+0.21``, ``y = 0``, handle at
             model (shoulder 3, elbow 2,   shoulder height as in the paper; pelvis, legs, spine,
             wrist 2; palm on ``*_hand``)  neck and clavicles locked at the neutral pose
============ ============================ ===================================================

The human model's arms can be resized to a subject (`scale_human_arm`, de Leva 1996 as the
planar arms): ``bm.from_robot("human", subject="models/subjects/default.toml")``.

To add a robot, add a `RobotSpec` to `ROBOTS`: the example-robot-data name, for each arm the
first joint of its chain, the palm link, the contact frame on it (rotation whose columns are the
contact axes in the link frame, and offset), a nominal configuration for the IK, and the
robot's placement in the world.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from .arm import place_in_world
from .errors import FrameNotFound, InputError, ModelError

SIDES = ("left", "right")
PALM_CONTACT_FRAME = "palm_contact"


def rotation_z(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _columns(x, y, z) -> np.ndarray:
    return np.column_stack([np.asarray(x, float), np.asarray(y, float), np.asarray(z, float)])


# contact axes for a hand whose approach axis (out of the flange) is its link's +z
APPROACH_Z = _columns([0, 0, 1], [1, 0, 0], [0, 1, 0])


@dataclass(frozen=True)
class ArmSpec:
    """One arm of a robot.

    Attributes:
        first_joint: name of the first joint of the chain (the shoulder); the chain runs from it
            to the palm link, every other joint is locked.
        palm_link: name of the frame the palm is fixed to.
        contact_rotation: 3x3, columns = contact-frame axes (normal, tangent, up) in the link.
        contact_offset: contact-frame origin in the link frame [m].
        nominal: joint values of the chain from which the IK starts (rad), in chain order.
    """

    first_joint: str
    palm_link: str
    contact_rotation: np.ndarray
    contact_offset: tuple[float, float, float]
    nominal: tuple[float, ...]


@dataclass(frozen=True)
class RobotSpec:
    """A robot of example-robot-data and how its arms hold the handle.

    Attributes:
        name: registry name.
        loader: name for ``example_robot_data.load``.
        arms: ``{"left": ArmSpec, "right": ArmSpec}``; a single-arm robot has one entry
            ``"arm"`` and is placed twice with ``bases``.
        placement: ``(x, y, z, yaw)`` of the robot's root in the world (two-armed robots).
        default_bases: ``((x, y, z, yaw), (x, y, z, yaw))`` of a single-arm robot's two copies.
        locked: values of locked joints that differ from the neutral configuration.
        note: where the handle sits relative to the robot (documentation).
    """

    name: str
    loader: str
    arms: dict[str, ArmSpec]
    placement: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    default_bases: tuple | None = None
    locked: dict[str, float] = field(default_factory=dict)
    note: str = ""

    @property
    def single_arm(self) -> bool:
        return "arm" in self.arms


ROBOTS: dict[str, RobotSpec] = {
    "baxter": RobotSpec(
        name="baxter",
        loader="baxter",
        arms={
            side: ArmSpec(
                first_joint=f"{side}_s0",
                palm_link=f"{side}_hand_link",
                contact_rotation=APPROACH_Z,
                contact_offset=(0.0, 0.0, 0.0),
                nominal=(sign * 0.5, -0.6, sign * -0.6, 1.6, sign * 0.5, 0.9, 0.0),
            )
            for side, sign in (("left", 1.0), ("right", -1.0))
        },
        # robot x forward -> world y; base 0.20 m behind the world origin, 0.10 m below the plane
        placement=(0.0, -0.20, -0.10, math.pi / 2),
        note="handle plane 0.10 m above Baxter's base frame (just below the arm mounts), "
        "targets 0.55-0.75 m in front of its base",
    ),
    "panda": RobotSpec(
        name="panda",
        loader="panda",
        arms={
            "arm": ArmSpec(
                first_joint="panda_joint1",
                palm_link="panda_hand",
                contact_rotation=APPROACH_Z,
                contact_offset=(0.0, 0.0, 0.0),
                nominal=(0.0, 0.3, 0.0, -2.0, 0.0, 2.3, 0.8),
            )
        },
        default_bases=((-0.55, 0.25, -0.20, 0.0), (0.55, 0.25, -0.20, math.pi)),
        locked={"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02},
        note="two Pandas facing each other across the targets, bases 0.20 m below the handle "
        "plane, 1.10 m apart",
    ),
    "human": RobotSpec(
        name="human",
        loader="human",
        arms={
            # hand frame at the neutral pose: x forward, y up, z to the model's right; the palm
            # faces the body's midline, its centre 0.07 m distal (-y) to the wrist
            "left": ArmSpec(
                first_joint="left_shoulder_Z",
                palm_link="left_hand",
                contact_rotation=_columns([0, 0, 1], [0, -1, 0], [1, 0, 0]),
                contact_offset=(0.0, -0.07, 0.0),
                nominal=(0.0, 0.0, 1.2, 0.8, 0.3, 0.0, 0.0),
            ),
            "right": ArmSpec(
                first_joint="right_shoulder_Z",
                palm_link="right_hand",
                contact_rotation=_columns([0, 0, -1], [0, 1, 0], [1, 0, 0]),
                contact_offset=(0.0, -0.07, 0.0),
                nominal=(0.0, 0.0, 1.2, 0.8, 0.3, 0.0, 0.0),
            ),
        },
        placement=(0.0, -0.008, -0.324, math.pi / 2),
        note="shoulder joint centres at x = -+0.21 m, y = 0, the handle at shoulder height",
    ),
}


def robot_spec(name: str) -> RobotSpec:
    """The registry entry ``name``; an unknown name lists the known robots."""
    if not isinstance(name, str) or name not in ROBOTS:
        raise InputError(f"unknown robot {name!r}; known robots: {', '.join(sorted(ROBOTS))}")
    return ROBOTS[name]


@functools.lru_cache(maxsize=4)
def _load_full(loader: str):
    """example-robot-data's robot, loaded once per process: its loader also builds the visual
    and collision meshes (about 3 s for Baxter), and both arms of a robot come from one load."""
    import example_robot_data

    try:
        return example_robot_data.load(loader)
    except Exception as error:  # noqa: BLE001 - loader errors are of many kinds
        raise ModelError(f"example-robot-data cannot load {loader!r}: {error}") from None


def _placement(values) -> pin.SE3:
    x, y, z, yaw = (float(v) for v in values)
    return pin.SE3(rotation_z(yaw), np.array([x, y, z]))


def check_base(values, label: str) -> tuple[float, float, float, float]:
    """A base placement ``(x, y, z, yaw)`` of four finite numbers."""
    try:
        array = np.asarray(values, dtype=float).ravel()
    except (TypeError, ValueError):
        raise InputError(f"{label} must be four numbers x, y, z, yaw; got {values!r}") from None
    if array.size != 4 or not np.all(np.isfinite(array)):
        raise InputError(f"{label} must be four finite numbers x, y, z, yaw; got {values!r}")
    return tuple(float(v) for v in array)


def reduce_to_chain(
    model: pin.Model, first_joint: str, palm_link: str, reference: np.ndarray, label: str
) -> pin.Model:
    """``model`` with every joint locked (at ``reference``) but the chain from ``first_joint``
    to the parent joint of ``palm_link``. A floating base is locked like any other joint."""
    if not model.existFrame(palm_link):
        raise FrameNotFound(palm_link, label, [f.name for f in model.frames])
    if not model.existJointName(first_joint):
        raise ModelError(
            f"{label}: joint {first_joint!r} not found; joints: {', '.join(model.names[1:])}"
        )
    first = model.getJointId(first_joint)
    support = list(model.supports[model.frames[model.getFrameId(palm_link)].parentJoint])
    if first not in support:
        raise ModelError(f"{label}: {palm_link!r} is not moved by joint {first_joint!r}")
    chain = support[support.index(first) :]
    locked = [j for j in range(1, model.njoints) if j not in chain]
    return pin.buildReducedModel(model, locked, reference)


def add_contact_frame(model: pin.Model, palm_link: str, rotation, offset) -> int:
    """Add the ``palm_contact`` frame on ``palm_link`` (rotation columns = contact axes)."""
    link = model.frames[model.getFrameId(palm_link)]
    rotation = np.asarray(rotation, dtype=float)
    if not np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-9) or np.linalg.det(rotation) < 0:
        raise ModelError(f"contact rotation on {palm_link!r} is not a rotation matrix")
    placement = link.placement * pin.SE3(rotation, np.asarray(offset, dtype=float))
    frame = pin.Frame(PALM_CONTACT_FRAME, link.parentJoint, placement, pin.FrameType.OP_FRAME)
    return model.addFrame(frame)


@dataclass
class RobotArm:
    """One arm taken out of a robot: a placed model with a ``palm_contact`` frame.

    Attributes:
        side: ``"left"`` or ``"right"``.
        model: the reduced, placed `pinocchio.Model` (only the arm's joints).
        nominal: IK start configuration.
        robot: registry name; ``urdf``: the URDF file it came from; ``base``: the placement.
    """

    side: str
    model: pin.Model
    nominal: np.ndarray
    robot: str
    urdf: str
    base: tuple[float, float, float, float]


def load_arm(name: str, side: str, base=None, subject=None) -> RobotArm:
    """Arm ``side`` of robot ``name`` (single-arm robots: the robot placed at ``base``); the
    human model resized to ``subject`` (a `Subject`, see `scale_human_arm`) when given.

    Raises:
        InputError: unknown robot name (lists the known ones), a malformed base, a subject for
            a robot other than ``human``.
        ModelError: a palm frame or joint not in the model, an unsupported joint type.
    """
    spec = robot_spec(name)
    if subject is not None and spec.name != "human":
        raise InputError(f"a subject resizes the human model only, not robot {name!r}")
    if side not in SIDES:
        raise InputError(f"side must be 'left' or 'right', got {side!r}")
    robot = _load_full(spec.loader)
    model = pin.Model(robot.model)  # a copy: the cached robot's model stays as loaded
    reference = pin.neutral(model)
    for joint, value in spec.locked.items():
        if model.existJointName(joint):
            reference[model.joints[model.getJointId(joint)].idx_q] = value
    arm = spec.arms["arm" if spec.single_arm else side]
    if spec.single_arm:
        default = spec.default_bases[SIDES.index(side)]
        base = check_base(default if base is None else base, f"{side} base")
    else:
        if base is not None:
            raise InputError(f"robot {name!r} has both arms on one base; bases cannot be given")
        base = spec.placement
    reduced = reduce_to_chain(model, arm.first_joint, arm.palm_link, reference, f"{name} {side}")
    from .symbolic import joint_kinds

    joint_kinds(reduced)  # an unsupported joint type is a ModelError naming it
    if reduced.nq != len(arm.nominal):
        raise ModelError(
            f"{name} {side}: chain has {reduced.nq} joints, nominal {len(arm.nominal)}"
        )
    add_contact_frame(reduced, arm.palm_link, arm.contact_rotation, arm.contact_offset)
    placed = place_in_world(reduced, _placement(base))
    if subject is not None:
        placed = scale_human_arm(placed, side, subject)
    placed.name = f"{name}_{side}"
    return RobotArm(side, placed, np.array(arm.nominal, dtype=float), name, robot.urdf, base)


# the human model's arm segments: (de Leva segment, joint whose body it is, distal joint or None
# for the hand, whose distal end is the palm contact frame)
HUMAN_SEGMENTS = (
    ("upper_arm", "shoulder_Y", "elbow_Z"),
    ("forearm", "elbow_Y", "wrist_Z"),
    ("hand", "wrist_X", None),
)


def scale_human_arm(model: pin.Model, side: str, subject) -> pin.Model:
    """A copy of the human model's placed arm resized to ``subject`` by de Leva (1996), as the
    planar arms are (`bimanual.anthropometry`): each segment's length (the next joint's
    placement, or the palm contact centre at ``palm_fraction`` of the hand), mass, centre of
    mass on the segment's axis at de Leva's fraction from the proximal joint, and inertia
    ``diag(I_sagittal, I_longitudinal, I_transverse)`` in the body axes (x forward, y along the
    segment, z lateral at the neutral pose); the shoulder joint centres ``subject.shoulder_distance``
    apart. The joint axes and the handle height (shoulder height) stay the model's."""
    scaled = pin.Model(model)
    segments = subject.segments()
    contact = scaled.getFrameId(PALM_CONTACT_FRAME)
    for name, body_joint, distal in HUMAN_SEGMENTS:
        segment = segments[name]
        body = scaled.getJointId(f"{side}_{body_joint}")
        if distal is not None:
            joint = scaled.getJointId(f"{side}_{distal}")
            vector = scaled.jointPlacements[joint].translation
        else:
            vector = scaled.frames[contact].placement.translation
        axis = vector / np.linalg.norm(vector)
        if abs(abs(axis[1]) - 1.0) > 1e-6:
            raise ModelError(f"human {side} {name}: the segment is not along its body's y axis")
        length = segment.length if distal is not None else subject.palm_position_on_hand()
        if distal is not None:
            placement = scaled.jointPlacements[joint].copy()
            placement.translation = axis * length
            scaled.jointPlacements[joint] = placement
        else:
            frame = scaled.frames[contact]
            frame.placement = pin.SE3(frame.placement.rotation, axis * length)
            scaled.frames[contact] = frame
        inertia = np.diag(
            [segment.inertia_sagittal, segment.inertia_longitudinal, segment.inertia_transverse]
        )
        scaled.inertias[body] = pin.Inertia(segment.mass, axis * segment.com, inertia)
    shoulder = scaled.getJointId(f"{side}_shoulder_Z")
    placement = scaled.jointPlacements[shoulder].copy()
    sign = -1.0 if side == "left" else 1.0
    placement.translation = np.array(
        [sign * subject.shoulder_distance / 2, *placement.translation[1:]]
    )
    scaled.jointPlacements[shoulder] = placement
    return scaled
