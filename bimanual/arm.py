"""One arm: a URDF chain placed in the world, its palm frame, its kinematics and dynamics terms.

The arm's model is Pinocchio's, with the chain's root moved to its base placement
``[x, y, yaw]`` (shoulder height is the world's z = 0). Every quantity is in world axes:

- palm pose ``c = [x, y, yaw]`` (palm frame origin and the heading of its x axis, the normal
  into the object);
- planar palm Jacobian ``J`` (3 x n): rows ``v_x, v_y, omega_z`` of the ``LOCAL_WORLD_ALIGNED``
  frame Jacobian;
- joint-space inertia ``M`` and nonlinear effects ``h = C qd + g``;
- palm acceleration drift ``Jdot qd`` (the classical palm acceleration at ``qdd = 0``).

Inverse kinematics maps a palm pose to joint angles: in closed form for planar chains of three
revolute joints about the vertical (the anatomical elbow branch is the one whose elbow angle
lies inside the URDF limits), and by `NEWTON_STEPS` unrolled Newton steps for other chains (plain
expressions, so that their NLP can be compiled to C).

Every number of the arm (the model's placements and inertias, the closed-form IK's link
geometry, the Newton IK's start) is a symbol of the arm's `ParameterTable`: the ``*_parametric``
functions take its vector ``theta`` as their last input, and `theta_values` is this arm's value.
`kinematics`, `dynamics` and `ik_function` are the same functions with ``theta`` fixed.

Reading and placing the URDF: `bimanual.urdf_reader`; the IK's math: `bimanual.inverse_kinematics`.
"""

from __future__ import annotations

import functools
import math
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin

from . import inverse_kinematics as _ik
from .choices import IkMethod
from .errors import ModelError, UnreachablePoseError
from .inverse_kinematics import MAX_NEWTON_STEPS, NEWTON_SAMPLES, yaw_of
from .parameters import ParameterTable
from .symbolic import joint_kinds, symbolic_model
from .urdf_reader import check_urdf_inertials, load_urdf_model, place_in_world, place_model

__all__ = [
    "MAX_NEWTON_STEPS",
    "NEWTON_SAMPLES",
    "PLANARITY_TOLERANCE",
    "Arm",
    "check_urdf_inertials",
    "load_urdf_model",
    "place_in_world",
    "place_model",
]

PLANARITY_TOLERANCE = 1e-9


