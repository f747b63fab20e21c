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
difference at the next node is the transcription's defect. On the default solve (1-3,
N = 100) it takes 3.7 ms on the compiled rate and 33 ms on the SX one, against 16 ms for
SciPy's DOP853, which the checks used before and whose import (``scipy.integrate``, about
0.37 s) was a quarter of ``bimanual solve``'s time; the two integrators' residuals agree to
1e-12 (``tests/test_interval_flow.py``). A diverging trajectory ends the integration after
`MAX_STEPS` steps (about 0.4 s at ``N = 20``).
"""

from __future__ import annotations

import functools
import re
import threading

import casadi as ca
import numpy as np

NX, NU = 12, 6  # x = (p, pd, tau) and u = taudot of one node

TOLERANCES = {"reltol": 1e-11, "abstol": 1e-12}
"""CVODES' relative and absolute tolerances (on the states: m, m/s, N m)."""

MAX_STEPS = 1000
"""Steps CVODES may take over the intervals: a converged solution takes 15 to 30."""

_rates: dict[str, ca.Function] = {}  # the SX rate of each structure (`structure_rate`)
_rates_lock = threading.Lock()


class FlowError(RuntimeError):
    """CVODES did not reach the intervals' ends: ``flag`` is its return flag (for instance
    ``CV_TOO_MUCH_WORK`` when `MAX_STEPS` did not do)."""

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


def structure_rate(system) -> ca.Function:
    """`rate_function` of ``system``, built once per `structure_key` (SX, not compiled)."""
    key = system.structure_key
    with _rates_lock:
        if key not in _rates:
            _rates[key] = rate_function(system)
        return _rates[key]


@functools.lru_cache(maxsize=16)
def interval_flow(rate: ca.Function, nodes: int) -> ca.Function:
    """CVODES over the ``nodes`` intervals of ``rate`` (module text), built once (about 25 ms)
    per rate and number of intervals.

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
        "max_num_steps": MAX_STEPS,
        "disable_internal_warnings": True,  # its failure is raised (`FlowError`)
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
    try:
        end = flow(x0=np.ravel(states), p=parameters)["xf"]
    except RuntimeError as error:  # CasADi's message holds CVODES' flag
        flag = re.search(r'CVode returned "(\w+)"', str(error))
        raise FlowError(flag.group(1) if flag else str(error).splitlines()[-1]) from None
    return np.array(end).reshape(nodes, NX)
