"""Pluggable integral costs of the optimal control problem.

Every cost is ``J = integral of L(x, u) dt`` over the movement, with state ``x = [p, pd, tau]``
and control ``u = taudot``. A cost is a weighted sum of named terms:

======================= ============================================ =========================
name                    integrand ``L``                              units of ``L``
======================= ============================================ =========================
torque_change           ``1/2 |taudot|^2`` (paper eq. 11, Uno &      (N m / s)^2
                        Kawato)
commanded_torque_change ``1/2 |d/dt (tau + B qd)|^2 =                (N m / s)^2
                        1/2 |taudot + B qdd|^2`` (Nakano et al.
                        1999), joint viscosity ``B`` per arm
min_jerk                ``1/2 |p'''|^2`` (Flash & Hogan), object     (m / s^3)^2, (rad / s^3)^2
                        jerk
torque                  ``1/2 |tau|^2``                              (N m)^2
fint_change             ``1/2 (d fint / dt)^2``                      (N / s)^2
======================= ============================================ =========================

``p'''`` and ``d fint/dt`` follow from the chain rule, ``(d/dx expr) . xdot``; the joint
accelerations of the commanded torque change from the closure, ``qdd_i = Gamma_i^-1 (pdd - a_i)``
(`bimanual.system_functions.joint_accelerations`). ``B = B_i`` [N m s/rad] is the option
``viscosity = (B_left, B_right)`` (default 0: then the term equals ``torque_change``).

Per-arm terms (`PER_ARM_COSTS`: ``torque_change``, ``commanded_torque_change``, ``torque``) sum
both arms' shares, each weighted by its arm weight (option ``arm_weights = (w_left, w_right)``,
default ``(1, 1)``): ``L = w_left L_left + w_right L_right``. The object-level terms
(``min_jerk``, ``fint_change``) have no arm weights. The NLP's cost parameters are
``w = [term weights, COST_PARAMETERS]`` (`cost_parameter_values`), so that one compiled library
serves every weight, arm weight and viscosity.

A cost without a torque-rate term (`TORQUE_RATE_COSTS`) leaves the optimum non-unique
(``min_jerk``, ``fint_change`` do not fix the internal forces) or ill-posed (``torque`` prices
no torque jump: its optimum jumps in the first interval, and IPOPT ran into its iteration limit
on every motion); the problem then adds ``REGULARIZATION * torque_change`` (a tiny weight,
reported in the summary's cost), with ``torque`` ``TORQUE_REGULARIZATION`` times its weight.
"""

from __future__ import annotations

import math
import numbers
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import casadi as ca

from .contact import PALM_INDEX
from .errors import InputError, OptionError

REGULARIZATION = 1e-4
TORQUE_REGULARIZATION = 1e-3
"""The torque-change weight per unit weight of ``torque`` when no torque-rate term is given
[s^2]: with `REGULARIZATION` the torque transient at the start is too fast for RK4 steps of
0.01 s (dynamics residual 1.1-1.7e-6 on 1-3, 2-3, 3-2), with 1e-3 it is resolved."""
# one term of a cost string: an optional weight (a decimal number), then a name; terms joined by +
_TERM = re.compile(
    r"(?:(?P<weight>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\*)?(?P<name>[a-z_]+)(?:\+(?=.)|$)"
)


@dataclass(frozen=True)
class NodeExpressions:
    """Symbols and expressions of one instant, handed to cost integrands."""

    x: ca.SX  # state [p, pd, tau] (12)
    u: ca.SX  # control taudot (6)
    xdot: ca.SX  # state derivative f(x, u)
    pdd: ca.SX  # object acceleration (3)
    palm: ca.SX  # palm components in the order of contact.PALM_COLUMNS (9)
    qdd: ca.SX | None = None  # joint accelerations of both arms [rad/s^2] (commanded cost only)
    viscosity: ca.SX | None = None  # joint viscosity B of each joint, u's order [N m s/rad]


def _commanded_torque_change(node: NodeExpressions) -> ca.SX:
    """``d/dt (tau + B qd) = taudot + B qdd`` [N m / s], per joint."""
    return node.u + node.viscosity * node.qdd


def _torque_change(node: NodeExpressions) -> ca.SX:
    return node.u


def _min_jerk(node: NodeExpressions) -> ca.SX:
    return ca.jtimes(node.pdd, node.x, node.xdot)


def _torque(node: NodeExpressions) -> ca.SX:
    return node.x[6:12]


def _fint_change(node: NodeExpressions) -> ca.SX:
    return ca.jtimes(node.palm[PALM_INDEX["fint"]], node.x, node.xdot)


