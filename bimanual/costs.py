"""Pluggable integral costs of the optimal control problem.

Every cost is ``J = integral of L(x, u) dt`` over the movement, with state ``x = [p, pd, tau]``
and control ``u = taudot``. A cost is a weighted sum of named terms:

============== =================================================== ============================
name           integrand ``L``                                     units of ``L``
============== =================================================== ============================
torque_change  ``1/2 |taudot|^2`` (paper eq. 11, Uno & Kawato)     (N m / s)^2
min_jerk       ``1/2 |p'''|^2`` (Flash & Hogan), object jerk        (m / s^3)^2, (rad / s^3)^2
torque         ``1/2 |tau|^2``                                      (N m)^2
fint_change    ``1/2 (d fint / dt)^2``                              (N / s)^2
============== =================================================== ============================

``p'''`` and ``d fint/dt`` follow from the chain rule, ``(d/dx expr) . xdot``. Costs that do not
fix the internal forces (``min_jerk``, ``fint_change``) leave the optimum non-unique; the
problem then adds ``REGULARIZATION * torque_change`` (a tiny weight, reported in the summary).
"""

from __future__ import annotations

import math
import numbers
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import casadi as ca

from .contact import PALM_INDEX
from .errors import InputError

REGULARIZATION = 1e-4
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
}
INTERNAL_FORCE_DETERMINED = {"torque_change", "torque"}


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
    """Add ``REGULARIZATION * torque_change`` when no term with a positive weight fixes the
    internal forces (a zero weight keeps its place: the NLP's terms stay the same)."""
    if any(weights[name] > 0 for name in INTERNAL_FORCE_DETERMINED & set(weights)):
        return dict(weights)
    return {**weights, "torque_change": REGULARIZATION}
