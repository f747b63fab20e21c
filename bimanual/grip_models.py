"""Grip models: what the palms must keep beyond holding the handle, written once for both models.

Every model keeps the paper's Coulomb cones, ``sqrt(ft_i^2 + fz_i^2) <= mu fn_i`` at each palm
``i``, and adds its own rows ``g >= 0`` on the palm components of a node (`grip_rows`). With
``L_i = sqrt(ft_i^2 + fz_i^2)`` the *load* palm ``i`` carries [N] and ``fn_i`` its grip [N]:

=========  ===================================================================  ==============
model      rows (each ``>= 0``)                                                 source
=========  ===================================================================  ==============
coulomb    none (the cones alone: the paper's model)                            paper eq. 13
margin     ``mu fn_i - (1 + SM) L_i``                                            Johansson &
                                                                                Westling 1984
stop       ``mu fn_i' - |(ft_i', fz_i')|``, the palm forces with the stopping   this toolkit
           force ``-m v / Delta`` shared with zero internal components
chance     ``mu fn_i - L_i - z sqrt(k^2 mu^2 fn_i^2 + k^2 L_i^2 + (tau_p dL_i/dt)^2)``  Harris &
           with ``z = Phi^-1(1 - P)``                                            Wolpert 1998
coupled    ``fint - G0 - k (L_left + L_right)``                                   Flanagan &
                                                                                Wing 1995
=========  ===================================================================  ==============

**stop.** Within the reaction time ``Delta`` the motor command cannot change: the squeeze
``fint`` and the shear stay, and a force ``F = -m v / Delta`` (``v`` the handle's velocity,
object axes) that would stop it within ``Delta`` must be carried on top of the palms' forces
now. With zero internal components each palm takes half of it (as the accelerating wrenches,
`bimanual.grips.accelerating_wrenches`, for a force through the centre):
``fn_i' = fn_i + s_i F_x / 2``, ``ft_i' = ft_i + F_y / 2``, ``fz_i' = fz_i + F_z / 2`` with
``s_i = PALM_SIGN[i]``. The row is the Coulomb cone of these forces. At rest it is the cone.

**chance.** The grip and the load a palm feels are noisy: ``G = fn (1 + k e_1)``,
``L = L_i (1 + k e_2) + tau_p (dL_i/dt) e_3`` with independent standard Gaussians ``e_j``
(signal-dependent noise of coefficient of variation ``k``, a timing error of SD ``tau_p``
that shifts the load profile). The slip margin ``M = mu G - L`` is Gaussian of mean
``mu fn - L_i`` and variance ``k^2 mu^2 fn^2 + k^2 L_i^2 + tau_p^2 (dL_i/dt)^2``;
``P(M < 0) <= P`` is ``mean >= z SD``. The first term asks a grip proportional to the load
(a margin ``1 + SM`` of about ``1 / (1 - z k)``), the timing term a grip that rises where
the load changes fast. At the end nodes, where the control is no variable of the node, the
timing term is left out.

**coupled.** Grip-load coupling: ``fint >= G0 + k L`` with ``L = L_left + L_right`` the load
the palms carry (at rest the weight ``m g``).

The functions use only arithmetic operators, so they take floats, NumPy arrays and CasADi
symbols alike; this module imports nothing heavy (the command line checks the parameters).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from statistics import NormalDist
from typing import Any

from .errors import InputError, OptionError

SMOOTHING_N2 = 1e-12
"""[N^2] under the square roots of the rows (as `bimanual.contact.FRICTION_SMOOTHING_N2`)."""


@dataclass(frozen=True)
class GripParameter:
    """One parameter of a grip model: its option name, default, range, unit and meaning."""

    name: str
    default: float
    low: float
    high: float
    unit: str
    meaning: str
    low_open: bool = False
    high_open: bool = False

    def check(self, value: Any) -> float:
        """``value`` as a float, or an `InputError` naming the option and its range."""
        real = isinstance(value, (int, float)) and not isinstance(value, bool)
        real = real or type(value).__name__ in ("float64", "float32", "int64", "int32")
        if real:
            number = float(value)
            inside = (number > self.low if self.low_open else number >= self.low) and (
                number < self.high if self.high_open else number <= self.high
            )
            if math.isfinite(number) and inside:
                return number
        raise InputError(f"{self.name} must be a number in {self.interval()}, got {value!r}")

    def interval(self) -> str:
        """The range as text, e.g. ``(0, 2] s``."""
        unit = f" {self.unit}" if self.unit else ""
        left, right = "(" if self.low_open else "[", ")" if self.high_open else "]"
        return f"{left}{self.low:g}, {self.high:g}{right}{unit}"


PARAMETERS: dict[str, tuple[GripParameter, ...]] = {
    "coulomb": (),
    "margin": (
        GripParameter(
            "safety_margin",
            0.3,
            0.0,
            2.0,
            "",
            "margin SM over slip (0.1-0.4 in the grip literature)",
        ),
    ),
    "stop": (
        GripParameter(
            "reaction_time",
            0.12,
            0.0,
            2.0,
            "s",
            "time Delta within which the grip must be able to stop the handle",
            low_open=True,
        ),
    ),
    "chance": (
        GripParameter(
            "slip_probability",
            0.01,
            0.0,
            0.5,
            "",
            "admitted probability P of slip per palm and instant",
            low_open=True,
            high_open=True,
        ),
        GripParameter(
            "noise_cv",
            0.1,
            0.0,
            1.0,
            "",
            "coefficient of variation k of the signal-dependent force noise",
            high_open=True,
        ),
        GripParameter("timing_error", 0.02, 0.0, 0.5, "s", "SD tau_p of the grip's timing error"),
    ),
    "coupled": (
        GripParameter("grip_offset", 2.0, 0.0, 200.0, "N", "grip G0 at zero load"),
        GripParameter("grip_gain", 1.2, 0.0, 20.0, "", "gain k of the grip on the load"),
    ),
}
"""The parameters of each grip model, with defaults (planar and 3-D alike)."""

PARAMETER_NAMES: tuple[str, ...] = tuple(p.name for ps in PARAMETERS.values() for p in ps)
"""Every grip parameter's option name (fields of `bimanual.options.OcpOptions`)."""