class Arm:
    """An arm of the bimanual system.

    Args:
        name: ``"left"`` or ``"right"`` (used in messages).
        urdf: path of the arm's URDF file.
        base: placement ``[x, y, yaw]`` of the chain's root in the world [m, m, rad].
        palm_frame: name of the frame welded to the object.
    """

    def __init__(
        self,
        name: str,
        urdf: str | Path,
        base: tuple[float, float, float],
        palm_frame: str = "palm",
    ):
        self.name = name
        self.urdf = Path(urdf)
        base = tuple(float(b) for b in base)
        if len(base) != 3 or not all(math.isfinite(b) for b in base):
            raise ModelError(f"arms.{name}.base must be three finite numbers [x, y, yaw]")
        self.base = base
        self.palm_frame = palm_frame
        self.model = place_model(load_urdf_model(urdf, f"arms.{name}.urdf"), base)
        self.urdf_text = self.urdf.read_text()  # kept: the file may be temporary
        self.kinds = joint_kinds(self.model)
        self.parameters = ParameterTable(prefix=name)
        self.symbolic = symbolic_model(self.model, self.parameters)
        self.palm_id = self.symbolic.frame_id(palm_frame)
        self.nq = self.model.nv
        if self.nq != 3:
            raise ModelError(
                f"arms.{name}: {self.urdf.name} has {self.nq} joints; the closed chain needs exactly "
                "3 (the object's x, y, phi) so that the palm Jacobian is square"
            )
        self.lower = np.array(self.model.lowerPositionLimit, dtype=float)
        self.upper = np.array(self.model.upperPositionLimit, dtype=float)
        self._build_terms()
        self._check_planar()
        self._build_ik()
        self.theta_values = self.parameters.values
        theta = self.parameters.symbols
        self.kinematics_parametric = ca.Function(
            f"{name}_kinematics_parametric",
            [self._q, theta],
            self._kinematics_out,
            ["q", "theta"],
            self.kinematics.name_out(),
        )
        self.dynamics_parametric = ca.Function(
            f"{name}_dynamics_parametric",
            [self._q, self._qd, theta],
            self._dynamics_out,
            ["q", "qd", "theta"],
            self.dynamics.name_out(),
        )
        self.ik_parametric = ca.Function(
            f"{name}_ik_parametric",
            [self._pose, theta],
            [self._ik_out],
            ["palm_pose", "theta"],
            ["q"],
        )

    def __reduce__(self):
        """Pickled as its URDF text, base and palm frame (`arm_from_urdf_text`): its CasADi
        functions are built again, from the same text, so that they compute the same numbers."""
        arguments = (self.name, self.urdf_text, str(self.urdf), self.base, self.palm_frame)
        return (arm_from_urdf_text, arguments)

    # -- per-arm CasADi functions ------------------------------------------------------------

    def _fixed(self, expressions: list) -> list:
        """``expressions`` with the table's symbols so far replaced by this arm's values."""
        values = ca.DM(self.parameters.values)
        return ca.substitute(expressions, [self.parameters.symbols], [values])

    def _build_terms(self) -> None:
        q = self._q = ca.SX.sym("q", self.nq)
        qd = self._qd = ca.SX.sym("qd", self.nq)
        rotation, position = self.symbolic.frame_placement(q, self.palm_id)
        jacobian6 = self.symbolic.frame_jacobian(q, self.palm_id)
        rows = [0, 1, 5]
        pose = ca.vertcat(position[0], position[1], yaw_of(rotation))
        self._kinematics_out = [
            pose,
            jacobian6[rows, :],
            position[2],
            rotation[2, 2],
            jacobian6[[2, 3, 4], :],
        ]
        self._kinematics_symbolic = ca.Function(  # of the table's symbols so far (for the IK)
            "kinematics_symbolic", [q, self.parameters.symbols], self._kinematics_out
        )
        self.kinematics = ca.Function(
            f"{self.name}_kinematics",
            [q],
            self._fixed(self._kinematics_out),
            ["q"],
            ["palm_pose", "jacobian", "palm_z", "palm_zz", "out_of_plane"],
        )
        drift = self.symbolic.frame_classical_acceleration(
            q, qd, ca.SX.zeros(self.nq), self.palm_id
        )
        self._dynamics_out = [
            self.symbolic.mass_matrix(q),
            self.symbolic.nonlinear_effects(q, qd),
            drift[rows],
        ]
        self.dynamics = ca.Function(
            f"{self.name}_dynamics",
            [q, qd],
            self._fixed(self._dynamics_out),
            ["q", "qd"],
            ["mass_matrix", "nonlinear_effects", "palm_drift"],
        )

    def _reference_configuration(self) -> np.ndarray:
        """Mid-range joint angles (0 for an unlimited joint)."""
        finite = np.isfinite(self.lower) & np.isfinite(self.upper) & (self.upper - self.lower < 1e3)
        return np.where(finite, 0.5 * (self.lower + self.upper), 0.0)

    def _check_planar(self) -> None:
        rng = np.random.default_rng(0)
        reference = self._reference_configuration()
        for _ in range(5):
            q = reference + rng.uniform(-0.5, 0.5, self.nq)
            _, _, palm_z, palm_zz, out_of_plane = self.kinematics(q)
            bad = abs(float(palm_z)) > 1e-6 or abs(float(palm_zz) - 1) > PLANARITY_TOLERANCE
            if bad or np.abs(np.array(out_of_plane)).max() > PLANARITY_TOLERANCE:
                raise ModelError(
                    f"arms.{self.name}: palm frame {self.palm_frame!r} of {self.urdf.name} does not "
                    "move in the horizontal plane z = 0 with its z axis up (joint axes must be "
                    "vertical for revolute joints and horizontal for prismatic ones)"
                )

    # -- inverse kinematics --------------------------------------------------------------------

    def _is_planar_3r(self) -> bool:
        return _ik.is_planar_3r(self.model, self.kinds, self.palm_id)

    def _build_ik(self) -> None:
        pose = self._pose = ca.SX.sym("palm_pose", 3)
        if self._is_planar_3r():
            self.ik_method = IkMethod.CLOSED_FORM_3R
            geometry = self._ik_geometry()
            candidates = [self._closed_form_ik(pose, branch, geometry) for branch in (1.0, -1.0)]
            reference = self._reference_configuration()
            palm = np.array(self.kinematics(reference)[0]).ravel()
            errors = [
                np.abs(
                    np.array(ca.Function("c", [pose], self._fixed([c]))(palm)).ravel() - reference
                ).max()
                for c in candidates
            ]
            self.elbow_branch = 1.0 if errors[0] <= errors[1] else -1.0
            q = candidates[0] if self.elbow_branch > 0 else candidates[1]
        else:
            self.ik_method = IkMethod.NEWTON
            self.elbow_branch = 0.0
            q = self._newton_ik(pose)
        self._ik_out = q
        self.ik_function = ca.Function(
            f"{self.name}_ik", [pose], self._fixed([q]), ["palm_pose"], ["q"]
        )

    def _newton_residual(self, q, pose):
        return _ik.newton_residual(self.kinematics, q, pose)

    def newton_steps_needed(self) -> int:
        """Newton steps that reach every sampled configuration's palm pose from the mid-range
        start (to 1e-12), and half as many again (at least two) for the poses between the
        samples; at most `MAX_NEWTON_STEPS` (`bimanual.inverse_kinematics.newton_steps_needed`).

        A chain whose kinematics is linear in its joints (a gantry) needs a step or two; a
        revolute-prismatic-revolute chain over its whole range about ten.
        """
        return _ik.newton_steps_needed(
            self.kinematics, self._reference_configuration(), self.lower, self.upper
        )

    def _newton_ik(self, pose):
        """Joint angles for a palm pose by `newton_steps` Newton steps, unrolled.

        ``q_{k+1} = q_k - J(q_k)^-1 r(q_k)`` with ``r = [palm position - target, wrapped yaw
        error]``, from the mid-range configuration, as many steps as `newton_steps_needed`.
        Unrolled, the steps are plain expressions (a CasADi ``rootfinder`` cannot be generated
        as C code), so the NLP of any chain can be compiled. `ik` checks the pose the result
        reaches, so a pose Newton does not reach is an `UnreachablePoseError`, never a wrong
        closure.
        """
        self.newton_steps = self.newton_steps_needed()
        return _ik.newton_ik(
            pose,
            self.newton_steps,
            self._kinematics_symbolic,
            self.parameters,
            self._reference_configuration(),
        )

    @functools.cached_property
    def _zero_geometry(self):
        """Joint centres, palm position and yaw at ``q = 0``; the sign of each axis along +z."""
        return _ik.zero_geometry(self.model, self.palm_id)

    def _ik_geometry(self) -> dict[str, ca.SX]:
        """The closed-form IK's link geometry at ``q = 0`` as symbols of the arm's table
        (`bimanual.inverse_kinematics.ik_geometry`)."""
        return _ik.ik_geometry(self.parameters, self._zero_geometry)

    def _closed_form_ik(self, pose, branch: float, geometry: dict[str, ca.SX]):
        """Joint angles of a planar 3R arm for a palm pose, on one elbow ``branch`` (+1 or -1)
        (`bimanual.inverse_kinematics.closed_form_ik`)."""
        return _ik.closed_form_ik(pose, branch, geometry, self._zero_geometry[3])

    def reach_limits(self) -> tuple[np.ndarray, float, float]:
        """Shoulder centre and the min/max distance from it to the wrist centre (planar 3R)."""
        return _ik.reach_limits(self._zero_geometry)

    def wrist_centre(self, palm_pose: np.ndarray) -> np.ndarray:
        return _ik.wrist_centre(self._zero_geometry, palm_pose)

    def ik(self, palm_pose, what: str = "pose", check_limits: bool = True) -> np.ndarray:
        """Joint angles [rad or m] that put the palm at ``palm_pose``, checked.

        Raises `UnreachablePoseError` naming the arm, and by how much the pose is out of
        reach or which joint limit it passes.
        """
        palm_pose = np.asarray(palm_pose, dtype=float).ravel()
        if self.ik_method is IkMethod.CLOSED_FORM_3R:
            shoulder, inner, outer = self.reach_limits()
            distance = float(np.linalg.norm(self.wrist_centre(palm_pose) - shoulder))
            if distance > outer:
                raise UnreachablePoseError(
                    f"{what} is out of reach of the {self.name} arm: its wrist would be "
                    f"{distance:.3f} m from the shoulder, {distance - outer:.3f} m beyond the "
                    f"{outer:.3f} m reach",
                    self.name,
                    distance - outer,
                )
            if distance < inner:
                raise UnreachablePoseError(
                    f"{what} is too close to the {self.name} shoulder: wrist "
                    f"{distance:.3f} m away, {inner - distance:.3f} m inside the {inner:.3f} m "
                    "minimum",
                    self.name,
                    inner - distance,
                )
        q = np.array(self.ik_function(palm_pose)).ravel()
        achieved = np.array(self.kinematics(q)[0]).ravel() if np.all(np.isfinite(q)) else None
        if (
            achieved is None
            or np.abs(achieved[:2] - palm_pose[:2]).max() > 1e-7
            or abs(math.remainder(achieved[2] - palm_pose[2], 2 * math.pi)) > 1e-7
        ):
            raise UnreachablePoseError(
                f"{what} is out of reach of the {self.name} arm ({self.ik_method} IK found no "
                "joint angles that place the palm there)",
                self.name,
            )
        if check_limits:
            self.check_limits(q, what)
        return q

    def check_limits(self, q: np.ndarray, what: str = "pose", tolerance: float = 1e-9) -> None:
        """Raise `UnreachablePoseError` if ``q`` passes a joint limit of the URDF."""
        for i in range(self.nq):
            name = self.model.names[i + 1]
            if q[i] < self.lower[i] - tolerance or q[i] > self.upper[i] + tolerance:
                excess = self.lower[i] - q[i] if q[i] < self.lower[i] else q[i] - self.upper[i]
                unit = "deg" if self.kinds[i] == "revolute" else "m"
                scale = 180 / math.pi if unit == "deg" else 1.0
                raise UnreachablePoseError(
                    f"{what} needs {self.name} joint {name!r} at {q[i] * scale:.1f} {unit}, "
                    f"{excess * scale:.1f} {unit} beyond its limits "
                    f"[{self.lower[i] * scale:.1f}, {self.upper[i] * scale:.1f}] {unit}",
                    self.name,
                    float(excess),
                )

    def limit_margin(self, q: np.ndarray) -> np.ndarray:
        """Distance of each joint to its nearest limit (negative when outside)."""
        return np.minimum(q - self.lower, self.upper - q)

    def joint_positions(self, q: np.ndarray) -> np.ndarray:
        """World ``(x, y)`` of every joint origin and of the palm, from the root outwards."""
        data = self.model.createData()
        pin.framesForwardKinematics(self.model, data, np.asarray(q, dtype=float))
        points = [data.oMi[j].translation[:2] for j in range(1, self.model.njoints)]
        points.append(data.oMf[self.palm_id].translation[:2])
        return np.array(points)


def arm_from_urdf_text(
    name: str, urdf_text: str, urdf: str, base: tuple[float, float, float], palm_frame: str
) -> Arm:
    """The `Arm` of a URDF given as text (written to a temporary file for Pinocchio), which
    names ``urdf`` as its file: how an unpickled arm is made."""
    with tempfile.TemporaryDirectory(prefix="bimanual-urdf-") as folder:
        path = Path(folder) / Path(urdf).name
        path.write_text(urdf_text)
        arm = Arm(name, path, base, palm_frame)
    arm.urdf = Path(urdf)
    return arm
