"""One arm of a 3-D system: a serial chain with a palm contact frame, its CasADi terms and IK.

Notation (Pinocchio's ``LOCAL_WORLD_ALIGNED``): the palm twist is ``[v_c; omega] = J(q) qd``
(6 x n), ``v_c`` the velocity of the contact centre ``c`` and ``omega`` the angular velocity, both
in world axes; its classical acceleration is ``J qdd + d(q, qd)``.

**Active rows.** A chain whose joints cannot move some components of the palm twist (a planar
arm of vertical axes never moves ``v_z``, ``omega_x``, ``omega_y``) has those rows of ``J`` zero
in every configuration. The closure is written only on the rows the arm moves (`active_rows`),
so that its constraint Jacobian keeps full rank; the wrench components of the other rows are
carried by the joints' bearings and do not enter the arm's torques.
"""

from __future__ import annotations

import math
import threading

import casadi as ca
import numpy as np
import pinocchio as pin

from ..errors import ModelError, UnreachablePoseError
from ..symbolic import SymbolicModel
from ..transcription.solver import locked_call

ROW_NAMES = ("vx", "vy", "vz", "wx", "wy", "wz")
CLOSURE_ITERATIONS = 50  # projection steps of `SpatialArm._nearest_closure` at most
CLOSURE_REACH = 0.25
"""The farthest [rad, norm over the joints] `SpatialArm._nearest_closure` goes from its start:
the minimum-jerk path's nodes are at most 0.05 rad apart at N = 50 and 0.19 at N = 12 (human,
Panda, Baxter pairs, motions 1-3, 2-4, 1-4, 3-2, where IPOPT's way does not jump)."""


def rotation_error(rotation, rotation_desired):
    """Rotation error in world axes, ``R_d vee((E - E^T) / 2)`` with ``E = R_d^T R``.

    Zero exactly when ``R = R_d`` (for errors below pi); equal to the rotation vector to first
    order. Works on NumPy arrays and CasADi expressions."""
    if isinstance(rotation, np.ndarray) and isinstance(rotation_desired, np.ndarray):
        e = rotation_desired.T @ rotation
        vee = 0.5 * np.array([e[2, 1] - e[1, 2], e[0, 2] - e[2, 0], e[1, 0] - e[0, 1]])
        return rotation_desired @ vee
    e = ca.mtimes(rotation_desired.T, rotation)
    vee = 0.5 * ca.vertcat(e[2, 1] - e[1, 2], e[0, 2] - e[2, 0], e[1, 0] - e[0, 1])
    return ca.mtimes(rotation_desired, vee)


