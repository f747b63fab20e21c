"""Options of the optimal control problem: one type for both models, and which model takes which.

`OcpOptions` holds every option of a solve. A field left at ``None`` is *not given*: the model
that solves fills it with its own default (`ModelOptions.defaults`). A field given to a model
that does not support it, or with a value that model does not take, is an `InputError` naming
the option and the model; no option is ever dropped.

The table (``PLANAR`` and ``SPATIAL``; `support_table` prints it):

================  ==========================  ===========================================
option            planar model                3-D model
================  ==========================  ===========================================
nodes             10-2000, default 100        10-2000, default 50
solver            ipopt, fatrop               ipopt
substeps          auto or >= 1                auto or >= 1
fn_min            >= 0 N                      >= 0 N
cop_limit         True / False                True; False only for planar arms
joint_limits      True / False                True / False
torque_limit      None or > 0 N m             None or > 0 N m (with the URDF's efforts)
tolerance         > 0                         > 0
max_iterations    >= 1, default 500           >= 1, default 1000
hessian           gauss-newton, exact,        gauss-newton, exact, limited-memory
                  limited-memory
compile           True, False, 'auto'         True, False, 'auto' (= True: small kernels)
print_level       0-12                        0-12
velocity_limits   not supported               True / False
torque_limits     not supported               True / False (the URDF's effort limits)
expand            not supported               True / False
hold_level        not supported               True / False
contact           not supported               rays, polyhedral, closed-form, corners
friction_facets   not supported               4-32
derivatives       not supported               implicit, ad
grip              coulomb, margin, stop,      the same (stop: plane motion only)
                  chance, coupled
grip parameters   bimanual.grip_models        the same; timing_error 0 only
viscosity         (B_l, B_r) >= 0 N m s/rad   not supported (cost commanded_torque_change)
arm_weights       (w_l, w_r) >= 0             (w_l, w_r) >= 0
================  ==========================  ===========================================

This module imports nothing heavy: the command line checks its options without CasADi.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

from . import grip_models
from .choices import (
    Contact,
    Derivatives,
    Grip,
    Hessian,
    Solver,
)
from .errors import InputError, OptionError
from .option_checks import CHECKS as _CHECKS
from .option_checks import NODES_RANGE, check_nodes, is_integer  # noqa: F401 (their home was here)

MAX_STEP_S = 0.01
"""Longest RK4 step chosen automatically [s] (dynamics residual about 1e-8 at 0.01 s)."""
MAX_INTEGRATION_STEPS = 20_000
"""``nodes x substeps``: RK4 steps over the whole movement."""


def default_substeps(duration: float, nodes: int) -> int:
    """RK4 steps per interval when ``substeps`` is not given: the fewest that keep each step at
    most `MAX_STEP_S` long, ``ceil(T / (N MAX_STEP_S))``.

    The substeps shape the NLP's graph, the duration does not (it is the parameter
    ``h = T / N``): one NLP serves every duration of the same count, e.g. with ``N = 100`` all
    durations up to 1 s (1 step), those in (1, 2] s (2 steps), and so on.
    """
    return max(1, math.ceil(duration / nodes / MAX_STEP_S - 1e-9))


@dataclass(frozen=True)
class OcpOptions:
    """Options of the optimal control problem, for either model (``None``: the model's default).

    Attributes:
        nodes: number of shooting intervals ``N`` (`NODES_RANGE`).
        solver: ``"ipopt"`` or ``"fatrop"`` (planar model only).
        substeps: RK4 steps per interval; ``None`` picks the fewest that keep each step at most
            `MAX_STEP_S` long (`default_substeps`).
        fn_min: lower bound of each palm's normal force [N].
        cop_limit: keep the centre of pressure on the palm, ``|mz| <= a fn`` (3-D palms of
            spatial arms keep it in their wrench cone: there only ``True``).
        joint_limits: keep the URDF joint limits.
        torque_limit: optional bound ``|tau_j| <= torque_limit`` on every joint [N m].
        tolerance: the solver's convergence tolerance.
        max_iterations: iteration limit of the solver.
        hessian: ``"gauss-newton"`` (``J_r^T J_r`` of the least-squares cost residuals; the
            constraints' curvature is left out), ``"exact"`` or ``"limited-memory"`` (L-BFGS).
            With fatrop, not given means ``"exact"`` (fatrop takes no custom Hessian).
        compile: evaluate compiled C code, a library cached on disk per arm structure.
            Planar: ``True`` compiles now when the library is missing and waits; ``"auto"`` uses
            the library when it exists, else solves without it and compiles it in a background
            process for the next solves; ``False`` never. 3-D: the closed-chain kernels, a few
            seconds of gcc, compiled in the foreground (``"auto"`` is ``True``).
        print_level: the solver's print level (0 silent).
        velocity_limits: 3-D: keep the URDF velocity limits.
        torque_limits: 3-D: keep the URDF effort limits.
        expand: 3-D: expand the whole NLP to SX before solving.
        hold_level: 3-D spatial arms, the handle in the plane: the palms alone hold the handle
            level at every node.
        contact: 3-D spatial arms: the palm wrench cone the optimiser keeps (`CONTACTS`; see
            `bimanual.spatial.contact`).
        friction_facets: 3-D, ``contact="rays"`` or ``"polyhedral"``: facets of each corner's
            friction pyramid (4 to 32).
        derivatives: 3-D spatial arms: ``"implicit"`` (first derivatives by the implicit
            function theorem) or ``"ad"`` (CasADi's AD, which the exact Hessian needs);
            ``None``: ``"ad"`` with the exact Hessian, else ``"implicit"``.
        grip: the grip model, what the palms must keep beyond holding the handle
            (`bimanual.grip_models`): ``"coulomb"`` (default, the paper's friction cones only),
            ``"margin"``, ``"stop"``, ``"chance"`` or ``"coupled"``.
        safety_margin: ``grip="margin"``: the margin ``SM`` over slip (dimensionless).
        reaction_time: ``grip="stop"``: the time ``Delta`` within which the grip must be able
            to stop the handle [s].
        slip_probability: ``grip="chance"``: the admitted probability of slip ``P`` per palm.
        noise_cv: ``grip="chance"``: the coefficient of variation ``k`` of the signal-dependent
            force noise (dimensionless).
        timing_error: ``grip="chance"``: the timing error ``tau_p`` of the grip [s].
        grip_offset: ``grip="coupled"``: the grip ``G0`` at zero load [N].
        grip_gain: ``grip="coupled"``: the grip's gain ``k`` on the load (dimensionless).
        viscosity: cost ``commanded_torque_change``: the joint viscosity ``B`` of the left and
            right arm [N m s/rad].
        arm_weights: the weights ``(w_left, w_right)`` of each arm's share of every per-arm cost
            term (dominant and non-dominant arm); default ``(1, 1)``.
    """

    nodes: int | None = None
    solver: Solver | None = None
    substeps: int | None = None
    fn_min: float | None = None
    cop_limit: bool | None = None
    joint_limits: bool | None = None
    torque_limit: float | None = None
    tolerance: float | None = None
    max_iterations: int | None = None
    hessian: Hessian | None = None
    compile: bool | str | None = None
    print_level: int | None = None
    velocity_limits: bool | None = None
    torque_limits: bool | None = None
    expand: bool | None = None
    hold_level: bool | None = None
    contact: Contact | None = None
    friction_facets: int | None = None
    derivatives: Derivatives | None = None
    grip: Grip | None = None
    safety_margin: float | None = None
    reaction_time: float | None = None
    slip_probability: float | None = None
    noise_cv: float | None = None
    timing_error: float | None = None
    grip_offset: float | None = None
    grip_gain: float | None = None
    viscosity: tuple[float, float] | None = None
    arm_weights: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        for name, value in self.given().items():
            check = _CHECKS[name]
            checked = check(name, value)
            object.__setattr__(self, name, checked)
        if self.substeps is not None and self.nodes is not None:
            if self.nodes * self.substeps > MAX_INTEGRATION_STEPS:
                raise InputError(
                    f"nodes x substeps = {self.nodes * self.substeps} RK4 steps is more than "
                    f"{MAX_INTEGRATION_STEPS}; use fewer nodes or a shorter duration"
                )

    def given(self) -> dict[str, Any]:
        """The fields that were given (not ``None``), by name."""
        return {
            f.name: getattr(self, f.name) for f in fields(self) if getattr(self, f.name) is not None
        }

    def merged(self, values: Mapping[str, Any]) -> OcpOptions:
        """These options with single ``values`` set; a value that conflicts with one given here
        is an `InputError` naming both (give it in one place)."""
        unknown = sorted(set(values) - set(OPTION_NAMES))
        if unknown:
            raise InputError(
                f"unknown option(s) {', '.join(unknown)}; options: {', '.join(OPTION_NAMES)}"
            )
        given = self.given()
        for name, value in values.items():
            if value is not None and name in given and given[name] != value:
                raise InputError(
                    f"{name}={value!r} conflicts with options.{name}={given[name]!r}; "
                    "give it in one place"
                )
        return replace(self, **{k: v for k, v in values.items() if v is not None})

    def with_substeps(self, duration: float) -> OcpOptions:
        """These options with ``substeps`` set for a movement of ``duration`` [s] when not given
        (`default_substeps`; ``nodes`` must be set)."""
        if self.substeps is not None:
            return self
        if self.nodes is None:
            raise InputError("with_substeps needs nodes (resolve the options for a model first)")
        return replace(self, substeps=default_substeps(duration, self.nodes))

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def gather_options(
    options: OcpOptions | None = None, nodes: Any = None, solver: Any = None, **values: Any
) -> OcpOptions:
    """One `OcpOptions` from a solve's arguments: ``options`` (all at once) and single fields
    (``nodes``, ``solver``, ``values``), which must agree with ``options`` where both give one."""
    if options is not None and not isinstance(options, OcpOptions):
        raise InputError(f"options must be an OcpOptions, got {type(options).__name__}")
    return (options or OcpOptions()).merged({"nodes": nodes, "solver": solver, **values})


OPTION_NAMES: tuple[str, ...] = tuple(f.name for f in fields(OcpOptions))


@dataclass(frozen=True)
class ModelOptions:
    """Which options a model supports: their defaults, and the values it does not take.

    Attributes:
        model: the model's name, as messages name it.
        defaults: every option the model supports, with its default (``None`` where the
            default is decided later: ``substeps`` from the duration, ``torque_limit`` none).
        refused: option -> (values the model refuses, why).
    """

    model: str
    defaults: Mapping[str, Any]
    refused: Mapping[str, tuple[tuple[Any, ...], str]]

    def resolve(self, options: OcpOptions | None) -> OcpOptions:
        """``options`` with every supported option set (the given value or the default).

        Raises `InputError` naming the option and the model for an option the model does not
        support or a value it refuses.
        """
        given = (options or OcpOptions()).given()
        for name, value in given.items():
            if name not in self.defaults:
                raise OptionError(
                    name, value, f"{self.model} model", f"its options: {', '.join(self.defaults)}"
                )
            values, why = self.refused.get(name, ((), ""))
            if value in values:
                raise OptionError(name, value, f"{self.model} model", why)
        resolved = {**{k: v for k, v in self.defaults.items() if v is not None}, **given}
        grip = resolved.get("grip", "coulomb")
        parameters = {name: given.get(name) for name in grip_models.PARAMETER_NAMES}
        resolved.update(grip_models.resolved(grip, parameters, self.model))
        return OcpOptions(**resolved)

    def recorded(self, options: OcpOptions) -> dict[str, Any]:
        """The options this model uses, by name (what a summary records)."""
        return {name: getattr(options, name) for name in self.defaults}


PLANAR = ModelOptions(
    model="planar",
    defaults={
        "nodes": 100,
        "solver": "ipopt",
        "substeps": None,
        "fn_min": 0.0,
        "cop_limit": True,
        "joint_limits": True,
        "torque_limit": None,
        "tolerance": 1e-8,
        "max_iterations": 500,
        "hessian": "gauss-newton",
        "compile": "auto",
        "print_level": 0,
        "grip": "coulomb",
        **dict.fromkeys(grip_models.PARAMETER_NAMES),
        "viscosity": None,
        "arm_weights": None,
    },
    refused={},
)

SPATIAL = ModelOptions(
    model="3-D",
    defaults={
        "nodes": 50,
        "solver": "ipopt",
        "substeps": None,
        "fn_min": 0.0,
        "cop_limit": True,
        "joint_limits": True,
        "torque_limit": None,
        "tolerance": 1e-8,
        "max_iterations": 1000,
        "hessian": "gauss-newton",
        "compile": True,
        "print_level": 0,
        "velocity_limits": True,
        "torque_limits": True,
        "expand": False,
        "hold_level": True,
        "contact": "rays",
        "friction_facets": 8,
        "derivatives": None,
        "grip": "coulomb",
        **dict.fromkeys(grip_models.PARAMETER_NAMES),
        "viscosity": None,
        "arm_weights": None,
    },
    refused={"solver": (("fatrop",), "the 3-D problem is solved by IPOPT only")},
)


def support_table() -> str:
    """The option table of both models, as text (one row per option)."""
    rows = [("option", "planar", "3-D")]
    for name in OPTION_NAMES:
        cells = []
        for model in (PLANAR, SPATIAL):
            if name not in model.defaults:
                cells.append("not supported")
                continue
            refused = model.refused.get(name, ((), ""))[0]
            text = f"default {model.defaults[name]!r}"
            cells.append(text + (f"; refuses {', '.join(map(repr, refused))}" if refused else ""))
        rows.append((name, *cells))
    widths = [max(len(row[j]) for row in rows) for j in range(3)]
    return "\n".join(
        "  ".join(cell.ljust(w) for cell, w in zip(row, widths)).rstrip() for row in rows
    )
