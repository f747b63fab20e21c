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
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
import pinocchio as pin

from ..contact import (
    PALM_SIGN,
    contact_point_in_object,
    internal_palm_components,
    palm_yaw_in_object,
)
from ..errors import InputError, ModelError
from ..handle import Handle
from .arm import SpatialArm, rotation_error
from .contact import corner_map
from .motion import motion as motion_model

SIDES = ("left", "right")
DEFAULT_PALM_HALF_HEIGHT = 0.04  # m: half the palm's vertical extent on the side plate


def _rz(angle):
    c, s = ca.cos(angle), ca.sin(angle)
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


def _rz_np(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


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

    # -- construction --------------------------------------------------------------------------

    @classmethod
    def from_planar(cls, system) -> SpatialSystem:
        """The full-coordinate form of a planar `BimanualSystem` (same arms, handle, mu)."""
        arms = {
            side: SpatialArm(
                side,
                system.arms[side].model,
                system.arms[side].palm_frame,
                nominal=system.arms[side]._reference_configuration(),
                gravity=system.gravity,
                label=f"{side} arm",
            )
            for side in SIDES
        }
        return cls(
            arms["left"],
            arms["right"],
            system.handle,
            mu=system.mu,
            gravity=system.gravity,
            weight_share=system.weight_share,
            # absolute URDF paths: the description must rebuild the arms from any folder
            source={
                "planar": system.describe(
                    {side: str(Path(system.arms[side].urdf).resolve()) for side in SIDES}
                )
            },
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
        from ..anthropometry import Subject
        from ..robots import load_arm, robot_spec

        if subject is not None and not isinstance(subject, Subject):
            subject = Subject.from_toml(subject)
        right = left if right is None else right
        specs = {"left": robot_spec(left), "right": robot_spec(right)}
        if bases is not None:
            if isinstance(bases, (str, bytes)) or len(bases) != 2:
                raise InputError(f"bases must be two placements (left, right), got {bases!r}")
        if not specs["left"].single_arm and left != right:
            raise InputError(
                f"{left!r} has two arms of its own: give it once (from_robot), or pair "
                "single-arm robots"
            )
        arms, described = {}, {}
        for k, side in enumerate(SIDES):
            name = left if side == "left" else right
            base = None if bases is None else bases[k]
            robot_arm = load_arm(name, side, base, subject)
            arms[side] = SpatialArm(
                side,
                robot_arm.model,
                "palm_contact",
                nominal=robot_arm.nominal,
                gravity=kwargs.get("gravity", 9.81),
                label=f"{side} arm ({name})",
            )
            described[side] = {"robot": name, "base": list(robot_arm.base), "urdf": robot_arm.urdf}
            if subject is not None:
                described[side]["subject"] = subject.to_dict()
        return cls(
            arms["left"], arms["right"], handle, mu=mu, source={"robots": described}, **kwargs
        )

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
        from ..robots import robot_spec

        if not isinstance(description, dict) or description.get("kind") != "spatial":
            raise InputError("system.json: not the description of a 3-D system (kind 'spatial')")
        source = description.get("source", {})
        if "planar" in source:
            from ..system import BimanualSystem

            planar = BimanualSystem.from_description(source["planar"], Path(folder or "."))
            return cls.from_planar(planar)
        robots = source.get("robots")
        if not isinstance(robots, dict) or set(robots) != set(SIDES):
            raise InputError("system.json: source.robots must name the left and right robots")
        obj = dict(description["object"])
        for key in ("sensor_left", "sensor_right"):
            obj[key] = tuple(obj[key])
        names = [robots[side]["robot"] for side in SIDES]
        single = all(robot_spec(name).single_arm for name in names)  # placed by their bases
        subject = robots["left"].get("subject")
        if subject is not None:
            from ..anthropometry import Subject

            subject = Subject(**subject)
        return cls.from_robots(
            names[0],
            names[1],
            bases=[robots[side]["base"] for side in SIDES] if single else None,
            handle=Handle(**obj),
            mu=description["mu"],
            subject=subject,
            gravity=description["gravity"],
            weight_share=description["weight_share"],
            palm_half_height=description["palm_half_height"],
            object_motion=description.get("object_motion", "plane"),
        )

    def describe(self) -> dict[str, Any]:
        """The ``system.json`` dictionary of a 3-D system."""
        obj = self.handle.to_dict()
        return {
            "kind": "spatial",
            "source": self.source,
            "arms": {
                side: {
                    "joints": arm.joint_names,
                    "palm_frame": arm.palm_frame,
                    "active_rows": [
                        ["vx", "vy", "vz", "wx", "wy", "wz"][i] for i in arm.active_rows
                    ],
                }
                for side, arm in self.arms.items()
            },
            "object": obj,
            "palm_half_height": self.palm_half_height,
            "object_motion": self.motion.name,
            "coordinates": list(self.motion.coordinates),
            "mu": self.mu,
            "gravity": self.gravity,
            "weight_share": self.weight_share,
        }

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
        lever = contact_point_in_object(side, self.handle.width)[0]
        numeric = isinstance(p, (np.ndarray, list, tuple))
        if numeric and self.motion.name == "plane":
            p = np.asarray(p, dtype=float)
            rotation = _rz_np(p[2])
            centre = np.array([p[0], p[1], 0.0]) + rotation @ np.array([lever, 0.0, 0.0])
            return _rz_np(p[2] + palm_yaw_in_object(side)), centre
        if numeric:
            p = np.asarray(p, dtype=float)
            if p.shape != (self.dof,):
                raise InputError(
                    f"the handle free in SE(3) has the pose {self.motion.coordinates}, got "
                    f"{p.shape[0] if p.ndim == 1 else p.shape} numbers (system.motion.embed "
                    "turns a planar pose into one)"
                )
            targets = self.function("palm_targets")(p)
            rotation, centre = targets[:2] if side == "left" else targets[2:]
            return np.array(rotation), np.array(centre).ravel()
        if self.motion.name == "plane":
            rotation = _rz(p[2])
            centre = ca.vertcat(p[0], p[1], 0) + ca.mtimes(rotation, ca.DM([lever, 0.0, 0.0]))
            return _rz(p[2] + palm_yaw_in_object(side)), centre
        rotation = self.motion.rotation(p)
        centre = self.motion.centre(p) + ca.mtimes(rotation, ca.DM([lever, 0.0, 0.0]))
        return ca.mtimes(rotation, _rz(palm_yaw_in_object(side))), centre

    def palm_target_se3(self, p, side: str) -> pin.SE3:
        rotation, centre = self.palm_target(np.asarray(p, dtype=float), side)
        return pin.SE3(rotation, centre)

    def contact_twist_map(self, p, side: str, pd=None):
        """``A_i(p)`` (6 x dof): the contact centre's twist ``[v_c; omega] = A_i pd`` (world
        axes), and its drift ``b_i = (d A_i / dt) pd`` (given ``pd``; else None)."""
        lever = contact_point_in_object(side, self.handle.width)[0]
        if self.motion.name == "plane":
            rx, ry = lever * ca.cos(p[2]), lever * ca.sin(p[2])
            a = ca.vertcat(
                ca.horzcat(1, 0, -ry),
                ca.horzcat(0, 1, rx),
                ca.horzcat(0, 0, 0),
                ca.horzcat(0, 0, 0),
                ca.horzcat(0, 0, 0),
                ca.horzcat(0, 0, 1),
            )
            drift = None if pd is None else -(pd[2] ** 2) * ca.vertcat(rx, ry, 0, 0, 0, 0)
            return a, drift
        r = ca.mtimes(self.motion.rotation(p), ca.DM([lever, 0.0, 0.0]))
        transfer = ca.SX.eye(6)
        transfer[:3, 3:] = -ca.skew(r)
        a = ca.mtimes(transfer, self.motion.twist_map(p))
        drift = None if pd is None else ca.mtimes(ca.jacobian(ca.mtimes(a, pd), p), pd)
        return a, drift

    def prescribed_wrench(self, side: str) -> np.ndarray:
        """World wrench rows not carried by a planar arm: ``f_z`` = its weight share."""
        share = self.weight_share if side == "left" else 1 - self.weight_share
        wrench = np.zeros(6)
        wrench[2] = share * self.weight
        return wrench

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
        """Numeric helpers: ``palm_targets(p)`` (both palms' ``R, c``) and
        ``handle_kinematics(p, pd)``: ``A_l, b_l, A_r, b_r, M(p), bias(p, pd)``;
        ``handle_motion(p, pd, pdd)``: the centre's twist ``[v_P; omega]`` and acceleration
        ``[a_P; alpha]`` (world axes), ``R`` and ``P``."""
        p, pd = ca.SX.sym("p", self.dof), ca.SX.sym("pd", self.dof)
        pdd = ca.SX.sym("pdd", self.dof)
        twist = ca.mtimes(self.motion.twist_map(p), pd)
        acceleration = ca.mtimes(self.motion.twist_map(p), pdd) + ca.mtimes(
            ca.jacobian(twist, p), pd
        )
        self._functions["handle_motion"] = ca.Function(
            "handle_motion",
            [p, pd, pdd],
            [twist, acceleration, self.motion.rotation(p), self.motion.centre(p)],
        )
        targets, maps = [], []
        for side in SIDES:
            targets += list(self.palm_target(p, side))
            maps += list(self.contact_twist_map(p, side, pd))
        self._functions["palm_targets"] = ca.Function("palm_targets", [p], targets)
        self._functions["handle_kinematics"] = ca.Function(
            "handle_kinematics",
            [p, pd],
            [*maps, self.motion.mass_matrix(p), self.motion.bias(p, pd)],
            ["p", "pd"],
            ["A_left", "b_left", "A_right", "b_right", "M", "bias"],
        )

    def _build(self) -> None:
        x = ca.SX.sym("x", self.nx)
        p, q_l, q_r, pd, qd_l, qd_r, tau_l, tau_r = self.split(x)
        q = {"left": q_l, "right": q_r}
        qd = {"left": qd_l, "right": qd_r}
        tau = {"left": tau_l, "right": tau_r}
        lhs = self.motion.mass_matrix(p)
        rhs = -self.motion.bias(p, pd)
        per_arm = {}
        for side, arm in self.arms.items():
            rows = arm.active_rows
            mass_matrix, bias, drift6 = arm.dynamics_terms(q[side], qd[side])
            _, _, jacobian6 = arm.kinematics(q[side])
            jacobian, drift = jacobian6[rows, :], drift6[rows]
            a6, b6 = self.contact_twist_map(p, side, pd)
            a, b = a6[rows, :], b6[rows]
            solved = ca.solve(mass_matrix, ca.horzcat(tau[side] - bias, jacobian.T))
            free_acc, minv_jt = solved[:, 0], solved[:, 1:]
            k = ca.mtimes(jacobian, minv_jt)
            kinv = ca.solve(k, ca.horzcat(ca.mtimes(jacobian, free_acc) + drift - b, a))
            lambda0, kinv_a = kinv[:, 0], kinv[:, 1:]
            lhs = lhs + ca.mtimes(a.T, kinv_a)
            rhs = rhs + ca.mtimes(a.T, lambda0)
            per_arm[side] = (lambda0, kinv_a, free_acc, minv_jt, rows)
        pdd = ca.solve(lhs, rhs)
        qdd, wrenches = {}, {}
        for side, (lambda0, kinv_a, free_acc, minv_jt, _rows) in per_arm.items():
            lam = lambda0 - ca.mtimes(kinv_a, pdd)
            qdd[side] = free_acc - ca.mtimes(minv_jt, lam)
            wrenches[side] = self._world_wrench(side, lam)
        acceleration = ca.vertcat(pdd, qdd["left"], qdd["right"])
        self._functions["accelerations"] = ca.Function(
            "accelerations",
            [x],
            [pdd, qdd["left"], qdd["right"], wrenches["left"], wrenches["right"]],
            ["x"],
            ["pdd", "qdd_left", "qdd_right", "wrench_left", "wrench_right"],
        )
        u = ca.SX.sym("u", self.nu)
        n = self.positions
        xdot = ca.vertcat(x[n : 2 * n], acceleration, u)
        self._functions["ode"] = ca.Function("ode", [x, u], [xdot], ["x", "u"], ["xdot"])
        # closure (position and velocity, active rows) and the palm wrenches in palm axes
        closure = []
        for side, arm in self.arms.items():
            rows = arm.active_rows
            rotation, position, jacobian6 = arm.kinematics(q[side])
            rotation_d, centre_d = self.palm_target(p, side)
            pose_error = ca.vertcat(position - centre_d, rotation_error(rotation, rotation_d))
            a6, _ = self.contact_twist_map(p, side)
            velocity_error = ca.mtimes(jacobian6, qd[side]) - ca.mtimes(a6, pd)
            closure += [pose_error[rows], velocity_error[rows]]
        palm_wrench = self._palm_wrenches(p, wrenches)
        self._functions["closure"] = ca.Function("closure", [x], [ca.vertcat(*closure)])
        self._functions["closure_pose"] = ca.Function(
            "closure_pose", [x], [ca.vertcat(*closure[::2])]
        )
        self._functions["palm_wrenches"] = ca.Function(
            "palm_wrenches", [x], palm_wrench, ["x"], ["left", "right"]
        )
        self._functions["hold"] = ca.Function("hold", [x], [self.hold_residual(p, wrenches)])
        # static grip torques at rest for given palm wrenches (world axes): g(q) + J^T w
        grips = []
        for side, arm in self.arms.items():
            w = ca.SX.sym(f"w_{side}", 6)
            _, _, jacobian6 = arm.kinematics(q[side])
            gravity = arm.symbolic.rnea(q[side], ca.SX.zeros(arm.nq), ca.SX.zeros(arm.nq))
            grips.append(
                ca.Function(f"grip_{side}", [q[side], w], [gravity + ca.mtimes(jacobian6.T, w)])
            )
        self._functions["grip_left"], self._functions["grip_right"] = grips

    def _world_wrench(self, side: str, lam):
        """The palm's world wrench (6) from its active rows ``lambda``; planar arms add the
        prescribed rows (`prescribed_wrench`)."""
        full = ca.SX(self.prescribed_wrench(side)) if self.planar else ca.SX.zeros(6, 1)
        for k, row in enumerate(self.arms[side].active_rows):
            full[row] = lam[k]
        return full

    def _palm_wrenches(self, p, world: dict) -> list:
        """World wrenches at the contact centres in each palm's axes (``R_d(p)^T``)."""
        out = []
        for side in SIDES:
            rotation_d, _ = self.palm_target(p, side)
            w = world[side]
            out.append(ca.vertcat(ca.mtimes(rotation_d.T, w[:3]), ca.mtimes(rotation_d.T, w[3:])))
        return out

    def closed_chain(self) -> tuple[ca.Function, ca.Function]:
        """The closed-chain dynamics as a linear system ``G(z, x) = 0`` in
        ``z = [pdd, qdd_l, qdd_r, lambda_l, lambda_r]`` (the module's three equations, with the
        arm's inverse dynamics ``rnea(q, qd, qdd) = M qdd + h`` and the palm's classical
        acceleration ``J qdd + d``): ``terms(x) -> (G_z, G(0, x))`` and
        ``state_jacobian(z, x) -> G_x``. ``G_z`` is symmetric,
        ``[[M_obj, 0, -A^T], [0, M, J^T], [-A, J, 0]]`` per arm."""
        if "closed_chain_terms" not in self._functions:
            self._build_closed_chain()
        return self._functions["closed_chain_terms"], self._functions["closed_chain_jacobian"]

    def _build_closed_chain(self) -> None:
        x = ca.SX.sym("x", self.nx)
        p, q_l, q_r, pd, qd_l, qd_r, tau_l, tau_r = self.split(x)
        nl, nr = self.sizes
        rows = {side: self.arms[side].active_rows for side in SIDES}
        d = self.dof
        z = ca.SX.sym("z", d + nl + nr + len(rows["left"]) + len(rows["right"]))
        pdd, qdd = z[:d], {"left": z[d : d + nl], "right": z[d + nl : d + nl + nr]}
        start = d + nl + nr
        lam = {
            "left": z[start : start + len(rows["left"])],
            "right": z[start + len(rows["left"]) :],
        }
        states = {"left": (q_l, qd_l, tau_l), "right": (q_r, qd_r, tau_r)}
        handle = ca.mtimes(self.motion.mass_matrix(p), pdd) + self.motion.bias(p, pd)
        arms, closures = [], []
        for side in SIDES:
            arm, active, (q, qd, tau) = self.arms[side], rows[side], states[side]
            _, _, jacobian6 = arm.kinematics(q)
            acceleration6 = arm.symbolic.frame_classical_acceleration(q, qd, qdd[side], arm.palm_id)
            a6, b6 = self.contact_twist_map(p, side, pd)
            jacobian, a = jacobian6[active, :], a6[active, :]
            arms.append(
                arm.symbolic.rnea(q, qd, qdd[side]) - tau + ca.mtimes(jacobian.T, lam[side])
            )
            closures.append(acceleration6[active] - b6[active] - ca.mtimes(a, pdd))
            handle = handle - ca.mtimes(a.T, lam[side])
        residual = ca.vertcat(handle, *arms, *closures)
        zero = ca.substitute(residual, z, ca.SX.zeros(z.shape))
        world = {side: self._world_wrench(side, lam[side]) for side in SIDES}
        self._functions["closed_chain_wrenches"] = ca.Function(
            "closed_chain_wrenches",
            [x, z],
            [*self._palm_wrenches(p, world), self.hold_residual(p, world)],
            ["x", "z"],
            ["left", "right", "hold"],
        )
        self._functions["closed_chain_terms"] = ca.Function(
            "closed_chain_terms", [x], [ca.jacobian(residual, z), zero], ["x"], ["G_z", "G_0"]
        )
        self._functions["closed_chain_jacobian"] = ca.Function(
            "closed_chain_jacobian", [z, x], [ca.jacobian(residual, x)], ["z", "x"], ["G_x"]
        )

    def ode_mx(self, x, u):
        """The same ``xdot`` as the ``ode`` function for MX arguments, with the linear solves
        as MX linear-solver nodes: their derivatives reuse the factorisation, where the SX
        form expands ``M^-1`` symbolically (cheaper for long chains)."""
        if "blocks" not in self._functions:
            xs = ca.SX.sym("x", self.nx)
            p, q_l, q_r, pd, qd_l, qd_r, *_ = self.split(xs)
            outputs = []
            for side, q, qd in (("left", q_l, qd_l), ("right", q_r, qd_r)):
                arm = self.arms[side]
                rows = arm.active_rows
                mass_matrix, bias, drift6 = arm.dynamics_terms(q, qd)
                _, _, jacobian6 = arm.kinematics(q)
                a6, b6 = self.contact_twist_map(p, side, pd)
                b = b6[rows]
                outputs += [mass_matrix, bias, jacobian6[rows, :], drift6[rows] - b, a6[rows, :]]
            outputs += [self.motion.mass_matrix(p), self.motion.bias(p, pd)]
            self._functions["blocks"] = ca.Function("blocks", [xs], outputs)
        blocks = self._functions["blocks"](x)
        p, q_l, q_r, pd, qd_l, qd_r, tau_l, tau_r = self.split(x)
        lhs, rhs = blocks[10], -blocks[11]
        per_arm = []
        for k, tau in enumerate((tau_l, tau_r)):
            mass_matrix, bias, jacobian, drift, a = blocks[5 * k : 5 * k + 5]
            solved = ca.solve(mass_matrix, ca.horzcat(tau - bias, jacobian.T), "ldl")
            free_acc, minv_jt = solved[:, 0], solved[:, 1:]
            kmat = ca.mtimes(jacobian, minv_jt)
            kinv = ca.solve(kmat, ca.horzcat(ca.mtimes(jacobian, free_acc) + drift, a), "ldl")
            lambda0, kinv_a = kinv[:, 0], kinv[:, 1:]
            lhs = lhs + ca.mtimes(a.T, kinv_a)
            rhs = rhs + ca.mtimes(a.T, lambda0)
            per_arm.append((lambda0, kinv_a, free_acc, minv_jt))
        pdd = ca.solve(lhs, rhs)
        qdd = [f - ca.mtimes(m, l0 - ca.mtimes(ka, pdd)) for l0, ka, f, m in per_arm]
        n = self.positions
        return ca.vertcat(x[n : 2 * n], pdd, qdd[0], qdd[1], u)

    def hold_residual(self, p, wrenches):
        """``[sum f_z - m g, sum (m_P)_x, sum (m_P)_y]``: zero when the palms hold the handle
        level by themselves (moments about the handle centre ``P``). None (0 rows) for the free
        handle, whose dynamics carries its weight."""
        if self.motion.name != "plane":
            return ca.SX(0, 1)
        total_fz, moment = -self.weight, ca.SX.zeros(2, 1)
        for side in SIDES:
            w = wrenches[side]
            lever = contact_point_in_object(side, self.handle.width)[0]
            r = ca.vertcat(lever * ca.cos(p[2]), lever * ca.sin(p[2]), 0)
            about_p = w[3:] + ca.cross(r, w[:3])
            total_fz = total_fz + w[2]
            moment = moment + about_p[:2]
        return ca.vertcat(total_fz, moment)

    # -- end grips -----------------------------------------------------------------------------

    def end_wrenches(self, p, fint: float, shear: float, twist: float) -> dict[str, np.ndarray]:
        """World wrenches of both palms holding the handle at rest at ``p``: the planar internal
        components (`internal_palm_components`), the weight shared by ``weight_share`` and the
        tilting moments that keep the handle level."""
        p = np.asarray(p, dtype=float)
        phi = p[2]
        ex = np.array([math.cos(phi), math.sin(phi), 0.0])
        ey = np.array([-math.sin(phi), math.cos(phi), 0.0])
        ez = np.array([0.0, 0.0, 1.0])
        palms = dict(zip(SIDES, internal_palm_components(fint, shear, twist, self.handle.width)))
        shares = {"left": self.weight_share, "right": 1 - self.weight_share}
        # palms' vertical forces at -+ (w/2) e_x turn the handle about e_y by (w/2)(fz_l - fz_r)
        unbalanced = self.handle.width / 2 * (shares["left"] - shares["right"]) * self.weight
        out = {}
        for side in SIDES:
            fn, ft, mz = palms[side]
            force = PALM_SIGN[side] * fn * ex + ft * ey + shares[side] * self.weight * ez
            moment = mz * ez - (unbalanced / 2) * ey
            out[side] = np.r_[force, moment]
        return out

    def corner_map(self) -> np.ndarray:
        return corner_map(self.handle.palm_half_width, self.palm_half_height)
