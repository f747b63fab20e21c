"""Two spatial arms holding the handle, in full coordinates.

The handle moves in the horizontal plane ``z = 0`` with pose ``p = [x, y, phi]`` (3 DoF, as the
planar model). Arm ``i`` (``n_i`` joints) holds it with its palm welded to the handle's side
plate: its contact frame must be at ``T_obj(p) X_i`` (contact centre ``P -+ (w/2) e_x(phi)``,
palm x axis the inward normal), on the arm's active rows ``S_i`` (see `SpatialArm`).

State ``x = [p, q_l, q_r, pd, qd_l, qd_r, tau_l, tau_r]``, control ``u = [taudot_l, taudot_r]``.
With ``J_i`` the palm Jacobian (active rows), ``d_i`` its drift, ``A_i(p)`` the map from ``pd`` to
the contact centre's twist and ``b_i = -phid^2 (c_i - P)`` its drift, and ``lambda_i`` the
wrench (active rows, world axes, at the contact centre) that palm ``i`` exerts on the handle:

- arm: ``M_i qdd_i + h_i = tau_i - J_i^T lambda_i``;
- closure (acceleration): ``J_i qdd_i + d_i = A_i pdd + b_i``;
- handle: ``M_obj pdd + h_obj = sum A_i^T lambda_i`` (in the plane ``M_obj = diag(m, m, I_zz)``,
  ``h_obj = 0``; `bimanual.spatial.motion`).

Eliminating ``qdd`` with ``K_i = J_i M_i^-1 J_i^T``:
``lambda_i = K_i^-1 (J_i M_i^-1 (tau_i - h_i) + d_i - b_i) - K_i^-1 A_i pdd`` and
``(M_obj + sum A_i^T K_i^-1 A_i) pdd = sum A_i^T K_i^-1 (J_i M_i^-1 (tau_i - h_i) + d_i - b_i)
- h_obj``.
For planar 3-joint arms ``J_i`` is square and this is the planar model's ``pdd = A + B tau``.

**Out of the plane.** Spatial arms carry the handle: the out-of-plane rows of ``lambda`` come
out of the dynamics, and the optimal control asks at every node that the palms hold the handle
level by themselves (`hold_residual`: vertical force ``m g`` and zero tilting moments about
``P``). For planar arms those rows are carried by the joints' bearings; the palms' vertical
forces are then the planar model's weight share ``fz_l = s m g``, ``fz_r = (1 - s) m g``.

**Free in SE(3)** (``object_motion="se3"``, spatial arms): ``p = [x, y, phi, z, pitch, roll]``,
the closure holds on all six rows of each palm and the handle's Newton-Euler equation carries its
weight and tilting moments (`bimanual.spatial.motion.FreeMotion`): no hold-level constraint, the
handle lifts and tilts as the optimum finds best.
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca
import numpy as np
import pinocchio as pin

from ..errors import InputError, ModelError
from ..handle import Handle
from . import closed_chain as _closed_chain
from . import contact_frames as _frames
from . import grips as _grips
from .arm import SpatialArm
from .contact import corner_map
from .contact_frames import SIDES
from .motion import motion as motion_model
from .system_description import (
    planar_arms,
    read_description,
    robot_arms,
    spatial_description,
)

__all__ = ["DEFAULT_PALM_HALF_HEIGHT", "SIDES", "SpatialSystem"]

DEFAULT_PALM_HALF_HEIGHT = 0.04  # m: half the palm's vertical extent on the side plate


class SpatialSystem:
    """Two `SpatialArm` objects, the handle, friction and gravity.

    Args:
        left: the left arm.
        right: the right arm (of the same kind as the left: both planar or both spatial).
        handle: the object (mass, ``I_zz``, width ``w``, palm half-width ``a``).
        mu: friction coefficient.
        gravity: [m/s^2], along -z.
        weight_share: left palm's share of the weight (planar arms, and the end grips).
        palm_half_height: ``b``, half the palm's vertical extent [m].
        object_motion: ``"plane"`` (the handle in the horizontal plane, 3 DoF, as the paper) or
            ``"se3"`` (free, 6 DoF, gravity along ``-z``: lift and tilt; spatial arms only),
            `bimanual.spatial.motion`.
        source: how the system was made (for ``system.json``).
    """

    model = "spatial"
    """The model these systems belong to (`bimanual.models.MODELS`)."""

    def __init__(
        self,
        left: SpatialArm,
        right: SpatialArm,
        handle: Handle | None = None,
        mu: float = 1.0,
        gravity: float = 9.81,
        weight_share: float = 0.5,
        palm_half_height: float = DEFAULT_PALM_HALF_HEIGHT,
        object_motion: str = "plane",
        source: dict[str, Any] | None = None,
    ):
        if left.planar != right.planar:
            raise ModelError("one planar and one spatial arm: both arms must be of one kind")
        for name, value in (
            ("mu", mu),
            ("gravity", gravity),
            ("palm_half_height", palm_half_height),
        ):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise InputError(f"{name} must be a finite number >= 0, got {value!r}")
        if not 0.0 <= weight_share <= 1.0:
            raise InputError(f"weight_share must lie in [0, 1], got {weight_share!r}")
        self.arms = {"left": left, "right": right}
        self.handle = handle or Handle.named("light")
        self.mu, self.gravity, self.weight_share = float(mu), float(gravity), float(weight_share)
        self.palm_half_height = float(palm_half_height)
        self.source = source or {}
        self.planar = left.planar
        if self.planar and object_motion != "plane":
            raise InputError(
                f"object_motion {object_motion!r} needs spatial arms: planar arms keep the handle "
                "in the plane"
            )
        self.motion = motion_model(object_motion, self.handle, self.gravity)
        self._functions: dict[str, ca.Function] = {}

    def __reduce__(self):
        """Pickled as its arguments (the arms as theirs, `SpatialArm`): the CasADi functions,
        a cache, are built again when first used."""
        arguments = (self.arms["left"], self.arms["right"], self.handle, self.mu, self.gravity)
        rest = (self.weight_share, self.palm_half_height, self.motion.name, self.source)
        return (type(self), arguments + rest)

    # -- construction --------------------------------------------------------------------------

    @classmethod
    def from_planar(cls, system) -> SpatialSystem:
        """The full-coordinate form of a planar `BimanualSystem` (same arms, handle, mu)."""
        arms, source = planar_arms(system)
        return cls(
            arms["left"],
            arms["right"],
            system.handle,
            mu=system.mu,
            gravity=system.gravity,
            weight_share=system.weight_share,
            source=source,
        )

    @classmethod
    def from_robots(
        cls,
        left: str,
        right: str | None = None,
        bases=None,
        handle: Handle | None = None,
        mu: float = 1.0,
        subject=None,
        **kwargs: Any,
    ) -> SpatialSystem:
        """Arms from the robot registry (`bimanual.robots`): ``from_robots("baxter")`` takes
        both arms of one robot; ``from_robots("panda", "panda", bases=[b_l, b_r])`` places two
        single-arm robots at ``(x, y, z, yaw)`` each (their defaults when ``bases`` is None);
        ``subject`` resizes the human model (`from_robot`)."""
        arms, source = robot_arms(left, right, bases, subject, kwargs.get("gravity", 9.81))
        return cls(arms["left"], arms["right"], handle, mu=mu, source=source, **kwargs)

    @classmethod
    def from_robot(cls, name: str, subject=None, **kwargs: Any) -> SpatialSystem:
        """Both arms of robot ``name`` (``"baxter"``, ``"human"``) or two copies of a single
        arm at their default bases (``"panda"``). ``subject`` (a `Subject` or a subject TOML
        file) resizes the human model's arms by de Leva (1996) (`robots.scale_human_arm`)."""
        return cls.from_robots(name, name, subject=subject, **kwargs)

    @classmethod
    def from_description(cls, description: dict[str, Any], folder=None) -> SpatialSystem:
        """Rebuild a system from its ``system.json`` dictionary (`describe`): the robots, their
        bases and the subject of its source (or the planar system it was made from, its paths
        relative to ``folder``), the handle, friction, gravity, weight share, palm height and
        the handle's motion. A description that is not of a 3-D system is an `InputError`."""
        made_from = read_description(description, folder)
        if isinstance(made_from, dict):
            return cls.from_robots(**made_from)
        return cls.from_planar(made_from)

    def describe(self) -> dict[str, Any]:
        """The ``system.json`` dictionary of a 3-D system."""
        return spatial_description(self)

    # -- geometry ------------------------------------------------------------------------------

    @property
    def weight(self) -> float:
        return self.handle.mass * self.gravity

    @property
    def sizes(self) -> tuple[int, int]:
        return self.arms["left"].nq, self.arms["right"].nq

    @property
    def dof(self) -> int:
        """The handle's coordinates (3 in the plane, 6 free)."""
        return self.motion.dof

    @property
    def positions(self) -> int:
        """Configuration coordinates ``[p, q_l, q_r]``."""
        return self.dof + sum(self.sizes)

    @property
    def nx(self) -> int:
        return 2 * self.positions + sum(self.sizes)

    @property
    def nu(self) -> int:
        return sum(self.sizes)

    def split(self, x):
        """``x`` to ``p, q_l, q_r, pd, qd_l, qd_r, tau_l, tau_r`` (SX, MX or NumPy)."""
        nl, nr = self.sizes
        d, n = self.dof, self.positions
        cuts = [0, d, d + nl, n, n + d, n + d + nl, 2 * n, 2 * n + nl, 2 * n + nl + nr]
        return [x[cuts[k] : cuts[k + 1]] for k in range(8)]

    def palm_target(self, p, side: str):
        """Contact frame ``(R, c)`` that palm ``side`` must reach at pose ``p`` (SX or numbers)."""
        return _frames.palm_target(self, p, side)

    def palm_target_se3(self, p, side: str) -> pin.SE3:
        return _frames.palm_target_se3(self, p, side)

    def contact_twist_map(self, p, side: str, pd=None):
        """``A_i(p)`` (6 x dof): the contact centre's twist ``[v_c; omega] = A_i pd`` (world
        axes), and its drift ``b_i = (d A_i / dt) pd`` (given ``pd``; else None)."""
        return _frames.contact_twist_map(self, p, side, pd)

    def prescribed_wrench(self, side: str) -> np.ndarray:
        """World wrench rows not carried by a planar arm: ``f_z`` = its weight share."""
        return _grips.prescribed_wrench(self, side)

    # -- CasADi functions ----------------------------------------------------------------------

    def function(self, name: str) -> ca.Function:
        if name in ("palm_targets", "handle_kinematics", "handle_motion") and (
            name not in self._functions
        ):
            self._build_handle_kinematics()
        if name not in self._functions:
            self._build()
        return self._functions[name]

    def _build_handle_kinematics(self) -> None:
        self._functions.update(_closed_chain.handle_kinematics_functions(self))

    def _build(self) -> None:
        self._functions.update(_closed_chain.dynamics_functions(self))

    def _world_wrench(self, side: str, lam):
        """The palm's world wrench (6) from its active rows ``lambda``; planar arms add the
        prescribed rows (`prescribed_wrench`)."""
        return _closed_chain.world_wrench(self, side, lam)

    def _palm_wrenches(self, p, world: dict) -> list:
        """World wrenches at the contact centres in each palm's axes (``R_d(p)^T``)."""
        return _closed_chain.palm_wrenches(self, p, world)

    def closed_chain(self) -> tuple[ca.Function, ca.Function]:
        """The closed-chain dynamics as a linear system ``G(z, x) = 0`` in
        ``z = [pdd, qdd_l, qdd_r, lambda_l, lambda_r]`` (the module's three equations, with the
        arm's inverse dynamics ``rnea(q, qd, qdd) = M qdd + h`` and the palm's classical
        acceleration ``J qdd + d``): ``terms(x) -> (G_z, G(0, x))`` and
        ``state_jacobian(z, x) -> G_x``. ``G_z`` is symmetric,
        ``[[M_obj, 0, -A^T], [0, M, J^T], [-A, J, 0]]`` per arm."""
        if "closed_chain_terms" not in self._functions:
            self._functions.update(_closed_chain.closed_chain_functions(self))
        return self._functions["closed_chain_terms"], self._functions["closed_chain_jacobian"]

    def ode_mx(self, x, u):
        """The same ``xdot`` as the ``ode`` function for MX arguments, with the linear solves
        as MX linear-solver nodes: their derivatives reuse the factorisation, where the SX
        form expands ``M^-1`` symbolically (cheaper for long chains)."""
        if "blocks" not in self._functions:
            self._functions["blocks"] = _closed_chain.ode_blocks(self)
        return _closed_chain.ode_mx(self, self._functions["blocks"], x, u)

    def hold_residual(self, p, wrenches):
        """``[sum f_z - m g, sum (m_P)_x, sum (m_P)_y]``: zero when the palms hold the handle
        level by themselves (moments about the handle centre ``P``). None (0 rows) for the free
        handle, whose dynamics carries its weight."""
        return _grips.hold_residual(self, p, wrenches)

    # -- end grips -----------------------------------------------------------------------------

    def end_wrenches(self, p, fint: float, shear: float, twist: float) -> dict[str, np.ndarray]:
        """World wrenches of both palms holding the handle at rest at ``p``: the planar internal
        components (`internal_palm_components`), the weight shared by ``weight_share`` and the
        tilting moments that keep the handle level."""
        return _grips.end_wrenches(self, p, fint, shear, twist)

    def corner_map(self) -> np.ndarray:
        return corner_map(self.handle.palm_half_width, self.palm_half_height)
