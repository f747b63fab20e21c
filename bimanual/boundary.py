"""The boundary state of a planar problem and the initial guess of its solve.

`EndCondition` is one end of the NLP (the state ``[p, pd, tau]``, the acceleration, the
internal forces given or free), `end_states` makes both from a `Task` (with the static or the
inverse-dynamics grip when all internal forces are given, checked against the friction cones
and the palm), `check_unique` refuses free conditions the cost cannot choose, and
`initial_guess` is the minimum-jerk path with its grip torques.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import grip_models
from .errors import InfeasibleProblemError, InputError, UnreachablePoseError
from .protocols import stacked
from .solution import Solution
from .system import BimanualSystem
from .task import Task


@dataclass(frozen=True)
class EndCondition:
    """The boundary state of one end of the NLP.

    Attributes:
        state: ``[p, pd, tau]``; ``p`` and ``pd`` are fixed, ``tau`` too when every internal
            condition is given (the inverse-dynamics grip), else it is the initial guess.
        acceleration: ``pdd`` at the end.
        internal: ``(fint, shear, twist)``, ``None`` where free.
    """

    state: np.ndarray
    acceleration: np.ndarray = field(default_factory=lambda: np.zeros(3))
    internal: tuple = (0.0, 0.0, 0.0)

    @classmethod
    def fixed(cls, state: np.ndarray) -> EndCondition:
        """An end whose whole state ``[p, pd, tau]`` is fixed."""
        return cls(np.asarray(state, dtype=float))

    @property
    def torques_fixed(self) -> bool:
        return all(v is not None for v in self.internal)

    def constraint_bounds(self, path_lower: np.ndarray, path_upper: np.ndarray):
        """Bounds of the end constraints ``[pdd, fint, shear, twist, path]``: inactive (infinite)
        when the torques are fixed by bounds."""
        size = 6 + path_lower.size
        if self.torques_fixed:
            return np.full(size, -np.inf), np.full(size, np.inf)
        given = [np.inf if v is None else v for v in self.internal]
        lower = np.r_[self.acceleration, [-v if v == np.inf else v for v in given], path_lower]
        upper = np.r_[self.acceleration, given, path_upper]
        return lower, upper

    def equality_flags(self, path_lower: np.ndarray, path_upper: np.ndarray) -> list[bool]:
        lower, upper = self.constraint_bounds(path_lower, path_upper)
        return [bool(a == b) for a, b in zip(lower, upper)]

    def pattern(self) -> tuple[bool, ...]:
        """Which internal conditions are free (what fatrop's equality flags depend on)."""
        return tuple(v is None for v in self.internal)


def _end_condition(end: EndCondition | np.ndarray) -> EndCondition:
    return end if isinstance(end, EndCondition) else EndCondition.fixed(end)


def _guess_internal(system: BimanualSystem, task: Task) -> dict[str, tuple[float, float]]:
    """End values of the internal conditions for the initial guess: the given ones; a free end
    takes the other end's value, or (both free) the default squeeze and zero shear and twist."""
    from .task import target_set

    defaults = {
        "fint": max(target_set()["interaction_force_N"], 1.5 * system.minimum_interaction_force()),
        "shear": 0.0,
        "twist": 0.0,
    }
    out = {}
    for key in ("fint", "shear", "twist"):
        a, b = getattr(task, key)
        a = b if a is None else a
        b = a if b is None else b
        out[key] = (defaults[key], defaults[key]) if a is None else (a, b)
    return out


def end_states(system: BimanualSystem, task: Task) -> tuple[EndCondition, EndCondition]:
    """The boundary state of both ends, as `EndCondition` objects.

    An end whose squeeze, shear and twist are all given has its torques from the inverse
    dynamics at ``(p, pd, pdd)`` (at rest, the static grip). Raises `InfeasibleProblemError`
    when such an end grip is outside a friction cone or puts the centre of pressure off the
    palm.
    """
    guess_internal = _guess_internal(system, task)
    ends = []
    for k, where in enumerate(("start", "goal")):
        end = task.end_state(k)
        internal = (end["fint"], end["shear"], end["twist"])
        values = [guess_internal[key][k] for key in ("fint", "shear", "twist")]
        pose, velocity = end["pose"], end["velocity"]
        tau = system.grip(pose, velocity, end["acceleration"], *values)
        if all(v is not None for v in internal):
            _check_end_grip(system, task, where, pose, velocity, tau, values)
        ends.append(EndCondition(np.r_[pose, velocity, tau], end["acceleration"], internal))
    return ends[0], ends[1]


END_GRIP_TOLERANCE_N = 1e-9
"""[N] an end grip this far outside a cone is on it (the least squeeze a grip model admits at
rest lies exactly on the cone: rounding must not make it infeasible)."""


def _check_end_grip(system, task, where, pose, velocity, tau, values) -> None:
    fint, shear, twist = values
    forces = system.contact_forces(pose, velocity, tau)
    if forces.min_friction_margin < -END_GRIP_TOLERANCE_N:
        if task.at_rest:
            needed = system.minimum_interaction_force(shear, twist)
            raise InfeasibleProblemError(
                f"friction constraint: with mu = {system.mu:g} the palms cannot hold the "
                f"{system.weight:.2f} N weight at the {where} with fint = {fint:g} N; "
                f"it needs fint >= {needed:.2f} N (or a larger mu)"
            )
        raise InfeasibleProblemError(
            f"friction constraint: with mu = {system.mu:g} the grip at the {where} (fint = "
            f"{fint:g} N, shear {shear:g} N, twist {twist:g} N m, with the given velocity and "
            f"acceleration) is outside a friction cone by {-forces.min_friction_margin:.3g} N"
        )
    if forces.min_cop_margin < 0:
        raise InfeasibleProblemError(
            f"centre-of-pressure constraint: at the {where} the twist {twist:g} N m "
            f"and shear {shear:g} N put the centre of pressure off the palm "
            f"(half-width {system.handle.palm_half_width:g} m) with fint = {fint:g} N"
        )


def _end_margins(system: BimanualSystem, end: dict, fint: float, grip: str, values, options):
    """``(the grip model's least row, the cones' and palms' least margin)`` at ``end`` (a
    `Task.end_state`) held with squeeze ``fint`` and the end's own shear, twist, velocity and
    acceleration [N; N or N m]."""
    pose, velocity = end["pose"], end["velocity"]
    tau = system.grip(pose, velocity, end["acceleration"], fint, end["shear"], end["twist"])
    f = system.contact_forces(pose, velocity, tau)
    along = grip_models.object_velocity(pose[2], velocity[0], velocity[1])
    palms = {
        side: (getattr(f, f"fn_{side}"), getattr(f, f"ft_{side}"), getattr(f, f"fz_{side}"))
        for side in ("left", "right")
    }
    rows = grip_models.grip_margin(grip, values, palms, system.mu, system.handle.mass, along)
    limits = [f.min_friction_margin, f.min_normal_force - options.fn_min]
    if options.cop_limit:
        limits.append(f.min_cop_margin)
    return rows, min(limits)


def least_end_squeeze(system: BimanualSystem, end: dict, options) -> float:
    """The least ``fint`` [N] at which ``end`` (its shear, twist, velocity and acceleration
    given) keeps the grip model's rows, the cones, the palms and ``fn_min``: every margin rises
    with the squeeze, so it is the root of the least of them (Brent's method). At rest with no
    shear or twist it is `grip_models.rest_interaction_force`'s closed form.

    Raises `InfeasibleProblemError` when no squeeze up to `MAX_END_SQUEEZE_N` holds the end.
    """
    from scipy.optimize import brentq

    values = grip_models.values_of(options)

    def least_margin(fint: float) -> float:
        return min(_end_margins(system, end, fint, options.grip, values, options))

    if least_margin(MAX_END_SQUEEZE_N) < 0:
        raise InfeasibleProblemError(
            f"grip model {grip_models.describe(options.grip, values)}: no squeeze up to "
            f"{MAX_END_SQUEEZE_N:g} N holds the end at {list(end['pose'])} with its shear, "
            "twist, velocity and acceleration"
        )
    if least_margin(0.0) >= 0:
        return 0.0
    return float(brentq(least_margin, 0.0, MAX_END_SQUEEZE_N, xtol=1e-12))


MAX_END_SQUEEZE_N = 5000.0
"""[N] the largest end squeeze `least_end_squeeze` looks for (`bimanual.ocp.MAX_FINT_N`)."""


def with_grip_ends(system: BimanualSystem, task: Task, options) -> Task:
    """``task`` with the grip model's ends: default end squeezes become the least the model
    admits there (`least_end_squeeze`: the end's own shear, twist, velocity and acceleration;
    an end with a free shear or twist, whose end constraints keep the rows, the least at rest,
    `grip_models.rest_interaction_force`); an end whose squeeze, shear and twist are given
    must keep the model's rows (else `InfeasibleProblemError` naming the least it needs)."""
    grip = options.grip
    if grip == "coulomb":
        return task
    values = grip_models.values_of(options)
    rest = grip_models.rest_interaction_force(grip, values, system.mu, system.fz, options.fn_min)
    ends = [task.end_state(k) for k in (0, 1)]
    if task.fint_is_default:
        least = [
            rest
            if end["shear"] is None or end["twist"] is None
            else least_end_squeeze(system, end, options)
            for end in ends
        ]
        task = task.with_default_fint(*least)
        ends = [task.end_state(k) for k in (0, 1)]
    for end, where in zip(ends, ("start", "goal")):
        if any(end[key] is None for key in ("fint", "shear", "twist")):
            continue  # the end constraints keep the rows
        margin, _ = _end_margins(system, end, end["fint"], grip, values, options)
        if margin < -1e-9:
            needed = least_end_squeeze(system, end, options)
            raise InfeasibleProblemError(
                f"grip model {grip_models.describe(grip, values)}: the grip at the {where} "
                f"(fint = {end['fint']:g} N) is outside the model's limit by {-margin:.3g} N; "
                f"it needs fint >= {needed:.4g} N there (leave --fint out to get it)"
            )
    return task


def check_unique(system: BimanualSystem, task: Task) -> None:
    """Refuse free internal conditions that leave the optimum non-unique.

    A condition free at both ends is chosen by the cost only if the torques it needs change
    along the path; when a unit of it needs the same torques at the start and at the goal pose
    (Cartesian gantries that do not turn, for example), a constant amount of it changes neither
    the motion nor the cost. The twist free at both ends is refused by `Task` itself.
    """
    for key in ("fint", "shear"):
        if getattr(task, key) != (None, None):
            continue
        directions = []
        for pose in (task.start, task.goal):
            unit = {"fint": 0.0, "shear": 0.0, "twist": 0.0}
            zero = system.static_grip(pose, **unit)
            unit[key] = 1.0
            directions.append(system.static_grip(pose, **unit) - zero)
        scale = max(np.abs(directions[0]).max(), 1e-12)
        if np.abs(directions[0] - directions[1]).max() < 1e-9 * scale:
            raise InputError(
                f"{key} is free at both ends, but for this system and task a constant {key} "
                "needs the same torques at the start and at the goal, so neither the motion nor "
                f"the cost can choose it (the optimum is not unique); give {key} at one end"
            )


def initial_guess(system: BimanualSystem, task: Task, nodes: int) -> np.ndarray:
    """Minimum-jerk path (the quintic through both end states) with the inverse-dynamics torques
    of the end forces interpolated along it, by node (18 x N+1)."""
    times = np.linspace(0.0, task.duration, nodes + 1)
    p, pd, pdd = task.minimum_jerk(times)
    s = times / task.duration
    internal = _guess_internal(system, task)
    along = [(1 - s) * a + s * b for a, b in (internal[key] for key in internal)]
    if task.at_rest:  # the static grip along the path, as in the loop below
        taus = system.grips(p, np.zeros_like(p), np.zeros_like(p), *along)
    else:
        taus = system.grips(p, pd, pdd, *along)
    if taus is not None:  # every node reachable: all at once
        rates = np.gradient(taus, times, axis=0)
        return np.vstack([p.T, pd.T, taus.T, rates.T])
    taus = []  # a node is out of reach: the node by node loop names it
    for k in range(nodes + 1):
        fint, shear, twist = (
            (1 - s[k]) * a + s[k] * b for a, b in (internal[key] for key in internal)
        )
        try:
            if task.at_rest:
                taus.append(system.static_grip(p[k], fint, shear, twist))
            else:
                taus.append(system.grip(p[k], pd[k], pdd[k], fint, shear, twist))
        except UnreachablePoseError as error:
            raise UnreachablePoseError(
                f"the straight path from start to goal leaves the workspace at t = {times[k]:.2f} s "
                f"(initial guess): {error}",
                error.arm,
                error.distance_m,
            ) from None
    taus = np.array(taus)
    rates = np.gradient(taus, times, axis=0)
    return np.vstack([p.T, pd.T, taus.T, rates.T])


def _resampled_guess(previous: Solution, nodes: int) -> np.ndarray:
    """States and controls of a previous solution at ``nodes`` intervals (normalised time)."""
    s_old = previous.t / previous.t[-1]
    s_new = np.linspace(0.0, 1.0, nodes + 1)
    states = np.hstack([previous.p, previous.pd, stacked(previous.tau)])
    resample = lambda values: np.column_stack(  # noqa: E731
        [np.interp(s_new, s_old, values[:, j]) for j in range(values.shape[1])]
    )
    scale = previous.t[-1]
    return np.vstack([resample(states).T, resample(stacked(previous.taudot) * scale).T])
