"""The bimanual system: two arms welded to a handle through their palms.

With both palms holding, the closed chain has the object's three degrees of freedom
``p = [x, y, phi]``. For each arm ``i`` (concepts/model page of the docs, paper eq. 6-8, 14):

- closure: ``q_i = IK_i(p)``, ``pd = Gamma_i qd_i``, ``pdd = Gamma_i qdd_i + a_i``, where
  ``Gamma_i = T_i J_i`` maps joint rates to the object's velocity (``T_i`` shifts the palm
  twist to ``P``) and ``a_i = Gammadot_i qd_i`` is the acceleration drift;
- arm: ``M_i qdd_i + h_i = tau_i - Gamma_i^T F_i``;
- object: ``M_obj pdd = F_left + F_right``.

Eliminating ``q`` and ``F`` with ``Lambda_i = Gamma_i^-T M_i Gamma_i^-1``:

``(M_obj + sum Lambda_i) pdd = sum Gamma_i^-T (tau_i - h_i) + Lambda_i a_i``  (``pdd = A + B tau``)

``F_i = Gamma_i^-T (tau_i - h_i) - Lambda_i (pdd - a_i)``.

The same expressions serve as numeric functions and as CasADi functions for the optimiser.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import numbers
import tempfile
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from .anthropometry import Subject
from .arm import Arm
from .contact import (
    PALM_SIGN,
    ContactForces,
    internal_palm_components,
    palm_components,
    palm_yaw_in_object,
    wrench_from_palm,
    wrench_map,
)
from .errors import InputError, ModelError
from .handle import Handle
from .parameters import bind
from .resources import model_path

SIDES = ("left", "right")
# from the palm sign convention of contact.py: contact centre at P + offset (w/2) e_x(phi), and
# the palm frame's yaw relative to the object (its x axis the normal into the object)
CONTACT_OFFSETS = {side: -PALM_SIGN[side] for side in SIDES}
PALM_YAW_IN_OBJECT = {side: palm_yaw_in_object(side) for side in SIDES}
MAX_MU = 10.0  # friction coefficient: rubber on rubber is about 1-2
MAX_GRAVITY = 100.0  # m/s^2: about 10 g
SYSTEM_PARAMETERS = (
    "mass",
    "inertia_zz",
    "width",
    "palm_half_width",
    "mu",
    "gravity",
    "weight_share",
)
"""The system's own entries of ``theta``, in order (handle [kg, kg m^2, m, m], mu, g [m/s^2],
the left palm's share of the weight); the arms' entries follow."""


def system_parameter(theta, name: str):
    """Entry ``name`` of `SYSTEM_PARAMETERS` in a parameter vector ``theta``."""
    return theta[SYSTEM_PARAMETERS.index(name)]


def _is_real(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _finite_vector(values, size: int, name: str) -> np.ndarray:
    array = np.asarray(values, dtype=float).ravel()
    if array.size != size:
        raise InputError(f"{name} must have {size} components, got {array.size}")
    if not np.all(np.isfinite(array)):
        raise InputError(f"{name} contains NaN or infinity: {array.tolist()}")
    return array


class _Entries:
    """Typed look-ups in a ``system.json`` dictionary; a missing or wrong entry names its key."""

    _MISSING = object()

    def __init__(self, description: Any, label: str):
        if not isinstance(description, dict):
            raise ModelError(f"{label}: expected a JSON object, got {type(description).__name__}")
        self.description, self.label = description, label

    def get(self, key: str, default: Any = _MISSING) -> Any:
        value: Any = self.description
        for part in key.split("."):
            if not isinstance(value, dict):
                raise ModelError(f"{self.label}: {key} is not inside a JSON object")
            if part not in value:
                if default is self._MISSING:
                    raise ModelError(f"{self.label}: missing key {part!r} ({key})")
                return default
            value = value[part]
        return value

    def number(self, key: str, default: Any = _MISSING) -> float:
        value = self.get(key, default)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ModelError(f"{self.label}: {key} must be a number, got {value!r}")
        return float(value)

    def numbers(self, key: str, size: int, default: Any = _MISSING) -> list[float]:
        value = self.get(key, default)
        if (
            not isinstance(value, (list, tuple))
            or len(value) != size
            or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value)
        ):
            raise ModelError(f"{self.label}: {key} must be a list of {size} numbers, got {value!r}")
        return [float(v) for v in value]

    def text(self, key: str, default: Any = _MISSING) -> str:
        value = self.get(key, default)
        if not isinstance(value, str) or not value:
            raise ModelError(f"{self.label}: {key} must be a non-empty string, got {value!r}")
        return value


@dataclass(frozen=True)
class SystemFunctions:
    """CasADi functions of the system (SX inside, callable on SX, MX or numbers)."""

    ik: ca.Function  # p -> q_left, q_right  (each with a last input theta when parametric)
    motion: ca.Function  # p, pd, tau -> pdd, palm (9), wrench_left, wrench_right
    inverse_dynamics: ca.Function  # p, pd, pdd -> tau_free (6), GammaT_left, GammaT_right, ...


class BimanualSystem:
    """Two arms, a handle, friction and gravity.

    Args:
        left: the left arm (see `Arm`).
        right: the right arm.
        handle: the object.
        mu: friction coefficient between palm and handle (>= 0).
        gravity: magnitude of the (vertical) gravity [m/s^2].
        weight_share: fraction of the weight carried by the left palm, in [0, 1].
        subject: the anthropometric subject the arms were made for, if any (for the record).

    3-D arms (example-robot-data's robots): `bimanual.from_robot`, `bimanual.from_robots`.
    """

    model = "planar"
    """The model these systems belong to (`bimanual.models.MODELS`)."""

    def __init__(
        self,
        left: Arm,
        right: Arm,
        handle: Handle,
        mu: float = 1.0,
        gravity: float = 9.81,
        weight_share: float = 0.5,
        subject: Subject | None = None,
    ):
        for name, value in (("mu", mu), ("gravity", gravity), ("weight_share", weight_share)):
            if not (_is_real(value) and math.isfinite(value)):
                raise InputError(f"{name} must be a finite number, got {value!r}")
        if not 0 <= mu <= MAX_MU:
            raise InputError(f"mu must be in [0, {MAX_MU:g}], got {mu!r}")
        if not 0 <= gravity <= MAX_GRAVITY:
            raise InputError(f"gravity must be in [0, {MAX_GRAVITY:g}] m/s^2, got {gravity!r}")
        if not (0.0 <= weight_share <= 1.0):
            raise InputError(f"weight_share must lie in [0, 1], got {weight_share!r}")
        for side, arm in (("left", left), ("right", right)):
            if not isinstance(arm, Arm):
                raise InputError(f"{side} must be an Arm, got {type(arm).__name__}")
        if not isinstance(handle, Handle):
            raise InputError(f"handle must be a Handle, got {type(handle).__name__}")
        self.arms = {"left": left, "right": right}
        self.handle = handle
        self.mu = float(mu)
        self.gravity = float(gravity)
        self.weight_share = float(weight_share)
        self.subject = subject

    # -- construction ----------------------------------------------------------------------------

    @classmethod
    def default(cls) -> BimanualSystem:
        """The default subject's arms (shipped URDFs), the 0.85 kg handle, ``mu = 1``."""
        return cls.from_json(model_path("default_system.json"))

    @classmethod
    def from_subject(
        cls,
        subject: Subject | str | Path | None = None,
        handle: Handle | None = None,
        mu: float = 1.0,
        urdf_dir: str | Path | None = None,
        **kwargs: Any,
    ) -> BimanualSystem:
        """Arms made for ``subject`` (a `Subject` or a subject TOML file).

        The URDFs are written to ``urdf_dir``; when it is omitted, to a temporary folder that
        is removed before returning (each `Arm` keeps its URDF text, and `save` writes it next
        to ``system.json``). Shoulders sit at ``x = -+ d/2``, ``y = 0``, with
        ``d`` the subject's shoulder distance, arms pointing forward at ``q = 0``.
        """
        from .urdf_writer import write_arm_urdfs

        if subject is None:
            subject = Subject.default()
        elif not isinstance(subject, Subject):
            subject = Subject.from_toml(subject)
        half = subject.shoulder_distance / 2
        with contextlib.ExitStack() as stack:
            if urdf_dir is None:  # the arms keep the URDF text; the folder goes at the end
                urdf_dir = stack.enter_context(tempfile.TemporaryDirectory(prefix="bimanual-urdf-"))
            paths = write_arm_urdfs(subject, urdf_dir)
            left = Arm("left", paths["left"], (-half, 0.0, math.pi / 2))
            right = Arm("right", paths["right"], (half, 0.0, math.pi / 2))
        return cls(left, right, handle or Handle.named("light"), mu=mu, subject=subject, **kwargs)

    @classmethod
    def from_json(cls, path: str | Path) -> BimanualSystem:
        """Read a ``system.json`` (URDF paths relative to the file)."""
        path = Path(path)
        if not path.is_file():
            raise InputError(f"{path}: system file not found")
        try:
            description = json.loads(path.read_bytes().decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as error:
            raise InputError(f"{path}: malformed JSON ({error})") from None
        return cls.from_description(description, path.parent, str(path))

    @classmethod
    def from_description(
        cls, description: dict, folder: Path, label: str = "system"
    ) -> BimanualSystem:
        """Build from the dictionary form of ``system.json``; relative paths from ``folder``.

        Every entry is checked for its type and range; a wrong one is a `ModelError` naming it.
        """
        entries = _Entries(description, label)
        arms = {}
        for side in SIDES:
            urdf = Path(entries.text(f"arms.{side}.urdf"))
            arms[side] = Arm(
                side,
                urdf if urdf.is_absolute() else Path(folder) / urdf,
                tuple(entries.numbers(f"arms.{side}.base", 3)),
                entries.text(f"arms.{side}.palm_frame", "palm"),
            )
        width = entries.number("object.width")
        handle = Handle(
            mass=entries.number("object.mass"),
            inertia_zz=entries.number("object.inertia_zz"),
            width=width,
            palm_half_width=entries.number("object.palm_half_width"),
            sensor_left=tuple(entries.numbers("object.sensor_left", 2, (-width / 2, 0.0))),
            sensor_right=tuple(entries.numbers("object.sensor_right", 2, (width / 2, 0.0))),
            name=entries.text("object.name", "handle"),
        )
        subject = entries.get("subject", None)
        if subject is not None and not isinstance(subject, dict):
            raise ModelError(f"{label}: subject must be a JSON object, got {subject!r}")
        if subject is not None:
            known = set(Subject.__dataclass_fields__) - {"extra"}
            unknown = sorted(set(subject) - known)
            if unknown:
                raise ModelError(f"{label}: unknown subject key(s) {', '.join(unknown)}")
        return cls(
            arms["left"],
            arms["right"],
            handle,
            mu=entries.number("mu", 1.0),
            gravity=entries.number("gravity", 9.81),
            weight_share=entries.number("weight_share", 0.5),
            subject=Subject(**subject) if subject else None,
        )

    def replace(self, **changes: Any) -> BimanualSystem:
        """A copy with other ``mu``, ``gravity``, ``weight_share``, ``handle`` (arms shared)."""
        values = dict(
            handle=self.handle,
            mu=self.mu,
            gravity=self.gravity,
            weight_share=self.weight_share,
            subject=self.subject,
        )
        values.update(changes)
        return BimanualSystem(self.arms["left"], self.arms["right"], **values)

    def describe(self, urdf_names: dict[str, str] | None = None) -> dict[str, Any]:
        """The ``system.json`` dictionary (URDF paths as given in ``urdf_names``)."""
        urdf_names = urdf_names or {side: str(self.arms[side].urdf) for side in SIDES}
        obj = self.handle.to_dict()
        description = {
            "kind": "planar",
            "arms": {
                side: {
                    "urdf": urdf_names[side],
                    "base": list(self.arms[side].base),
                    "palm_frame": self.arms[side].palm_frame,
                }
                for side in SIDES
            },
            "object": {
                "name": obj["name"],
                "mass": obj["mass"],
                "inertia_zz": obj["inertia_zz"],
                "width": obj["width"],
                "palm_half_width": obj["palm_half_width"],
                "sensor_left": obj["sensor_left"],
                "sensor_right": obj["sensor_right"],
            },
            "mu": self.mu,
            "gravity": self.gravity,
            "weight_share": self.weight_share,
        }
        if self.subject is not None:
            description["subject"] = self.subject.to_dict()
        return description

    def files(self) -> dict[str, str]:
        """``system.json`` and the two URDF copies it names, as ``{file name: text}``."""
        names = {side: f"{side}_arm.urdf" for side in SIDES}
        files = {names[side]: self.arms[side].urdf_text for side in SIDES}
        files["system.json"] = json.dumps(self.describe(names), indent=2) + "\n"
        return files

    def save(self, out_dir: str | Path) -> Path:
        """Write ``out_dir/system.json`` and copies of both URDF files next to it."""
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        for name, text in self.files().items():
            (out_dir / name).write_text(text)
        return out_dir / "system.json"

    # -- geometry --------------------------------------------------------------------------------

    @property
    def weight(self) -> float:
        """Weight of the handle [N]."""
        return self.handle.mass * self.gravity

    @property
    def fz(self) -> tuple[float, float]:
        """Vertical force carried by the left and right palm [N]."""
        return self.weight_share * self.weight, (1 - self.weight_share) * self.weight

    def palm_pose(self, p, side: str, width=None):
        """Pose ``[x, y, yaw]`` of a palm frame for object pose ``p`` (SX or numbers); ``width``
        [m] is the handle's unless given (a symbol in the `parametric` functions)."""
        x, y, phi = p[0], p[1], p[2]
        width = self.handle.width if width is None else width
        offset = CONTACT_OFFSETS[side] * width / 2
        return ca.vertcat(
            x + offset * ca.cos(phi), y + offset * ca.sin(phi), phi + PALM_YAW_IN_OBJECT[side]
        )

    # -- CasADi functions ----------------------------------------------------------------------

    def _arm_terms(self, side: str, p, pd, theta):
        """Closure quantities of one arm as SX expressions of ``p``, ``pd`` and ``theta``."""
        arm = self.arms[side]
        arm_theta = theta[self._theta_slices[side]]
        width = system_parameter(theta, "width")
        q = arm.ik_parametric(self.palm_pose(p, side, width), arm_theta)
        _, jacobian, *_ = arm.kinematics_parametric(q, arm_theta)
        lever = CONTACT_OFFSETS[side] * width / 2
        rx, ry = lever * ca.cos(p[2]), lever * ca.sin(p[2])
        # object twist from palm twist: Pd = cd + omega (ry, -rx)
        shift = ca.vertcat(ca.horzcat(1, 0, ry), ca.horzcat(0, 1, -rx), ca.horzcat(0, 0, 1))
        gamma = ca.mtimes(shift, jacobian)
        gamma_inv = ca.inv(gamma)
        qd = ca.mtimes(gamma_inv, pd)
        mass_matrix, bias, palm_drift = arm.dynamics_parametric(q, qd, arm_theta)
        omega = pd[2]
        drift = ca.mtimes(shift, palm_drift) + ca.vertcat(omega**2 * rx, omega**2 * ry, 0)
        return q, qd, gamma, gamma_inv, mass_matrix, bias, drift

    @property
    def _theta_slices(self) -> dict[str, slice]:
        start = len(SYSTEM_PARAMETERS)
        middle = start + len(self.arms["left"].theta_values)
        end = middle + len(self.arms["right"].theta_values)
        return {"left": slice(start, middle), "right": slice(middle, end)}

    @property
    def theta(self) -> np.ndarray:
        """This system's parameter vector: `SYSTEM_PARAMETERS`, then each arm's ``theta``."""
        handle = self.handle
        own = {
            "mass": handle.mass,
            "inertia_zz": handle.inertia_zz,
            "width": handle.width,
            "palm_half_width": handle.palm_half_width,
            "mu": self.mu,
            "gravity": self.gravity,
            "weight_share": self.weight_share,
        }
        return np.r_[
            [own[name] for name in SYSTEM_PARAMETERS],
            self.arms["left"].theta_values,
            self.arms["right"].theta_values,
        ]

    @cached_property
    def parametric(self) -> SystemFunctions:
        """The CasADi functions with ``theta`` (see `theta`) as their last input.

        They hold only the system's structure: every system whose `structure_key` is the same
        computes its own dynamics with them and its own ``theta``.
        """
        p, pd, pdd = ca.SX.sym("p", 3), ca.SX.sym("pd", 3), ca.SX.sym("pdd", 3)
        tau = ca.SX.sym("tau", 6)
        theta = ca.SX.sym("theta", self.theta.size)
        mass, inertia_zz = (system_parameter(theta, k) for k in ("mass", "inertia_zz"))
        width = system_parameter(theta, "width")
        mass_object = ca.diag(ca.vertcat(mass, mass, inertia_zz))
        terms = {side: self._arm_terms(side, p, pd, theta) for side in SIDES}
        total_inertia = mass_object
        rhs = ca.SX.zeros(3)
        parts = {}
        for k, side in enumerate(SIDES):
            q, qd, gamma, gamma_inv, mass_matrix, bias, drift = terms[side]
            lam = ca.mtimes([gamma_inv.T, mass_matrix, gamma_inv])
            free_wrench = ca.mtimes(gamma_inv.T, tau[3 * k : 3 * k + 3] - bias)
            parts[side] = (free_wrench, lam, drift)
            total_inertia = total_inertia + lam
            rhs = rhs + free_wrench + ca.mtimes(lam, drift)
        acceleration = ca.solve(total_inertia, rhs)
        wrenches = {
            side: parts[side][0] - ca.mtimes(parts[side][1], acceleration - parts[side][2])
            for side in SIDES
        }
        weight = mass * system_parameter(theta, "gravity")
        share = system_parameter(theta, "weight_share")
        palm = palm_components(
            wrenches["left"], wrenches["right"], p[2], width, share * weight, (1 - share) * weight
        )
        motion = ca.Function(
            "motion",
            [p, pd, tau, theta],
            [acceleration, palm, wrenches["left"], wrenches["right"]],
            ["p", "pd", "tau", "theta"],
            ["pdd", "palm", "wrench_left", "wrench_right"],
        )
        # inverse dynamics: tau_i = M_i qdd_i + h_i + Gamma_i^T F_i
        tau_free, gamma_t = [], []
        for side in SIDES:
            _, _, gamma, gamma_inv, mass_matrix, bias, drift = terms[side]
            qdd = ca.mtimes(gamma_inv, pdd - drift)
            tau_free.append(ca.mtimes(mass_matrix, qdd) + bias)
            gamma_t.append(gamma.T)
        inverse_dynamics = ca.Function(
            "inverse_dynamics",
            [p, pd, pdd, theta],
            [ca.vertcat(*tau_free), gamma_t[0], gamma_t[1]],
            ["p", "pd", "pdd", "theta"],
            ["tau_free", "gamma_t_left", "gamma_t_right"],
        )
        ik = ca.Function(
            "ik",
            [p, theta],
            [terms["left"][0], terms["right"][0]],
            ["p", "theta"],
            ["q_left", "q_right"],
        )
        return SystemFunctions(ik, motion, inverse_dynamics)

    @cached_property
    def structure_key(self) -> str:
        """Hash of what cannot be a parameter: the graph of the `parametric` functions.

        Two systems with the same key (same joint types, axes, tree, IK branch and steps, zero
        pattern of the sparse numbers: see `bimanual.parameters`) share every built or compiled
        NLP; their numbers are the NLP parameter ``theta``.
        """
        digest = hashlib.sha256()
        for function in (
            self.parametric.ik,
            self.parametric.motion,
            self.parametric.inverse_dynamics,
        ):
            digest.update(function.serialize().encode())
        for side in SIDES:  # the joint names name the joint-limit constraints
            digest.update(" ".join(self.arms[side].model.names).encode())
        return digest.hexdigest()[:16]

    @cached_property
    def functions(self) -> SystemFunctions:
        """The CasADi functions of this system (`parametric` with its ``theta``), built once."""
        theta = self.theta
        return SystemFunctions(
            *(
                bind(f, theta)
                for f in (
                    self.parametric.ik,
                    self.parametric.motion,
                    self.parametric.inverse_dynamics,
                )
            )
        )

    # -- numeric API -----------------------------------------------------------------------------

    def ik(self, p, what: str = "pose") -> tuple[np.ndarray, np.ndarray]:
        """Joint angles of both arms for object pose ``p = [x, y, phi]``, checked.

        Raises `UnreachablePoseError` naming the arm and the excess.
        """
        p = _finite_vector(p, 3, what)
        poses = [np.array(self.palm_pose(p, side)).ravel() for side in SIDES]
        return tuple(self.arms[side].ik(pose, what) for side, pose in zip(SIDES, poses))

    def _checked_motion(self, p, pd, tau) -> tuple[np.ndarray, np.ndarray]:
        """``pdd`` and the palm columns at one instant, after checking the inputs and the reach."""
        p = _finite_vector(p, 3, "p")
        self.ik(p)
        pdd, palm, *_ = self.functions.motion(
            p, _finite_vector(pd, 3, "pd"), _finite_vector(tau, 6, "tau")
        )
        return np.array(pdd).ravel(), np.array(palm).ravel()

    def forward_dynamics(self, p, pd, tau) -> np.ndarray:
        """Object acceleration ``pdd = A(p, pd) + B(p) tau`` [m/s^2, rad/s^2]."""
        return self._checked_motion(p, pd, tau)[0]

    def contact_forces(self, p, pd, tau) -> ContactForces:
        """Palm forces (``fn, ft, fz, mz`` per palm, ``fint``) and margins at one instant."""
        palm = self._checked_motion(p, pd, tau)[1]
        return ContactForces.from_columns(palm, self.mu, self.handle.palm_half_width)

    def static_grip(
        self, p, fint: float = 10.0, shear: float = 0.0, twist: float = 0.0
    ) -> np.ndarray:
        """Joint torques (left 1..n, right 1..n) that hold the object still at ``p``.

        The palms exert a purely internal force with squeeze ``fint`` [N], shear
        ``ft_left - ft_right`` [N] and twist ``mz_left - mz_right`` [N m];
        ``tau_i = g_i(q_i) + Gamma_i^T F_i``. The case ``pd = pdd = 0`` of `grip`.
        """
        return self.grip(p, np.zeros(3), np.zeros(3), fint, shear, twist)

    def grip(
        self, p, pd, pdd, fint: float = 10.0, shear: float = 0.0, twist: float = 0.0
    ) -> np.ndarray:
        """Joint torques that give the object acceleration ``pdd`` at ``(p, pd)`` (inverse dynamics).

        The palm wrenches are the internal part (squeeze ``fint`` [N], shear
        ``ft_left - ft_right`` [N], twist ``mz_left - mz_right`` [N m]) plus the part with zero
        internal components whose sum accelerates the object, ``F_left + F_right = M_obj pdd``;
        then ``tau_i = M_i qdd_i + h_i + Gamma_i^T F_i`` with ``qdd_i = Gamma_i^-1 (pdd - a_i)``.
        """
        p = _finite_vector(p, 3, "p")
        pd, pdd = _finite_vector(pd, 3, "pd"), _finite_vector(pdd, 3, "pdd")
        self.ik(p)  # a clear error when out of reach
        components = internal_palm_components(fint, shear, twist, self.handle.width)
        tau_free, gamma_t_left, gamma_t_right = (
            np.array(v) for v in self.functions.inverse_dynamics(p, pd, pdd)
        )
        wrenches = [
            wrench_from_palm(*components[k], p[2], self.handle.width, side)
            for k, side in enumerate(SIDES)
        ]
        if np.any(pdd != 0):
            accelerating = self._accelerating_wrenches(p[2], pdd)
            wrenches = [w + a for w, a in zip(wrenches, accelerating)]
        return tau_free.ravel() + np.concatenate(
            [gamma_t_left @ wrenches[0], gamma_t_right @ wrenches[1]]
        )

    def grips(self, p, pd, pdd, fint, shear, twist) -> np.ndarray | None:
        """`grip` at many instants at once (``n x 3`` states, ``n`` internal forces): ``n x 6``
        torques, or ``None`` when a pose is out of reach or passes a joint limit (then `grip`
        at that instant says which and why)."""
        p, pd, pdd = (np.atleast_2d(np.asarray(v, dtype=float)) for v in (p, pd, pdd))
        n = p.shape[0]
        q_left, q_right = (np.array(v).T for v in self.functions.ik.map(n)(p.T))
        for side, q in (("left", q_left), ("right", q_right)):
            arm = self.arms[side]
            if not np.all(np.isfinite(q)):
                return None
            if np.any(q < arm.lower - 1e-9) or np.any(q > arm.upper + 1e-9):
                return None
            achieved = np.array(arm.kinematics.map(n)(q.T)[0]).T
            wanted = np.array([np.array(self.palm_pose(pose, side)).ravel() for pose in p])
            yaw_error = np.remainder(achieved[:, 2] - wanted[:, 2] + np.pi, 2 * np.pi) - np.pi
            if (
                np.abs(achieved[:, :2] - wanted[:, :2]).max() > 1e-7
                or np.abs(yaw_error).max() > 1e-7
            ):
                return None
        tau_free, gamma_t_left, gamma_t_right = (
            np.array(v) for v in self.functions.inverse_dynamics.map(n)(p.T, pd.T, pdd.T)
        )
        width = self.handle.width
        components = internal_palm_components(
            np.asarray(fint, dtype=float),
            np.asarray(shear, dtype=float),
            np.asarray(twist, dtype=float),
            width,
        )
        torques = [tau_free.T[:, :3], tau_free.T[:, 3:]]
        for k, (side, gamma_t) in enumerate((("left", gamma_t_left), ("right", gamma_t_right))):
            wrench = np.einsum(
                "nij,nj->ni", wrench_map(p[:, 2], width, side), np.column_stack(components[k])
            )
            if np.any(pdd != 0):
                wrench = wrench + np.array(
                    [self._accelerating_wrenches(p[i, 2], pdd[i])[k] for i in range(n)]
                )
            blocks = gamma_t.reshape(3, n, 3).transpose(1, 0, 2)  # n x 3 x 3: Gamma_i^T by instant
            torques[k] = torques[k] + np.einsum("nij,nj->ni", blocks, wrench)
        return np.hstack(torques)

    def _accelerating_wrenches(self, phi: float, pdd: np.ndarray) -> list[np.ndarray]:
        """Palm wrenches with zero squeeze, shear and twist that sum to ``M_obj pdd``."""
        width = self.handle.width
        columns = []  # wrench of both palms per unit palm component (fn, ft, mz) left, right
        for side in SIDES:
            for unit in np.eye(3):
                columns.append((side, wrench_from_palm(*unit, phi, width, side)))
        net = np.column_stack([w for _, w in columns])  # 3 x 6: sum of both wrenches
        internal = np.array(
            [[1, 0, 0, 1, 0, 0], [0, 1, 0, 0, -1, 0], [0, 0, 1, 0, 0, -1]], dtype=float
        )  # fint, shear, twist
        mass = np.array([self.handle.mass, self.handle.mass, self.handle.inertia_zz])
        components = np.linalg.solve(np.vstack([net, internal]), np.r_[mass * pdd, np.zeros(3)])
        return [net[:, :3] @ components[:3], net[:, 3:] @ components[3:]]

    def minimum_interaction_force(self, shear: float = 0.0, twist: float = 0.0) -> float:
        """Smallest ``fint`` [N] whose static grip keeps both palms inside their friction cones
        and their centres of pressure on the palms.

        With the internal components of `internal_palm_components` (``fn = fint / 2``,
        ``ft = -+ shear / 2``, ``mz = ((w / 2) shear +- twist) / 2``): friction needs
        ``fint >= 2 sqrt(ft^2 + fz^2) / mu``, the centre of pressure ``fint >= 2 |mz| / a``.
        """
        if self.mu == 0:
            return math.inf
        left, right = internal_palm_components(0.0, shear, twist, self.handle.width)
        needed = []
        for fz, (_, ft, mz) in zip(self.fz, (left, right)):
            needed.append(2 * math.hypot(ft, fz) / self.mu)
            needed.append(2 * abs(mz) / self.handle.palm_half_width)
        return max(needed)