def parameter(name: str) -> GripParameter:
    """The `GripParameter` of option ``name``."""
    return next(p for ps in PARAMETERS.values() for p in ps if p.name == name)


def resolved(grip: str, given: Mapping[str, Any], model: str) -> dict[str, float]:
    """The parameters of ``grip``: the ``given`` ones checked, the rest at their defaults.

    A parameter of another grip model is an `OptionError` naming it (never ignored); so is a
    chance constraint that no grip can satisfy (``z k >= 1``).
    """
    own = {p.name: p for p in PARAMETERS[grip]}
    for name, value in given.items():
        if value is not None and name not in own:
            users = [g for g, ps in PARAMETERS.items() if name in {p.name for p in ps}]
            raise OptionError(
                name,
                value,
                f"{model} model with grip={grip!r}",
                f"{name} is a parameter of grip={users[0]!r}",
            )
    values = {
        name: p.default if given.get(name) is None else p.check(given[name])
        for name, p in own.items()
    }
    if grip == "chance":
        z_k = quantile(values["slip_probability"]) * values["noise_cv"]
        if z_k >= 1:
            raise InputError(
                f"grip='chance' with slip_probability={values['slip_probability']:g} and "
                f"noise_cv={values['noise_cv']:g} asks z k = {z_k:.3g} >= 1: no grip keeps "
                "the slip probability that low against noise that large"
            )
    return values


def values_of(options: Any) -> dict[str, float]:
    """The parameters of the grip model of resolved ``options`` (an `OcpOptions`), by name."""
    return {p.name: getattr(options, p.name) for p in PARAMETERS[options.grip]}


def object_velocity(phi, vx, vy) -> tuple:
    """The handle's velocity ``(v_x, v_y, 0)`` in object axes from its world velocity ``(vx,
    vy)`` [m/s] at yaw ``phi`` [rad] (numbers or NumPy arrays): ``R(phi)^T v``."""
    import numpy as np

    c, s = np.cos(phi), np.sin(phi)
    return c * vx + s * vy, -s * vx + c * vy, 0.0


def quantile(slip_probability: float) -> float:
    """``z = Phi^-1(1 - P)``, the standard Gaussian quantile of a slip probability ``P``."""
    return NormalDist().inv_cdf(1.0 - slip_probability)


def parameter_vector(grip: str, values: Mapping[str, float]) -> list[float]:
    """The numbers of ``grip`` in the order its rows read them (`grip_rows`): chance's ``z``
    in place of ``P``."""
    out = []
    for p in PARAMETERS[grip]:
        value = values[p.name]
        out.append(quantile(value) if p.name == "slip_probability" else value)
    return out


def _norm(*components):
    return (sum(c**2 for c in components) + SMOOTHING_N2) ** 0.5


def load(ft, fz):
    """``L = sqrt(ft^2 + fz^2)`` [N], the load a palm carries (smoothed by `SMOOTHING_N2`)."""
    return _norm(ft, fz)


