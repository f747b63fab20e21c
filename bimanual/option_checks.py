"""The check of each option's value, by option name (`CHECKS`): its type and range, one rule
each, with messages that name the option. `bimanual.options.OcpOptions` runs them; this module
imports nothing heavy.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

from . import grip_models
from .choices import CONTACTS, DERIVATIVES, GRIPS, HESSIANS, SOLVERS
from .errors import InputError


def is_integer(value: Any) -> bool:
    """Whether ``value`` is an integer (Python or NumPy), not a bool."""
    return (
        isinstance(value, numbers.Integral)
        and not isinstance(value, bool)
        and (type(value).__name__ != "bool_")
    )


NODES_RANGE = (10, 2000)
"""Shooting intervals ``N`` of a solve: fewer do not resolve a movement, 2000 take about 1 GB."""


def check_nodes(value: Any, name: str = "nodes") -> int:
    """The number of shooting intervals, checked: an integer in `NODES_RANGE` (the one rule)."""
    low, high = NODES_RANGE
    if not is_integer(value) or not low <= value <= high:
        raise InputError(f"{name} must be an integer >= {low} and <= {high}, got {value!r}")
    return int(value)


def _boolean(name: str, value: Any) -> bool:
    if not isinstance(value, bool) and type(value).__name__ != "bool_":
        raise InputError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def _choice(values: tuple[str, ...]):
    def check(name: str, value: Any) -> str:
        if not isinstance(value, str) or value not in values:
            raise InputError(f"{name} must be one of {values}, got {value!r}")
        return value

    return check


def _integer_at_least(low: int, high: float = math.inf):
    def check(name: str, value: Any) -> int:
        if not is_integer(value) or not low <= value <= high:
            if (low, high) == (1, math.inf):
                raise InputError(f"{name} must be a positive integer, got {value!r}")
            bound = f">= {low}" if high == math.inf else f"in [{low}, {high}]"
            raise InputError(f"{name} must be an integer {bound}, got {value!r}")
        return int(value)

    return check


def _number(positive: bool):
    def check(name: str, value: Any) -> float:
        ok = isinstance(value, numbers.Real) and not isinstance(value, bool)
        ok = ok and math.isfinite(value) and (value > 0 if positive else value >= 0)
        if not ok:
            unit = {"fn_min": " N", "torque_limit": " N m"}.get(name, "")
            raise InputError(
                f"{name} must be {'positive' if positive else '>= 0'}{unit}, got {value!r}"
            )
        return float(value)

    return check


def _compile(name: str, value: Any) -> bool | str:
    if type(value).__name__ not in ("bool", "str") or value not in (True, False, "auto"):
        raise InputError(f"compile must be True, False or 'auto', got {value!r}")
    return value


def _grip_parameter(name: str, value: Any) -> float:
    return grip_models.parameter(name).check(value)


ARM_PAIR_HIGH = {"viscosity": 10.0, "arm_weights": 100.0}
"""Upper bounds of the per-arm pairs: viscosity [N m s/rad], arm weights (dimensionless)."""


def _arm_pair(name: str, value: Any) -> tuple[float, float]:
    """``(left, right)`` numbers in ``[0, ARM_PAIR_HIGH[name]]``; one number for both arms."""
    high = ARM_PAIR_HIGH[name]
    unit = " N m s/rad" if name == "viscosity" else ""
    values = [value] if isinstance(value, numbers.Real) else value
    try:
        pair = [v for v in values]
    except TypeError:
        pair = []
    if len(pair) == 1:
        pair = pair * 2
    ok = len(pair) == 2 and all(
        isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(v) for v in pair
    )
    if not ok or not all(0 <= v <= high for v in pair):
        raise InputError(
            f"{name} must be one number or a (left, right) pair in [0, {high:g}]{unit}, "
            f"got {value!r}"
        )
    if name == "arm_weights" and not any(v > 0 for v in pair):
        raise InputError(f"arm_weights must not both be zero, got {value!r}")
    return float(pair[0]), float(pair[1])


CHECKS = {
    "nodes": lambda name, value: check_nodes(value, name),
    "solver": _choice(SOLVERS),
    "substeps": _integer_at_least(1),
    "fn_min": _number(positive=False),
    "cop_limit": _boolean,
    "joint_limits": _boolean,
    "torque_limit": _number(positive=True),
    "tolerance": _number(positive=True),
    "max_iterations": _integer_at_least(1),
    "hessian": _choice(HESSIANS),
    "compile": _compile,
    "print_level": _integer_at_least(0, 12),
    "velocity_limits": _boolean,
    "torque_limits": _boolean,
    "expand": _boolean,
    "hold_level": _boolean,
    "contact": _choice(CONTACTS),
    "friction_facets": _integer_at_least(4, 32),
    "derivatives": _choice(DERIVATIVES),
    "grip": _choice(GRIPS),
    **{name: _grip_parameter for name in grip_models.PARAMETER_NAMES},
    "viscosity": _arm_pair,
    "arm_weights": _arm_pair,
}