# Each cost is 1/2 |r(x, u)|^2 with the residual r given here (least-squares form).
COST_RESIDUALS: dict[str, Callable[[NodeExpressions], ca.SX]] = {
    "torque_change": _torque_change,
    "commanded_torque_change": _commanded_torque_change,
    "min_jerk": _min_jerk,
    "torque": _torque,
    "fint_change": _fint_change,
}
CONTROL_ONLY_COSTS = {"torque_change"}
ALIASES = {
    "min_torque_change": "torque_change",
    "jerk": "min_jerk",
    "min_torque": "torque",
    "min_fint_change": "fint_change",
    "min_commanded_torque_change": "commanded_torque_change",
}
INTERNAL_FORCE_DETERMINED = {"torque_change", "commanded_torque_change", "torque"}
TORQUE_RATE_COSTS = {"torque_change", "commanded_torque_change"}
"""Terms that price the torque rate: without one, `with_regularization` adds one."""
PER_ARM_COSTS = ("torque_change", "commanded_torque_change", "torque")
"""Terms that sum a share of each arm (residuals in the order of ``u``: left joints, then right),
weighted by the arm weights."""
COST_PARAMETERS = ("arm_weight_left", "arm_weight_right", "viscosity_left", "viscosity_right")
"""The cost parameters after the term weights in ``w`` (dimensionless, N m s/rad)."""


def parse_cost(cost: str | Mapping[str, float]) -> dict[str, float]:
    """A cost as ``{term: weight}`` from ``"torque_change"``, ``"min_jerk+0.1*torque"`` or a dict."""
    if isinstance(cost, Mapping):
        items = list(cost.items())
    elif isinstance(cost, str):
        items = []
        text = cost.replace(" ", "")
        position = 0
        while position < len(text):
            match = _TERM.match(text, position)
            if not match:
                rest = text[position:].split("+", 1)[0] or text[position:]
                raise InputError(f"cost term {rest!r} is not of the form [weight*]name")
            items.append((match.group("name"), float(match.group("weight") or 1.0)))
            position = match.end()
    else:
        raise InputError(f"cost must be a string or a dict, got {type(cost).__name__}")
    weights: dict[str, float] = {}
    for name, weight in items:
        name = ALIASES.get(name, name)
        if name not in COST_RESIDUALS:
            raise InputError(f"unknown cost {name!r}; known costs: {', '.join(COST_RESIDUALS)}")
        if isinstance(weight, bool) or not isinstance(weight, numbers.Real):
            raise InputError(f"cost weight of {name!r} must be a number, got {weight!r}")
        if not (math.isfinite(weight) and weight >= 0):
            raise InputError(f"cost weight of {name!r} must be a finite number >= 0, got {weight}")
        weights[name] = weights.get(name, 0.0) + float(weight)
    if not weights:
        raise InputError("the cost is empty")
    if not any(w > 0 for w in weights.values()):
        raise InputError(f"every cost weight is zero: {weights}")
    return weights


def with_regularization(weights: dict[str, float]) -> dict[str, float]:
    """Add ``REGULARIZATION * torque_change`` when no term with a positive weight prices the
    torque rate (`TORQUE_RATE_COSTS`; module docstring), to a zero weight too (it keeps its
    place: the NLP's terms stay the same); with a ``torque`` term of weight ``w_tau`` the
    larger ``max(REGULARIZATION, TORQUE_REGULARIZATION w_tau)``."""
    if any(weights[name] > 0 for name in TORQUE_RATE_COSTS & set(weights)):
        return dict(weights)
    weight = max(REGULARIZATION, TORQUE_REGULARIZATION * weights.get("torque", 0.0))
    return {**weights, "torque_change": weight}


def check_cost_options(weights: Mapping[str, float], viscosity, arm_weights) -> None:
    """Refuse (`OptionError`) ``viscosity`` without a ``commanded_torque_change`` term of
    positive weight, and ``arm_weights`` other than ``(1, 1)`` without a per-arm term of positive
    weight (`PER_ARM_COSTS`), in the cost ``weights`` as given (before `with_regularization`)."""
    terms = "+".join(weights)
    if viscosity is not None and not weights.get("commanded_torque_change", 0.0) > 0:
        raise OptionError(
            "viscosity",
            viscosity,
            f"cost {terms!r}",
            "the joint viscosity enters only the cost commanded_torque_change: add it, "
            "e.g. --cost commanded_torque_change",
        )
    if arm_weights is not None and tuple(arm_weights) != (1.0, 1.0):
        if not any(weights.get(name, 0.0) > 0 for name in PER_ARM_COSTS):
            raise OptionError(
                "arm_weights",
                arm_weights,
                f"cost {terms!r}",
                f"arm weights weigh only the per-arm terms {', '.join(PER_ARM_COSTS)}; "
                "the object-level terms have none",
            )


def cost_parameter_values(viscosity, arm_weights) -> list[float]:
    """The values of `COST_PARAMETERS`: the arm weights (default 1, 1), then the viscosities
    [N m s/rad] (default 0, 0)."""
    left, right = arm_weights if arm_weights is not None else (1.0, 1.0)
    b_left, b_right = viscosity if viscosity is not None else (0.0, 0.0)
    return [float(left), float(right), float(b_left), float(b_right)]


def arm_weighted(residual, arm_weights, sizes: tuple[int, int]):
    """A per-arm residual (left joints, then right) scaled by ``sqrt(w_left)``, ``sqrt(w_right)``
    so that ``1/2 |r|^2 = w_left 1/2 |r_left|^2 + w_right 1/2 |r_right|^2``."""
    left, right = sizes
    return ca.vertcat(
        ca.sqrt(arm_weights[0]) * residual[:left],
        ca.sqrt(arm_weights[1]) * residual[left : left + right],
    )