class SpatialArm:
    """A chain from its root to a palm contact frame, placed in the world.

    Args:
        side: ``"left"`` or ``"right"``.
        model: `pinocchio.Model` of the chain only (1-DoF joints), placed in the world.
        palm_frame: name of the contact frame (x inward normal, z up when holding).
        nominal: IK start configuration (defaults to mid-range).
        gravity: magnitude of gravity along -z [m/s^2].
        label: what to call the arm in messages.
    """

    def __init__(
        self,
        side: str,
        model: pin.Model,
        palm_frame: str,
        nominal: np.ndarray | None = None,
        gravity: float = 9.81,
        label: str = "",
    ):
        self.side = side
        self.label = label or f"{side} arm"
        self.gravity = float(gravity)
        self.model = pin.Model(model)
        self.model.gravity = pin.Motion(np.array([0.0, 0.0, -gravity]), np.zeros(3))
        self._per_thread = threading.local()
        self.symbolic = SymbolicModel(self.model)  # ModelError on an unsupported joint
        self.palm_frame = palm_frame
        self.palm_id = self.symbolic.frame_id(palm_frame)
        self.nq = self.model.nv
        self.joint_names = [self.model.names[j] for j in range(1, self.model.njoints)]
        self.lower = np.array(self.model.lowerPositionLimit, dtype=float)
        self.upper = np.array(self.model.upperPositionLimit, dtype=float)
        self.velocity_limit = np.array(self.model.velocityLimit, dtype=float)
        self.effort_limit = np.array(self.model.effortLimit, dtype=float)
        reference = np.where(
            np.isfinite(self.lower) & np.isfinite(self.upper) & (self.upper - self.lower < 1e3),
            0.5 * (self.lower + self.upper),
            0.0,
        )
        self.nominal = reference if nominal is None else np.asarray(nominal, dtype=float)
        if self.nominal.size != self.nq:
            raise ModelError(f"{self.label}: nominal has {self.nominal.size} values, not {self.nq}")
        self.active_rows = self._find_active_rows()
        self._build_functions()

    def __reduce__(self):
        """Pickled as its arguments (the Pinocchio model pickles): the CasADi functions and
        IK solvers are built again."""
        arguments = (self.side, self.model, self.palm_frame, self.nominal, self.gravity, self.label)
        return (type(self), arguments)

    @property
    def data(self) -> pin.Data:
        """Pinocchio's workspace of `model`, one per thread: its algorithms write their results
        into it, so that threads sharing one would read each other's."""
        data = getattr(self._per_thread, "data", None)
        if data is None:
            data = self._per_thread.data = self.model.createData()
        return data

    # -- structure -----------------------------------------------------------------------------

    def _find_active_rows(self) -> list[int]:
        rng = np.random.default_rng(0)
        lower = np.where(np.isfinite(self.lower), self.lower, -math.pi)
        upper = np.where(np.isfinite(self.upper), self.upper, math.pi)
        size = np.zeros(6)
        for q in rng.uniform(np.maximum(lower, -math.pi), np.minimum(upper, math.pi), (8, self.nq)):
            size = np.maximum(size, np.abs(self.jacobian(q)).max(axis=1))
        rows = [i for i in range(6) if size[i] > 1e-9]
        if len(rows) > self.nq:
            if len(rows) < 6 or self.nq < 6:
                raise ModelError(
                    f"{self.label}: {self.nq} joints cannot hold the palm on the handle: they "
                    f"move {len(rows)} palm twist components ({', '.join(ROW_NAMES[i] for i in rows)})"
                    "; the closure needs at least as many joints as moved components"
                )
        if self.nq > len(rows) + 1:
            raise ModelError(
                f"{self.label}: {self.nq} joints for {len(rows)} palm twist components; chains "
                "with more than one redundant joint are not supported (lock some joints)"
            )
        if rows not in ([0, 1, 5], [0, 1, 2, 3, 4, 5]):
            raise ModelError(
                f"{self.label}: the palm moves the twist components "
                f"{', '.join(ROW_NAMES[i] for i in rows)}; supported are planar arms (vx, vy, wz) "
                "and spatial arms (all six)"
            )
        return rows

    @property
    def redundancy(self) -> int:
        """Joints beyond the palm twist components the arm moves (0 or 1)."""
        return self.nq - len(self.active_rows)

    @property
    def planar(self) -> bool:
        return self.active_rows == [0, 1, 5]

    # -- numbers by Pinocchio ------------------------------------------------------------------

    def palm_placement(self, q) -> pin.SE3:
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        return pin.SE3(self.data.oMf[self.palm_id])

    def jacobian(self, q) -> np.ndarray:
        """Palm Jacobian (6 x n) in ``LOCAL_WORLD_ALIGNED`` by Pinocchio."""
        q = np.asarray(q, dtype=float)
        pin.computeJointJacobians(self.model, self.data, q)
        pin.framesForwardKinematics(self.model, self.data, q)
        return pin.getFrameJacobian(
            self.model, self.data, self.palm_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )

    # -- CasADi terms --------------------------------------------------------------------------

    def _build_functions(self) -> None:
        q, qd = ca.SX.sym("q", self.nq), ca.SX.sym("qd", self.nq)
        rotation, position = self.symbolic.frame_placement(q, self.palm_id)
        jacobian = self.symbolic.frame_jacobian(q, self.palm_id)
        self.kinematics = ca.Function(
            f"{self.side}_kinematics",
            [q],
            [rotation, position, jacobian],
            ["q"],
            ["rotation", "position", "jacobian"],
        )
        drift = self.symbolic.frame_classical_acceleration(
            q, qd, ca.SX.zeros(self.nq), self.palm_id
        )
        self.dynamics_terms = ca.Function(
            f"{self.side}_dynamics_terms",
            [q, qd],
            [self.symbolic.mass_matrix(q), self.symbolic.nonlinear_effects(q, qd), drift],
            ["q", "qd"],
            ["mass_matrix", "nonlinear_effects", "palm_drift"],
        )

    # -- inverse kinematics --------------------------------------------------------------------

    def _ik_terms(self) -> dict[str, ca.SX]:
        """The IK's symbols and terms: ``q``, ``target`` (``R_d`` column-major, ``c_d``,
        ``q_ref``), the pose error ``e(q)`` on the active rows (position, `rotation_error`), the
        Frobenius distance ``|c - c_d|^2 + |R - R_d|^2 / 2`` and the alignment
        ``trace(R_d^T R)``."""
        q = ca.SX.sym("q", self.nq)
        target = ca.SX.sym("target", 12 + self.nq)  # R (column-major), c, q_ref
        rotation_d = ca.reshape(target[:9], 3, 3)
        centre_d, q_ref = target[9:12], target[12:]
        rotation, position, _ = self.kinematics(q)
        error = ca.vertcat(position - centre_d, rotation_error(rotation, rotation_d))
        return {
            "q": q,
            "target": target,
            "q_ref": q_ref,
            "error": error[self.active_rows],
            "frobenius": ca.sumsqr(position - centre_d) + 0.5 * ca.sumsqr(rotation - rotation_d),
            "alignment": ca.trace(ca.mtimes(rotation_d.T, rotation)),
        }

    def _ik_solvers(self):
        """Two small NLPs over ``q`` within the joint limits (CasADi's IPOPT), and two functions:

        - ``reach``: ``min |e(q)|^2 + 1e-6 |q - q_ref|^2`` (how close the palm can come);
        - ``close``: ``min |q - q_ref|^2`` s.t. ``e(q) = 0`` (the nearest exact closure);
        - ``error``: ``[e(q); sqrt(frobenius)]``;
        - ``closure``: ``e(q)``, its Jacobian and the alignment (`_nearest_closure`);

        with ``e`` the pose error (position, `rotation_error`) on the active rows.
        """
        if getattr(self, "_ik", None) is None:
            t = self._ik_terms()
            q, target, error = t["q"], t["target"], t["error"]
            # rotation_error vanishes at R = R_d and also at half turns from it: the reach
            # objective uses |R - R_d|^2 (zero only at R_d), the closure asks trace(R_d^T R) >= 1
            # (less than a quarter turn away)
            options = {
                "print_time": False,
                "ipopt.print_level": 0,
                "ipopt.sb": "yes",
                "ipopt.tol": 1e-12,
            }
            reach = {"x": q, "p": target, "f": t["frobenius"] + 1e-6 * ca.sumsqr(q - t["q_ref"])}
            close = {
                "x": q,
                "p": target,
                "f": ca.sumsqr(q - t["q_ref"]),
                "g": ca.vertcat(error, t["alignment"]),
            }
            self._ik = (
                ca.nlpsol(f"{self.side}_reach", "ipopt", reach, options),
                ca.nlpsol(f"{self.side}_close", "ipopt", close, options),
                ca.Function("error", [q, target], [ca.vertcat(error, ca.sqrt(t["frobenius"]))]),
                ca.Function("closure", [q, target], [error, ca.jacobian(error, q), t["alignment"]]),
            )
        return self._ik

    def _nearest_closure(self, target: np.ndarray, reference: np.ndarray, lower, upper):
        """``close`` of `_ik_solvers` by projections, from a nearby ``reference`` (the previous
        node's joints): ``q <- q_ref + J^+ (J (q - q_ref) - e(q))``, ``J^+`` the least-norm
        inverse of ``J = de/dq``. Its fixed point has ``e(q) = 0`` and ``q - q_ref`` in the
        row space of ``J``: a KKT point of ``min |q - q_ref|^2`` s.t. ``e(q) = 0``, reached at a
        linear rate of order ``|q - q_ref|``.

        Only a local one is kept, so that it is the one IPOPT's way finds: its distance from
        ``q_ref`` at most `CLOSURE_REACH` [rad] and 1.5 times the first (linearised) step's (a
        7-joint arm's closures have several such points; one farther than the linearisation
        says is another). Returns ``q``, or ``None`` (IPOPT's way then) when it has not converged
        in `CLOSURE_ITERATIONS` steps, ``J`` is near singular, the point is not local, or ``q``
        leaves the joint limits or the quarter turn."""
        closure = self._ik_solvers()[3]
        q = reference.copy()
        first = None
        for _ in range(CLOSURE_ITERATIONS):
            error, jacobian, alignment = (np.array(v) for v in closure(q, target))
            gram = jacobian @ jacobian.T
            if np.linalg.cond(gram) > 1e10:
                return None
            rhs = jacobian @ (q - reference) - error.ravel()
            step = reference + jacobian.T @ np.linalg.solve(gram, rhs) - q
            q = q + step
            first = np.linalg.norm(step) if first is None else first
            if np.abs(step).max() <= 1e-14 * (1.0 + np.abs(q).max()):
                error, _, alignment = (np.array(v) for v in closure(q, target))
                distance = np.linalg.norm(q - reference)
                local = distance <= min(CLOSURE_REACH, 1.5 * first + 1e-12)
                inside = np.all(q >= lower) and np.all(q <= upper)
                closed = 1.0 <= alignment.item() <= 3.5 and np.abs(error).max() < 1e-12
                return q if local and inside and closed else None
        return None

    def ik(self, placement: pin.SE3, start=None, what: str = "pose") -> np.ndarray:
        """Joint values inside the limits that put the palm frame at ``placement``, nearest to
        ``start`` (default the nominal configuration); see `_ik_solvers`. From a ``start``
        (a path's previous node) the projections of `_nearest_closure` find it, IPOPT's two
        NLPs where they do not converge.

        Raises `UnreachablePoseError` naming the arm and how far the palm stays from the pose.
        """
        reach, close, error, _ = self._ik_solvers()
        reference = np.array(self.nominal if start is None else start, dtype=float)
        target = np.r_[
            np.asarray(placement.rotation).ravel(order="F"), placement.translation, reference
        ]
        lower = np.where(np.isfinite(self.lower), self.lower, -1e6)
        upper = np.where(np.isfinite(self.upper), self.upper, 1e6)
        if start is not None:  # a nearby start (the previous node's): projections suffice
            q = self._nearest_closure(target, reference, lower, upper)
            if q is not None:
                return q
        best, best_error = None, np.inf
        rng = np.random.default_rng(0)  # then seeded restarts inside the limits
        box_lower, box_upper = np.maximum(lower, -math.pi), np.minimum(upper, math.pi)
        starts = [reference, self.nominal] + list(rng.uniform(box_lower, box_upper, (30, self.nq)))
        for q0 in starts:
            result, _ = locked_call(
                reach, x0=np.clip(q0, lower, upper), p=target, lbx=lower, ubx=upper
            )
            q = np.array(result["x"]).ravel()
            value = float(np.linalg.norm(np.array(error(q, target)).ravel()))
            if value < best_error:
                best, best_error = q, value
            if best_error < 1e-4:
                break
        if best_error < 1e-4:  # reachable: the nearest exact closure from there
            zero = np.zeros(len(self.active_rows))
            result, _ = locked_call(
                close,
                x0=best,
                p=target,
                lbx=lower,
                ubx=upper,
                lbg=np.r_[zero, 1.0],
                ubg=np.r_[zero, 3.5],
            )
            q = np.clip(np.array(result["x"]).ravel(), lower, upper)  # IPOPT relaxes bounds
            best_error = float(np.linalg.norm(np.array(error(q, target)).ravel()))
            if best_error < 1e-7:
                return q
        if best_error >= 1e-7:
            e = np.array(error(best, target)).ravel()
            distance = float(np.linalg.norm(e[: min(3, len(e))]))
            raise UnreachablePoseError(
                f"{what} is out of reach of the {self.label}: with its joints inside their limits "
                f"its palm stays {distance:.3f} m (pose error {best_error:.3g}) from the handle's "
                "side plate",
                self.side,
                distance,
            )
        raise AssertionError("unreachable")  # pragma: no cover
