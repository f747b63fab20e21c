"""The planar dynamics of all shooting intervals integrated at once by CVODES, for the checks.

`rate_function` is one node's dynamics, the SX function ``interval_rate``:

    xdot(x, u; theta) = (pd, pdd(p, pd, tau; theta), taudot),    x = (p, pd, tau), u = taudot,

with ``pdd`` the system's forward dynamics (``motion`` of `bimanual.system_functions`) and
``theta`` the system's numbers (`bimanual.system.BimanualSystem.theta`). The NLP's library
compiles it beside its kernels (`bimanual.planar_nlp.IntervalModel.units`), so that the check of
a compiled solve integrates compiled code.

`interval_flow` is a CasADi integrator (SUNDIALS' CVODES: variable-order Adams with functional
iteration, `TOLERANCES`) of the ``12 N`` states of the ``N`` intervals at once, each from its
node state under its own constant control, over the interval's length ``h`` [s]:

    dx_k/ds = h xdot(x_k, u_k; theta),    s in [0, 1],

so that one integrator serves every duration. Inputs: ``x0``, the node states node after node
(``12 N``); ``p = (u, h, theta)``, the controls node after node. Output ``xf``: the states at
the ends of the intervals (`end_states`).

It is independent of the NLP's RK4 steps: adaptive, with its own error control, so that its
difference at the next node is the transcription's defect. It integrates the same dynamics as
the NLP (from the same expressions; compiled from them when the NLP is): what it checks is the
discretisation, not the formula. On the default solve (1-3, N = 100) it takes 3.7 ms on the
compiled rate and 33 ms on the SX one, against 16 ms for SciPy's DOP853, which the checks used
before and whose import (``scipy.integrate``, about 0.37 s) was a quarter of ``bimanual
solve``'s time; the two residuals differ by 7e-13 there (2.4e-12 at N = 50), both integrators'
own errors, against the check's tolerance of 1e-6 (``tests/test_interval_flow.py``).

A diverging trajectory ends the integration after `max_steps` steps: a budget of
`MAX_NODE_STEPS` node-steps, about a second of the SX rate whatever ``N``, and the same on every
machine (a bound in seconds would make the check's verdict depend on the machine's speed).

Each thread has integrators of its own: CasADi evaluates one without Python's lock, and two
threads evaluating the same integrator at once corrupt each other's memory.
"""

from __future__ import annotations

import re
import threading
from collections import OrderedDict

import casadi as ca
import numpy as np

from .interrupts import watch_sigint

NX, NU = 12, 6  # x = (p, pd, tau) and u = taudot of one node

TOLERANCES = {"reltol": 1e-11, "abstol": 1e-12}
"""CVODES' relative and absolute tolerances (on the states: m, m/s, N m)."""

MAX_NODE_STEPS = 40_000
"""Steps times intervals CVODES may take (`max_steps`): a converged solution takes 15 to 30
steps."""

MIN_STEPS = 100  # the least budget of steps, at any N

_CACHE_SIZE = 16  # integrators kept by each thread
_threads = threading.local()  # each thread's integrators (`interval_flow`)

_rates: dict[str, ca.Function] = {}  # the SX rate of each structure (`structure_rate`)
_rates_lock = threading.Lock()


class FlowError(RuntimeError):
    """CVODES did not reach the intervals' ends: ``flag`` is its return flag (for instance
    ``CV_TOO_MUCH_WORK`` when `max_steps` did not do, ``CV_RHSFUNC_FAIL`` or
    ``CV_FIRST_RHSFUNC_ERR`` when the dynamics were not finite)."""

    def __init__(self, flag: str) -> None:
        super().__init__(f"CVODES returned {flag}")
        self.flag = flag


def rate_function(system) -> ca.Function:
    """One node's dynamics ``xdot(x, u, theta)`` of ``system``'s structure (module text)."""
    x, u = ca.SX.sym("x", NX), ca.SX.sym("u", NU)
    theta = ca.SX.sym("theta", system.theta.size)
    pdd = system.parametric.motion(x[:3], x[3:6], x[6:], theta)[0]
    return ca.Function(
        "interval_rate", [x, u, theta], [ca.vertcat(x[3:6], pdd, u)], ["x", "u", "theta"], ["xdot"]
    )


