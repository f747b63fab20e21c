"""What every optimal control of the toolkit shares with its NLP solver, written once: IPOPT's
settings from the options, the call with the Ctrl-C guard, and the outcome of a solve.

The outcome of a solve (`outcome`): ``"solved"`` only when the solver converged *and* every
check of the solution holds; ``"infeasible"`` when the solver says the constraints cannot hold
(`bimanual.choices.INFEASIBLE_SOLVER_STATUSES`); else ``"failed"``. The message names the
solver's status, the first failed check and, when given, the binding constraint families.
"""

from __future__ import annotations

import time
from collections import OrderedDict
from collections.abc import Callable
from typing import Any

import casadi as ca

from ..checks import Check
from ..choices import INFEASIBLE_SOLVER_STATUSES
from ..interrupts import watch_sigint


def ipopt_options(options: Any) -> dict[str, Any]:
    """IPOPT's settings of a solve (``options``: `bimanual.options.OcpOptions`, resolved)."""
    return {
        "print_time": False,
        "ipopt.print_level": options.print_level,
        "ipopt.sb": "yes",
        "ipopt.tol": options.tolerance,
        "ipopt.max_iter": options.max_iterations,
        "ipopt.hessian_approximation": "limited-memory"
        if options.hessian == "limited-memory"
        else "exact",
        "ipopt.mu_strategy": "adaptive",
        "ipopt.linear_solver": "mumps",
        # no MC64 permutation in MUMPS's analysis: it took about 0.04 s of each planar solve
        # (once, at the first factorization); the factorizations are no slower without
        "ipopt.mumps_permuting_scaling": 0,
    }


def run_solver(solver: ca.Function, **arguments: Any) -> tuple[dict, dict, float]:
    """``solver(**arguments)`` with Ctrl-C passed on as `KeyboardInterrupt` (the solver
    catches it and returns); returns the result, the solver's stats and the wall time [s]."""
    started = time.perf_counter()
    with watch_sigint() as interrupted:
        result = solver(**arguments)
    if interrupted():
        raise KeyboardInterrupt
    return result, solver.stats(), time.perf_counter() - started


def outcome(
    solver: str, success: bool, return_status: str, failed: list[Check], binding: str | None = None
) -> tuple[str, str]:
    """``(status, message)`` of a solve (see the module)."""
    if success and not failed:
        return "solved", f"{solver}: {return_status}"
    status = "infeasible" if return_status in INFEASIBLE_SOLVER_STATUSES else "failed"
    worst = failed[0] if failed else None
    detail = (
        f"; failed check {worst.name} = {worst.value:.3g} (tolerance {worst.tolerance:g})"
        + (f" ({worst.detail})" if worst.detail else "")
        if worst
        else ""
    )
    tail = f"; binding constraints: {binding}" if binding is not None else ""
    return status, f"{solver}: {return_status}{detail}{tail}"


def cached_problem(
    cache: OrderedDict, key: tuple, build: Callable[[], Any], limit: int
) -> tuple[Any, bool]:
    """``cache[key]``, built by ``build()`` when missing (the ``limit`` most recently used are
    kept); returns it and whether it was there already (a warm build)."""
    if key in cache:
        cache.move_to_end(key)
        return cache[key], True
    problem = cache[key] = build()
    while len(cache) > limit:
        cache.popitem(last=False)
    return problem, False