def grip_rows(
    grip: str,
    palms: Mapping[str, tuple],
    mu: Any,
    mass: Any,
    numbers: list,
    velocity: tuple | None = None,
    load_rates: Mapping[str, Any] | None = None,
) -> tuple[list, list[str]]:
    """The rows ``g >= 0`` of ``grip`` at one node, and their names.

    Args:
        grip: the model's name (`PARAMETERS`).
        palms: ``side -> (fn, ft, fz)`` [N], the palm components of `bimanual.contact`.
        mu: friction coefficient (a number or a CasADi symbol).
        mass: the handle's mass [kg].
        numbers: the model's numbers in the order of `parameter_vector`.
        velocity: ``stop``: the handle's velocity ``(v_x, v_y, v_z)`` in object axes [m/s].
        load_rates: ``chance``: ``side -> dL_i/dt`` [N/s]; ``None`` leaves the timing term out.
    """
    from .contact import PALM_SIGN  # the one place the palm sign is written

    loads = {side: load(ft, fz) for side, (fn, ft, fz) in palms.items()}
    rows, names = [], []
    if grip == "margin":
        (margin,) = numbers
        for side, (fn, _, _) in palms.items():
            rows.append(mu * fn - (1 + margin) * loads[side])
            names.append(f"grip_margin_{side}")
    elif grip == "stop":
        (reaction,) = numbers
        stopping = [-mass * v / reaction for v in velocity]
        for side, (fn, ft, fz) in palms.items():
            fn_after = fn + PALM_SIGN[side] * stopping[0] / 2
            rows.append(mu * fn_after - _norm(ft + stopping[1] / 2, fz + stopping[2] / 2))
            names.append(f"grip_stop_{side}")
    elif grip == "chance":
        z, k, timing = numbers
        for side, (fn, _, _) in palms.items():
            carried = loads[side]
            rate = 0 if load_rates is None else load_rates[side]
            spread = (
                k**2 * mu**2 * fn**2 + k**2 * carried**2 + (timing * rate) ** 2 + SMOOTHING_N2
            ) ** 0.5
            rows.append(mu * fn - carried - z * spread)
            names.append(f"grip_chance_{side}")
    elif grip == "coupled":
        offset, gain = numbers
        fint = sum(fn for fn, _, _ in palms.values())
        rows.append(fint - offset - gain * sum(loads.values()))
        names.append("grip_coupling")
    return rows, names


def grip_margin(
    grip: str,
    values: Mapping[str, float],
    palms: Mapping[str, tuple],
    mu: float,
    mass: float,
    velocity=(0.0, 0.0, 0.0),
    load_rates: Mapping[str, Any] | None = None,
) -> float:
    """The least of ``grip``'s rows [N] over instants (``+inf`` for Coulomb): ``palms`` holds
    arrays of ``(fn, ft, fz)`` per side, ``velocity`` the handle's in object axes [m/s],
    ``load_rates`` chance's ``dL_i/dt`` per side [N/s] (``None``: a grip at rest).
    """
    import numpy as np

    rates = load_rates if grip == "chance" else None
    rows, _ = grip_rows(grip, palms, mu, mass, parameter_vector(grip, values), velocity, rates)
    return float(min((np.min(row) for row in rows), default=math.inf))


def rest_interaction_force(
    grip: str, values: Mapping[str, float], mu: float, fz: tuple[float, float], fn_min: float = 0.0
) -> float:
    """The least ``fint`` [N] ``grip`` admits holding the handle at rest with no shear or
    twist, each palm carrying ``fz`` (left, right) [N] and pushing ``fint / 2``:

    - Coulomb and stop (at rest it is the cone): ``2 max_i fz_i / mu``;
    - margin: ``2 (1 + SM) max_i fz_i / mu``;
    - chance: ``2 max_i fz_i (1 + sqrt(1 - c^2)) / (c mu)``, ``c = 1 - z^2 k^2``, the larger
      root of ``(mu fn - L)^2 = z^2 k^2 (mu^2 fn^2 + L^2)``;
    - coupled: the larger of ``G0 + k (fz_l + fz_r)`` and the cone's;
    and at least ``2 fn_min``.
    """
    if mu <= 0:
        return math.inf
    cone = 2 * max(fz) / mu
    if grip == "margin":
        least = (1 + values["safety_margin"]) * cone
    elif grip == "chance":
        c = 1 - (quantile(values["slip_probability"]) * values["noise_cv"]) ** 2
        least = cone * (1 + math.sqrt(max(0.0, 1 - c**2))) / c
    elif grip == "coupled":
        least = max(cone, values["grip_offset"] + values["grip_gain"] * sum(fz))
    else:
        least = cone
    return max(least, 2 * fn_min)


def describe(grip: str, values: Mapping[str, float]) -> str:
    """``grip`` and its parameters as text, e.g. ``margin (safety_margin 0.3)``."""
    if not values:
        return grip
    return f"{grip} ({', '.join(f'{k} {v:g}' for k, v in values.items())})"
