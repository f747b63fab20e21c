"""The path constraints of a planar node: friction cones, normal forces, centres of pressure,
the grip model's rows (`bimanual.grip_models`) and joint limits, as one CasADi function.

``theta`` is the NLP's parameter vector: the system's numbers (`BimanualSystem.theta`), then
the grip model's (`grip_numbers`). With ``grip="chance"`` the rows read the load's rate
``dL_i/dt = (dL_i/dx) xdot(x, u)`` and the path takes the node's control, ``path(x, u, theta)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from . import grip_models
from .contact import FRICTION_SMOOTHING_N2, PALM_INDEX
from .options import OcpOptions
from .system import BimanualSystem, system_parameter
from .system_functions import SIDES


def _differentiable(*inputs: bool) -> dict:
    """Function options marking which inputs are differentiated (the parameters are not)."""
    return {"is_diff_in": list(inputs)}


def grip_size(options: OcpOptions) -> int:
    """How many numbers the grip model adds to ``theta`` (`grip_numbers`)."""
    return len(grip_models.PARAMETERS[options.grip or "coulomb"])


def grip_numbers(options: OcpOptions) -> np.ndarray:
    """The grip model's numbers, the tail of the NLP's ``theta`` (`grip_models.parameter_vector`)."""
    grip = options.grip or "coulomb"
    values = grip_models.values_of(options)
    return np.array(grip_models.parameter_vector(grip, values), dtype=float)


@dataclass(frozen=True)
class GripTerms:
    """What the grip models read at a planar node: the palm components, the handle's velocity
    in object axes and the loads' rates ``dL_i/dt = (dL_i/dx) xdot(x, u)``."""

    x: ca.SX
    u: ca.SX
    xdot: ca.SX
    palm: ca.SX
    theta: ca.SX
    numbers: ca.SX

    def rows(self, grip: str, with_rate: bool) -> tuple[list, list[str]]:
        palm, theta = self.palm, self.theta
        palms = {
            side: tuple(palm[PALM_INDEX[f"{name}_{side}"]] for name in ("fn", "ft", "fz"))
            for side in SIDES
        }
        phi, (vx, vy) = self.x[2], (self.x[3], self.x[4])
        velocity = (  # the handle's velocity in object axes
            ca.cos(phi) * vx + ca.sin(phi) * vy,
            -ca.sin(phi) * vx + ca.cos(phi) * vy,
            0.0,
        )
        rates = None
        if with_rate:
            rates = {
                side: ca.jtimes(grip_models.load(ft, fz), self.x, self.xdot)
                for side, (_, ft, fz) in palms.items()
            }
        numbers = [self.numbers[k] for k in range(self.numbers.numel())]
        return grip_models.grip_rows(
            grip,
            palms,
            system_parameter(theta, "mu"),
            system_parameter(theta, "mass"),
            numbers,
            velocity=velocity,
            load_rates=rates,
        )


def path_constraints(
    system: BimanualSystem,
    options: OcpOptions,
    x: ca.SX,
    palm: ca.SX,
    theta: ca.SX,
    grip: GripTerms,
    with_rate: bool = False,
):
    """Friction cones, normal forces, centres of pressure, the grip model's rows
    (`bimanual.grip_models`; the load's rate only ``with_rate``) and joint limits."""
    mu = system_parameter(theta, "mu")
    half_width = system_parameter(theta, "palm_half_width")
    fn, ft, fz, mz = (
        {side: palm[PALM_INDEX[f"{name}_{side}"]] for side in ("left", "right")}
        for name in ("fn", "ft", "fz", "mz")
    )
    values, lower, upper, names = [], [], [], []
    for side in ("left", "right"):
        values += [
            mu * fn[side] - ca.sqrt(ft[side] ** 2 + fz[side] ** 2 + FRICTION_SMOOTHING_N2),
            fn[side],
        ]
        lower += [0.0, options.fn_min]
        upper += [np.inf, np.inf]
        names += [f"friction_{side}", f"normal_force_{side}"]
        if options.cop_limit:
            values += [half_width * fn[side] - mz[side], half_width * fn[side] + mz[side]]
            lower += [0.0, 0.0]
            upper += [np.inf, np.inf]
            names += [f"centre_of_pressure_{side}"] * 2
    rows, row_names = grip.rows(options.grip, with_rate)
    values += rows
    lower, upper, names = (
        lower + [0.0] * len(rows),
        upper + [np.inf] * len(rows),
        names + row_names,
    )
    if options.joint_limits:
        q_left, q_right = system.parametric.ik(x[:3], theta[: system.theta.size])
        for side, q in (("left", q_left), ("right", q_right)):
            arm = system.arms[side]
            values.append(q)
            lower += list(np.maximum(arm.lower, -1e6))
            upper += list(np.minimum(arm.upper, 1e6))
            names += [f"joint_limit_{side}_{arm.model.names[j + 1]}" for j in range(arm.nq)]
    if with_rate:
        inputs, input_names, diff = [x, grip.u, theta], ["x", "u", "theta"], (True, True, False)
    else:
        inputs, input_names, diff = [x, theta], ["x", "theta"], (True, False)
    path = ca.Function(
        "interval_path",
        inputs,
        [ca.vertcat(*values)],
        input_names,
        ["g"],
        _differentiable(*diff),
    )
    return path, (np.array(lower), np.array(upper), names)
