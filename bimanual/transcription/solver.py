"""What every optimal control of the toolkit shares with its NLP solver, written once: IPOPT's
settings from the options, the call with the Ctrl-C guard, the problem cache, and the outcome of
a solve.

**Threads.** A CasADi ``nlpsol`` instance is not re-entrant (CasADi 3.8.2): two threads that
call one at once (the solver of one cached problem, `cached_problem`) crash IPOPT, or come back
failed with NaN iterates, and its ``stats()`` are those of its first memory, whichever thread's
call used it. Every call of an NLP solver of the toolkit therefore holds `SOLVER_LOCK`
(`run_solver`, `locked_call`) together with the reading of its stats, and the problem cache
takes its own lock for its lookups and inserts: the solves of concurrent threads run one at a
time, the rest of their work (building, checks) side by side. For parallel solves use processes
(systems and results pickle).

The outcome of a solve (`outcome`): ``"solved"`` only when the solver converged *and* every
check of the solution holds; ``"infeasible"`` when the solver says the constraints cannot hold
(`bimanual.choices.INFEASIBLE_SOLVER_STATUSES`); else ``"failed"``. The message names the
solver's status, the first failed check and, when given, the binding constraint families.
"""

from __future__ import annotations

import threading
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


# IPOPT's settings of a solve started from a previous solve's primal and dual values (a warm
# start, `MultipleShooting.run` with ``multipliers``): the iterate is taken as given, neither
# pushed from its bounds nor started at a large barrier parameter
IPOPT_WARM_START = {
    "ipopt.warm_start_init_point": "yes",
    "ipopt.mu_init": 1e-5,
    "ipopt.warm_start_bound_push": 1e-9,
    "ipopt.warm_start_bound_frac": 1e-9,
    "ipopt.warm_start_slack_bound_push": 1e-9,
    "ipopt.warm_start_slack_bound_frac": 1e-9,
    "ipopt.warm_start_mult_bound_push": 1e-9,
}


SOLVER_LOCK = threading.RLock()
"""Held around every call of an NLP solver (a CasADi ``nlpsol``: IPOPT, fatrop) of the toolkit
and the reading of its stats: one solve at a time in a process (see the module). Re-entrant, so
that a holder (`MultipleShooting.run`) may call `run_solver`."""


def locked_call(solver: ca.Function, **arguments: Any) -> tuple[dict, dict]:
    """``solver(**arguments)`` and its stats, holding `SOLVER_LOCK`."""
    with SOLVER_LOCK:
        result = solver(**arguments)
        return result, solver.stats()


def run_solver(solver: ca.Function, **arguments: Any) -> tuple[dict, dict, float]:
    """``solver(**arguments)`` with Ctrl-C passed on as `KeyboardInterrupt` (the solver
    catches it and returns), holding `SOLVER_LOCK`; returns the result, the solver's stats and
    the wall time [s] of the solve (not of the wait for the lock)."""
    with SOLVER_LOCK:
        started = time.perf_counter()
        with watch_sigint() as interrupted:
            result, stats = locked_call(solver, **arguments)
        solve_time = time.perf_counter() - started
    if interrupted():
        raise KeyboardInterrupt
    return result, stats, solve_time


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


_CACHE_LOCK = threading.Lock()  # every lookup and insert of a problem cache
_BUILDING: dict[tuple[int, tuple], threading.Lock] = {}  # (cache, key) -> held while it builds


def _cached(cache: OrderedDict, key: tuple, usable: Callable[[Any], bool]) -> Any:
    """``cache[key]`` (now the most recently used) if there and ``usable``, else None (an
    unusable entry is dropped). The caller holds `_CACHE_LOCK`."""
    if key in cache:
        if usable(cache[key]):
            cache.move_to_end(key)
            return cache[key]
        del cache[key]
    return None


def cached_problem(
    cache: OrderedDict,
    key: tuple,
    build: Callable[[], Any],
    limit: int,
    usable: Callable[[Any], bool] = lambda problem: True,
) -> tuple[Any, bool]:
    """``cache[key]``, built by ``build()`` when missing or not ``usable`` (the ``limit`` most
    recently used are kept); returns it and whether it was there already (a warm build).

    Safe from threads: lookups and inserts hold a lock; a problem that another thread is
    building is waited for (and then warm), never built twice, while threads that find theirs
    go on.
    """
    with _CACHE_LOCK:
        problem = _cached(cache, key, usable)
        if problem is not None:
            return problem, True
        building = _BUILDING.setdefault((id(cache), key), threading.Lock())
    with building:
        with _CACHE_LOCK:
            problem = _cached(cache, key, usable)  # built by the thread waited for
        if problem is not None:
            return problem, True
        try:
            problem = build()
            with _CACHE_LOCK:
                cache[key] = problem
                while len(cache) > limit:
                    cache.popitem(last=False)
        finally:
            with _CACHE_LOCK:
                _BUILDING.pop((id(cache), key), None)
    return problem, False
