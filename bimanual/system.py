"""The bimanual system: two arms welded to a handle through their palms.

With both palms holding, the closed chain has the object's three degrees of freedom
``p = [x, y, phi]``. For each arm ``i`` (concepts/model page of the docs, paper eq. 6-8, 14):

- closure: ``q_i = IK_i(p)``, ``pd = Gamma_i qd_i``, ``pdd = Gamma_i qdd_i + a_i``, where
  ``Gamma_i = T_i J_i`` maps joint rates to the object's velocity (``T_i`` shifts the palm
  twist to ``P``) and ``a_i = Gammadot_i qd_i`` is the acceleration drift;
- arm: ``M_i qdd_i + h_i = tau_i - Gamma_i^T F_i``;
- object: ``M_obj pdd = F_left + F_right - c [v; 0]`` (``c`` the manipulandum's drag [N s/m],
  ``v`` the velocity of ``P``; 0 by default).

Eliminating ``q`` and ``F`` with ``Lambda_i = Gamma_i^-T M_i Gamma_i^-1``:

``(M_obj + sum Lambda_i) pdd = sum (Gamma_i^-T (tau_i - h_i) + Lambda_i a_i) - c [v; 0]``
(``pdd = A + B tau``)

``F_i = Gamma_i^-T (tau_i - h_i) - Lambda_i (pdd - a_i)``.

The same expressions serve as numeric functions and as CasADi functions for the optimiser.
"""

from __future__ import annotations

import contextlib
import math
import numbers
import tempfile
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from . import grips as _grips
from .anthropometry import Subject
from .arm import Arm
from .contact import ContactForces
from .errors import InputError
from .handle import Handle
from .resources import model_path
from .system_description import (
    describe_system,
    read_system_json,
    system_arguments,
    system_files,
)
from .system_functions import (
    CONTACT_OFFSETS,
    PALM_YAW_IN_OBJECT,
    SIDES,
    SYSTEM_PARAMETERS,
    SystemFunctions,
    arm_closure_terms,
    bound_functions,
    palm_pose,
    parametric_functions,
    structure_key,
    system_parameter,
    theta_slices,
    theta_vector,
)

__all__ = [
    "CONTACT_OFFSETS",
    "MAX_GRAVITY",
    "MAX_MU",
    "PALM_YAW_IN_OBJECT",
    "SIDES",
    "SYSTEM_PARAMETERS",
    "BimanualSystem",
    "SystemFunctions",
    "system_parameter",
]

MAX_MU = 10.0  # friction coefficient: rubber on rubber is about 1-2
MAX_GRAVITY = 100.0  # m/s^2: about 10 g


def _is_real(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _finite_vector(values, size: int, name: str) -> np.ndarray:
    array = np.asarray(values, dtype=float).ravel()
    if array.size != size:
        raise InputError(f"{name} must have {size} components, got {array.size}")
    if not np.all(np.isfinite(array)):
        raise InputError(f"{name} contains NaN or infinity: {array.tolist()}")
    return array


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

    Examples:
        >>> import bimanual as bm
        >>> system = bm.BimanualSystem.default()  # the shipped subject, the light handle, mu = 1
        >>> print(round(system.weight, 4))  # [N]
        8.3385
        >>> tall = bm.BimanualSystem.from_subject(bm.Subject(name="tall", height_m=1.95, mass_kg=90.0),
        ...                                       handle=bm.Handle.named("heavy"), mu=0.6)
        >>> tall.structure_key == system.structure_key  # one NLP serves both (concepts: one NLP)
        True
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

    def __reduce__(self):
        """Pickled as its arguments (each `Arm` as its URDF text and placement): the CasADi
        functions (`parametric`, `functions`) are built again when first used."""
        arms = (self.arms["left"], self.arms["right"])
        numbers = (self.mu, self.gravity, self.weight_share, self.subject)
        return (type(self), (*arms, self.handle, *numbers))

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
        return cls.from_description(read_system_json(path), path.parent, str(path))

    @classmethod
    def from_description(
        cls, description: dict, folder: Path, label: str = "system"
    ) -> BimanualSystem:
        """Build from the dictionary form of ``system.json``; relative paths from ``folder``.

        Every entry is checked for its type and range; a wrong one is a `ModelError` naming it
        (`bimanual.system_description`).
        """
        return cls(**system_arguments(description, folder, label))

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
        return describe_system(self, urdf_names)

    def files(self) -> dict[str, str]:
        """``system.json`` and the two URDF copies it names, as ``{file name: text}``."""
        return system_files(self)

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
        return palm_pose(p, side, self.handle.width if width is None else width)

    # -- CasADi functions (bimanual.system_functions) ------------------------------------------

    def _arm_terms(self, side: str, p, pd, theta):
        """Closure quantities of one arm as SX expressions of ``p``, ``pd`` and ``theta``."""
        return arm_closure_terms(self, side, p, pd, theta)

    @property
    def _theta_slices(self) -> dict[str, slice]:
        return theta_slices(self.arms)

    @property
    def theta(self) -> np.ndarray:
        """This system's parameter vector: `SYSTEM_PARAMETERS`, then each arm's ``theta``."""
        return theta_vector(self)

    @cached_property
    def parametric(self) -> SystemFunctions:
        """The CasADi functions with ``theta`` (see `theta`) as their last input.

        They hold only the system's structure: every system whose `structure_key` is the same
        computes its own dynamics with them and its own ``theta``.
        """
        return parametric_functions(self)

    @cached_property
    def structure_key(self) -> str:
        """Hash of what cannot be a parameter: the graph of the `parametric` functions.

        Two systems with the same key (same joint types, axes, tree, IK branch and steps, zero
        pattern of the sparse numbers: see `bimanual.parameters`) share every built or compiled
        NLP; their numbers are the NLP parameter ``theta``.
        """
        return structure_key(self)

    @cached_property
    def functions(self) -> SystemFunctions:
        """The CasADi functions of this system (`parametric` with its ``theta``), built once."""
        return bound_functions(self.parametric, self.theta)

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

    # -- grips (bimanual.grips) ------------------------------------------------------------------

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
        return _grips.grip_torques(self, p, pd, pdd, fint, shear, twist)

    def grips(self, p, pd, pdd, fint, shear, twist) -> np.ndarray | None:
        """`grip` at many instants at once (``n x 3`` states, ``n`` internal forces): ``n x 6``
        torques, or ``None`` when a pose is out of reach or passes a joint limit (then `grip`
        at that instant says which and why)."""
        return _grips.grip_torques_at_instants(self, p, pd, pdd, fint, shear, twist)

    def _accelerating_wrenches(self, phi: float, pdd: np.ndarray) -> list[np.ndarray]:
        """Palm wrenches with zero squeeze, shear and twist that sum to ``M_obj pdd``."""
        return _grips.accelerating_wrenches(self.handle, phi, pdd)

    def minimum_interaction_force(self, shear: float = 0.0, twist: float = 0.0) -> float:
        """Smallest ``fint`` [N] whose static grip keeps both palms inside their friction cones
        and their centres of pressure on the palms.

        With the internal components of `internal_palm_components` (``fn = fint / 2``,
        ``ft = -+ shear / 2``, ``mz = ((w / 2) shear +- twist) / 2``): friction needs
        ``fint >= 2 sqrt(ft^2 + fz^2) / mu``, the centre of pressure ``fint >= 2 |mz| / a``.
        """
        return _grips.minimum_interaction_force(self.mu, self.handle, self.fz, shear, twist)
