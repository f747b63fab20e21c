"""One check of a result: a measured value against its tolerance (either model's solutions).

A check holds an upper bound (a residual or an error, ``value <= tolerance``) or a lower bound
(a margin, ``value >= tolerance``, the tolerance a small negative number). A result keeps its
checks as a mapping from name to `Check`, in the order they ran; its ``summary.json`` writes
them as ``{name: {name, value, tolerance, passed, detail}}``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from .errors import InputError


@dataclass
class Check:
    """One check of a solution: its measured ``value`` against a ``tolerance``."""

    name: str
    value: float
    tolerance: float
    passed: bool
    detail: str = ""

    @classmethod
    def of(
        cls, name: str, value: float, tolerance: float, lower_bound: bool, detail: str = ""
    ) -> Check:
        """The check of ``value``: ``value >= tolerance`` for a ``lower_bound`` (a margin),
        else ``value <= tolerance`` (NaN fails either way)."""
        value = float(value)
        passed = value >= tolerance if lower_bound else value <= tolerance
        return cls(name, value, tolerance, bool(passed), detail)


def checks_from_summary(recorded: Any, where: str = "summary.json") -> dict[str, Check]:
    """The checks a ``summary.json`` recorded: the mapping of `Check` fields by name (or the list
    of them that 3-D results before this version wrote); ``null`` values are NaN."""
    items = recorded.values() if isinstance(recorded, Mapping) else recorded
    checks = {}
    try:
        for item in items:
            value = math.nan if item.get("value") is None else float(item["value"])
            checks[item["name"]] = Check(
                item["name"],
                value,
                float(item["tolerance"]),
                bool(item["passed"]),
                str(item.get("detail", "")),
            )
    except (AttributeError, KeyError, TypeError, ValueError) as error:
        raise InputError(f"{where}: malformed checks ({error!r})") from None
    return checks
