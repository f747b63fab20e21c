"""The checks of a planar `bimanual.solution.Solution`, independent of the NLP that produced it.

Independent of its transcription and solver: the dynamics residual integrates the same
dynamics as the NLP (from the same expressions, compiled with its kernels when they are), by
another method; every other check reads the solution's values alone.

- dynamics residual: each shooting interval ``[t_k, t_k + h]`` is re-integrated from its node
  state ``x_k = (p, pd, tau)`` under its constant control ``taudot_k`` by CVODES
  (`bimanual.interval_flow`: ``rtol = 1e-11``, ``atol = 1e-12``); the residual is
  ``max_k |x(t_k + h) - x_(k+1)|`` [m, m/s, N m, mixed in one maximum];
- boundary errors: ``|value - given|`` at the start and the goal for the pose, velocity and
  acceleration, and for ``fint``, ``shear``, ``twist`` where the task gives them [SI];
- grip model (`bimanual.grip_models`): the least of its rows over the nodes [N], with the
  handle's velocity in object axes and, for ``chance``, the loads' rates under each node's
  control (`load_rates`: a central difference along the system's own dynamics);
- margins (lower bounds): friction ``min mu fn - |(ft, fz)|`` [N], normal force
  ``min fn - fn_min`` [N], centre of pressure ``min a fn - |mz|`` [N m], joint limits [rad or m],
  torque limit ``torque_limit - max |tau|`` [N m] when one is set.

Each is compared with its entry of `TOLERANCES` (`bimanual.checks.Check`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from . import grip_models
from .checks import Check
from .contact import PALM_INDEX
from .interval_flow import FlowError, end_states, max_steps, structure_rate
from .options import PLANAR, OcpOptions
from .protocols import stacked

PlanarSolution = Any
"""A planar `bimanual.solution.Solution` (not imported here: that module imports this one)."""

TOLERANCES = {
    "dynamics_residual": 1e-6,  # max state defect after re-integration [m, m/s, N m]
    "boundary_error": 1e-6,  # ends: pose, velocity, acceleration, torques, internal forces
    "friction_margin": -1e-6,  # min over nodes of mu fn - |(ft, fz)| [N]
    "normal_force": -1e-6,  # min of fn - fn_min [N]
    "cop_margin": -1e-7,  # min of a fn - |mz| [N m]
    "joint_limit_margin": -1e-8,  # min distance inside the joint limits [rad or m]
    "torque_limit_margin": -1e-6,  # min of torque_limit - |tau| when one is set [N m]
    "grip_margin": -1e-6,  # min of the grip model's rows [N] (bimanual.grip_models)
}

UPPER_BOUNDS = ("dynamics_residual", "boundary_error")  # the others are margins (lower bounds)


def reintegrate(solution: PlanarSolution, rate: Any = None) -> tuple[float, str]:
    """The dynamics residual (module docstring) and, when it could not be computed, why.

    All intervals are integrated at once by CVODES (`bimanual.interval_flow`) with ``rate``,
    the node dynamics ``xdot(x, u, theta)`` (the NLP library's compiled ``interval_rate``;
    default the system's SX one), at most `bimanual.interval_flow.max_steps` steps: a diverged
    iterate ends it early, and the residual is then infinite. A Ctrl-C is raised.
    """
    n = solution.nodes
    h = solution.t[1] - solution.t[0]
    states = np.hstack([solution.p, solution.pd, stacked(solution.tau)])
    controls = stacked(solution.taudot)[:n]
    if not (np.all(np.isfinite(states)) and np.all(np.isfinite(controls))):
        return math.inf, "the states or controls are not finite"
    system = solution.system
    rate = structure_rate(system) if rate is None else rate
    try:
        end = end_states(rate, states[:-1], controls, h, system.theta)
    except FlowError as error:
        if error.flag == "CV_TOO_MUCH_WORK":
            return math.inf, (
                f"re-integration stopped after {max_steps(n)} steps (the trajectory diverges)"
            )
        if "RHSFUNC" in error.flag:  # CV_RHSFUNC_FAIL, CV_FIRST_RHSFUNC_ERR, CV_REPTD_...
            return math.inf, (
                f"re-integration failed: the dynamics are not finite along the trajectory "
                f"(CVODES returned {error.flag})"
            )
        return math.inf, f"re-integration failed: CVODES returned {error.flag}"
    if not np.all(np.isfinite(end)):
        return math.inf, "re-integration diverged: its states are not finite"
    return float(np.abs(end - states[1:]).max()), ""


def boundary_errors(solution: PlanarSolution) -> dict[str, float]:
    """Error of every given boundary value, by name (``"velocity@start"``, ...): pose, velocity
    and acceleration at both ends, and ``fint``, ``shear``, ``twist`` where given (a free one has
    no entry) [SI units of each]."""
    task, f = solution.task, solution.forces
    internal = {"fint": f.fint, "shear": f.shear, "twist": f.twist}
    errors = {}
    for k, where, index in ((0, "start", 0), (1, "goal", -1)):
        end = task.end_state(k)
        for name, values in (
            ("pose", solution.p),
            ("velocity", solution.pd),
            ("acceleration", solution.pdd),
        ):
            errors[f"{name}@{where}"] = float(np.abs(values[index] - end[name]).max())
        for name, values in internal.items():
            if end[name] is not None:
                errors[f"{name}@{where}"] = float(abs(values[index] - end[name]))
    return errors


def joint_limit_margin(solution: PlanarSolution) -> float:
    """Smallest distance of any joint inside its limits over the nodes [rad or m]."""
    margins = [
        solution.system.arms[side].limit_margin(q).min()
        for side, q in (("left", solution.q_left), ("right", solution.q_right))
    ]
    return float(min(margins))


def planar_grip_margin(solution: PlanarSolution, options: OcpOptions) -> float:
    """The least of the grip model's rows over the nodes of ``solution`` [N] (chance: with the
    load rates of `load_rates`)."""
    f, phi = solution.forces, solution.p[:, 2]
    velocity = grip_models.object_velocity(phi, solution.pd[:, 0], solution.pd[:, 1])
    palms = {
        side: (getattr(f, f"fn_{side}"), getattr(f, f"ft_{side}"), getattr(f, f"fz_{side}"))
        for side in ("left", "right")
    }
    grip = options.grip
    values = grip_models.values_of(options)
    system = solution.system
    rates = load_rates(solution) if grip == "chance" else None
    return grip_models.grip_margin(
        grip, values, palms, system.mu, system.handle.mass, velocity, rates
    )


LOAD_RATE_STEP_S = 1e-6
"""[s] the half-step of `load_rates`' central difference along the state's derivative."""


def load_rates(solution: PlanarSolution) -> dict[str, np.ndarray]:
    """``dL_i/dt`` [N/s] of each palm's load at the nodes, under each node's own control (the
    right-hand rate, as the NLP's chance rows): ``(L(x + d xdot) - L(x - d xdot)) / 2 d`` with
    ``xdot = [pd, pdd(x), taudot_k]`` from the system's dynamics and ``d`` =
    `LOAD_RATE_STEP_S`; zero at the first and last node, where the NLP leaves the rate out."""
    n = solution.nodes
    states = np.hstack([solution.p, solution.pd, stacked(solution.tau)])[1:n]
    controls = stacked(solution.taudot)[1:n]
    motion = solution.system.functions.motion.map(n - 1)

    def outputs(x):
        pdd, palm = (np.array(v).T for v in motion(x[:, :3].T, x[:, 3:6].T, x[:, 6:].T)[:2])
        return pdd, palm

    pdd, _ = outputs(states)
    xdot = np.hstack([states[:, 3:6], pdd, controls])
    palms = [outputs(states + sign * LOAD_RATE_STEP_S * xdot)[1] for sign in (1, -1)]
    rates = {}
    for side in ("left", "right"):
        ft, fz = PALM_INDEX[f"ft_{side}"], PALM_INDEX[f"fz_{side}"]
        ahead, behind = (grip_models.load(palm[:, ft], palm[:, fz]) for palm in palms)
        rates[side] = np.r_[0.0, (ahead - behind) / (2 * LOAD_RATE_STEP_S), 0.0]
    return rates


def check_values(
    solution: PlanarSolution, options: OcpOptions | None = None, rate: Any = None
) -> dict[str, Check]:
    """Every check of `TOLERANCES` that applies under ``options`` (default the planar model's),
    by name, in the order of `TOLERANCES`; ``rate``: the dynamics the residual integrates
    (`reintegrate`)."""
    options = PLANAR.resolve(options)
    f = solution.forces
    residual, detail = reintegrate(solution, rate)
    errors = boundary_errors(solution)
    values = {
        "dynamics_residual": residual,
        "boundary_error": max(errors.values()),
        "friction_margin": f.min_friction_margin,
        "normal_force": f.min_normal_force - options.fn_min,
        "cop_margin": f.min_cop_margin if options.cop_limit else math.inf,
        "joint_limit_margin": joint_limit_margin(solution),
    }
    tolerances = dict(TOLERANCES)
    if options.grip != "coulomb":
        values["grip_margin"] = planar_grip_margin(solution, options)
    if options.torque_limit is not None:
        values["torque_limit_margin"] = options.torque_limit - float(
            np.abs(stacked(solution.tau)).max()
        )
    checks = {
        name: Check.of(
            name,
            value,
            tolerances[name],
            name not in UPPER_BOUNDS,
            detail if name == "dynamics_residual" else "",
        )
        for name, value in values.items()
    }
    worst = max(errors.items(), key=lambda item: item[1])
    checks["boundary_error"].detail = f"largest at {worst[0]}"
    return checks
