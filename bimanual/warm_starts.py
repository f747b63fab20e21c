"""Warm starts where solves repeat: a solve started from the nearest solved case, and solved
again from the model's own guess when that start does not end ``solved``.

A warm start only changes where the solver starts: from a previous solution's states and
controls, and for a planar solve of the same NLP from IPOPT's multipliers too
(`bimanual.ocp.solve`, ``options["warm_start"]``). The optimum it reaches is that of the cold
solve wherever the problem has one local optimum near both starts; the callers define
*nearest* (`bimanual.identification_grid`: the weights on the grid; `bimanual.sweeps`: the
case's grid values; `bimanual.scorecards`: the job's motion) so that it depends on nothing but
the inputs and their order.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, TypeVar

Result = TypeVar("Result")


def warm_or_cold(solve_from: Callable[[Any], Result], warm: Any | None) -> tuple[Result, bool]:
    """``solve_from(warm)``, and ``solve_from(None)`` (the cold guess) when that raises or
    does not end with ``status == "solved"``; returns the result and whether the warm start
    was kept. An error of the task itself is raised by the cold solve."""
    if warm is None:
        return solve_from(None), False
    try:
        result = solve_from(warm)
    except Exception:  # noqa: BLE001 - a start that does not fit: the cold solve says why
        return solve_from(None), False
    if getattr(result, "status", None) == "solved":
        return result, True
    return solve_from(None), False


def fewest_differences(values: Sequence[Any], candidates: Sequence[Sequence[Any]]) -> int | None:
    """The index of the candidate whose values differ from ``values`` in the fewest places (of
    equal counts the last candidate: the latest solved); ``None`` without candidates."""
    if not candidates:
        return None
    counts = [sum(a != b for a, b in zip(values, other)) for other in candidates]
    return max(range(len(counts)), key=lambda k: (-counts[k], k))