def max_steps(nodes: int) -> int:
    """CVODES' budget of steps for ``nodes`` intervals: `MAX_NODE_STEPS` / ``nodes``, at least
    `MIN_STEPS`."""
    return max(MIN_STEPS, MAX_NODE_STEPS // nodes)


def structure_rate(system) -> ca.Function:
    """`rate_function` of ``system``, built once per `structure_key` (SX, not compiled)."""
    key = system.structure_key
    with _rates_lock:
        if key not in _rates:
            _rates[key] = rate_function(system)
        return _rates[key]


def interval_flow(rate: ca.Function, nodes: int) -> ca.Function:
    """CVODES over the ``nodes`` intervals of ``rate`` (module text): this thread's, built once
    (about 25 ms) per rate and number of intervals and kept (the last `_CACHE_SIZE`)."""
    flows = getattr(_threads, "flows", None)
    if flows is None:
        flows = _threads.flows = OrderedDict()
    key = (rate, nodes)  # the key keeps the rate alive, so that its identity stays its own
    if key in flows:
        flows.move_to_end(key)
    else:
        flows[key] = _build(rate, nodes)
        if len(flows) > _CACHE_SIZE:
            flows.popitem(last=False)
    return flows[key]


def _build(rate: ca.Function, nodes: int) -> ca.Function:
    """The integrator of `interval_flow`.

    ``rate`` may be compiled code without derivatives: CVODES' functional iteration uses none,
    but CasADi builds the Jacobian's function of any integrator, so ``rate`` is called through a
    wrapper whose derivatives would be finite differences (never evaluated)."""
    x, u = ca.MX.sym("x", NX), ca.MX.sym("u", NU)
    theta = ca.MX.sym("theta", rate.size1_in(2))
    no_derivatives = {"enable_forward": False, "enable_reverse": False, "enable_jacobian": False}
    wrapped = ca.Function(
        "interval_rate_call",
        [x, u, theta],
        [rate(x, u, theta)],
        {**no_derivatives, "enable_fd": True},
    )
    states, controls = ca.MX.sym("x", NX, nodes), ca.MX.sym("u", NU, nodes)
    h = ca.MX.sym("h")
    rates = wrapped.map(nodes)(states, controls, ca.repmat(theta, 1, nodes))
    problem = {
        "x": ca.vec(states),
        "p": ca.vertcat(ca.vec(controls), h, theta),
        "ode": h * ca.vec(rates),
    }
    options = {
        **TOLERANCES,
        "linear_multistep_method": "adams",  # not stiff: Adams, without Newton iterations
        "nonlinear_solver_iteration": "functional",
        "max_num_steps": max_steps(nodes),
        "disable_internal_warnings": True,  # its failure is raised (`FlowError`)
        "show_eval_warnings": False,  # a NaN of the rate: a `FlowError`, not a screen of warnings
    }
    return ca.integrator("interval_flow", "cvodes", problem, 0.0, 1.0, options)


def end_states(
    rate: ca.Function, states: np.ndarray, controls: np.ndarray, h: float, theta: np.ndarray
) -> np.ndarray:
    """The state at the end of each interval, ``(N, 12)``, integrated from ``states`` (its
    nodes ``0 .. N-1``, ``(N, 12)``) under ``controls`` ``(N, 6)`` for ``h`` [s].

    Raises:
        FlowError: CVODES stopped before the end (its flag says why).
    """
    nodes = len(states)
    flow = interval_flow(rate, nodes)
    parameters = np.concatenate([np.ravel(controls), [h], np.ravel(theta)])
    # a Ctrl-C while CVODES runs is caught inside CasADi as a failed evaluation: it is
    # recorded here and raised again, not taken for the trajectory's failure
    with watch_sigint() as interrupted:
        try:
            end = flow(x0=np.ravel(states), p=parameters)["xf"]
        except RuntimeError as error:  # CasADi's message holds CVODES' flag
            if interrupted() or "KeyboardInterrupt" in str(error):
                raise KeyboardInterrupt from None
            flag = re.search(r'CVode returned "(\w+)"', str(error))
            raise FlowError(flag.group(1) if flag else str(error).splitlines()[-1]) from None
    if interrupted():
        raise KeyboardInterrupt
    return np.array(end).reshape(nodes, NX)
