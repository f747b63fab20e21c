"""Option groups shared by the commands (system, task, optimal control, per-instant QPs,
``--json``) and their parsing into systems, tasks and solver options."""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable
from typing import Any

from ..choices import HESSIANS, OBJECTIVES, SOLVERS
from ..errors import InputError, OptionError
from ..grip_models import PARAMETER_NAMES as GRIP_PARAMETER_NAMES
from .model_options import add_cost_options, add_grip_options, cost_option_values, grip_values
from .report import say
from .target_options import add_targets_option, targets_from_args
from .types import (
    DURATION,
    FACETS,
    FORCE,
    FRICTION,
    HANDLE_MASS,
    NODES,
    OBJECT_DAMPING,
    TORQUE_LIMIT,
    WEIGHT,
)


def add_command(
    subparsers, name: str, handler: Callable[[argparse.Namespace], int], help_text: str
) -> argparse.ArgumentParser:
    """The sub-command ``name``, run by ``handler``, its help and description ``help_text``."""
    sub = subparsers.add_parser(name, help=help_text, description=help_text)
    sub.set_defaults(handler=handler)
    return sub


def float_list(text: str, count: tuple[int, ...], name: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise InputError(f"{name} must be comma-separated numbers, got {text!r}") from None
    if len(values) not in count or not all(math.isfinite(v) for v in values):
        raise InputError(
            f"{name} needs {' or '.join(map(str, count))} finite numbers, got {text!r}"
        )
    return values


def end_values(text: str, name: str) -> list[float | None]:
    """``V``, ``START,END`` or ``free`` in place of either: numbers, ``None`` where free."""
    parts = [part.strip() for part in text.split(",")]
    if len(parts) not in (1, 2):
        raise InputError(f"{name} needs 1 or 2 values (START,END: numbers or free), got {text!r}")
    values: list[float | None] = []
    for part in parts:
        if part.lower() == "free":
            values.append(None)
            continue
        try:
            value = float(part)
        except ValueError:
            raise InputError(
                f"{name} must be comma-separated numbers or free, got {text!r}"
            ) from None
        if not math.isfinite(value):
            raise InputError(f"{name} values must be finite numbers or free, got {text!r}")
        values.append(value)
    return values


SPATIAL_FLAGS = ("robot", "bases", "object_motion")
"""Options of the 3-D arms: refused by name by the commands of the planar model only."""


def add_system_options(parser: argparse.ArgumentParser, spatial: bool = True) -> None:
    """The system options; ``spatial=False`` for a command of the planar model only, whose
    ``--robot``, ``--bases`` and ``--object-motion`` are hidden from its help and refused."""
    group = parser.add_argument_group("system")
    group.add_argument(
        "--system",
        metavar="FILE",
        help="system.json (arms, object, mu); default: the shipped system",
    )
    group.add_argument(
        "--subject", metavar="FILE", help="subject TOML: arms made from its anthropometrics"
    )
    group.add_argument("--mass", type=HANDLE_MASS, help="handle mass [kg] (inertia scales with it)")
    group.add_argument("--mu", type=FRICTION, help="friction coefficient palm-handle")
    group.add_argument(
        "--object-damping",
        type=OBJECT_DAMPING,
        metavar="C",
        help="viscous drag of the manipulandum on the handle's velocity, force -C v [N s/m] "
        "(default 0)",
    )
    group.add_argument(
        "--robot",
        metavar="NAME[,NAME]",
        help=argparse.SUPPRESS
        if not spatial
        else "arms in 3-D from example-robot-data: baxter, human, or panda,panda (see "
        "bimanual.robots)",
    )
    group.add_argument(
        "--bases",
        metavar="X,Y,Z,YAW;X,Y,Z,YAW",
        help=argparse.SUPPRESS
        if not spatial
        else "with --robot of single arms: the left and right base placements [m, rad] "
        "(write --bases=... when the first number is negative)",
    )
    group.add_argument(
        "--object-motion",
        choices=("plane", "se3"),
        help=argparse.SUPPRESS
        if not spatial
        else "with --robot: the handle in the horizontal plane (default, held level by the "
        "palms) or free in SE(3), lifting and tilting (bimanual.spatial.motion)",
    )


def robot_system_from_args(args: argparse.Namespace):
    """The 3-D system of --robot and --bases (None without --robot)."""
    if getattr(args, "robot", None) is None:
        for option in ("bases", "object_motion"):
            if getattr(args, option, None):
                raise InputError(f"--{option.replace('_', '-')} needs --robot")
        return None
    if args.system:
        raise InputError("give --robot or --system, not both")
    from ..spatial.system import SpatialSystem

    names = [n.strip() for n in args.robot.split(",")]
    if len(names) not in (1, 2) or not all(names):
        raise InputError(f"--robot must be NAME or LEFT,RIGHT, got {args.robot!r}")
    bases = None
    if args.bases:
        parts = args.bases.split(";")
        if len(parts) != 2:
            raise InputError(f"--bases must be X,Y,Z,YAW;X,Y,Z,YAW, got {args.bases!r}")
        bases = [float_list(part, (4,), "--bases") for part in parts]
    kwargs: dict[str, Any] = {}
    if args.subject:  # resizes the human model (an InputError for other robots)
        kwargs["subject"] = args.subject
    if getattr(args, "mu", None) is not None:
        kwargs["mu"] = args.mu
    if getattr(args, "object_motion", None):
        kwargs["object_motion"] = args.object_motion
    if getattr(args, "mass", None) is not None:
        from ..handle import Handle

        if not (math.isfinite(args.mass) and args.mass > 0):
            raise InputError(f"--mass must be a positive number of kg, got {args.mass}")
        kwargs["handle"] = Handle.named("light").with_mass(args.mass)
    if getattr(args, "object_damping", None) is not None:
        from ..handle import Handle

        handle = kwargs.get("handle", Handle.named("light"))
        kwargs["handle"] = handle.with_object_damping(args.object_damping)
    return SpatialSystem.from_robots(names[0], names[-1], bases=bases, **kwargs)


def system_from_args(args: argparse.Namespace):
    """The planar system of --system or --subject, with --mass and --mu applied.

    Raises:
        InputError: an option of the 3-D arms (``--robot``, ``--bases``, ``--object-motion``)
            was given to a command that solves the planar model only.
    """
    from ..system import BimanualSystem

    for option in SPATIAL_FLAGS:
        if getattr(args, option, None):
            raise InputError(
                f"--{option.replace('_', '-')} is not supported by bimanual {args.command} "
                "(it works with the planar model only)"
            )
    if args.system and args.subject:
        raise InputError("give --system or --subject, not both")
    if args.system:
        system = BimanualSystem.from_json(args.system)
    elif args.subject:
        system = BimanualSystem.from_subject(args.subject)
    else:
        system = BimanualSystem.default()
    changes: dict[str, Any] = {}
    if getattr(args, "mass", None) is not None:
        if not (math.isfinite(args.mass) and args.mass > 0):
            raise InputError(f"--mass must be a positive number of kg, got {args.mass}")
        changes["handle"] = system.handle.with_mass(args.mass)
    if getattr(args, "mu", None) is not None:
        changes["mu"] = args.mu
    if getattr(args, "object_damping", None) is not None:
        handle = changes.get("handle", system.handle)
        changes["handle"] = handle.with_object_damping(args.object_damping)
    return system.replace(**changes) if changes else system


def add_task_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("motion", nargs="?", help="START-GOAL between targets (1-4), e.g. 1-3")
    group = parser.add_argument_group("task")
    group.add_argument("--start", metavar="X,Y,PHI", help="start pose instead of a target")
    group.add_argument("--goal", metavar="X,Y,PHI", help="goal pose instead of a target")
    add_targets_option(group)
    group.add_argument("--duration", type=DURATION, help="movement time [s] (default 1.0)")
    group.add_argument(
        "--fint",
        metavar="START[,END]",
        help="interaction force at the ends [N] (default 10); 'free' lets the model choose it, "
        "at both ends (free) or one (free,END or START,free)",
    )
    for end in ("start", "goal"):
        group.add_argument(
            f"--{end}-velocity",
            metavar="VX,VY,VPHI",
            help=f"object velocity at the {end} [m/s, m/s, rad/s] (default rest)",
        )
        group.add_argument(
            f"--{end}-acceleration",
            metavar="AX,AY,APHI",
            help=f"object acceleration at the {end} [m/s^2, m/s^2, rad/s^2] (default 0); "
            f"write --{end}-acceleration=-0.3,0,0 when it starts with a minus sign",
        )
    group = parser.add_argument_group("optimal control")
    group.add_argument(
        "--nodes", type=NODES, default=100, help="shooting intervals N (default 100)"
    )
    group.add_argument(
        "--cost",
        default="torque_change",
        help="cost, e.g. torque_change, commanded_torque_change, min_jerk, torque, fint_change, "
        "or torque_change+0.1*min_jerk",
    )
    group.add_argument(
        "--solver", choices=SOLVERS, help="NLP solver (default ipopt; fatrop: planar arms only)"
    )
    group.add_argument(
        "--hessian",
        choices=HESSIANS,
        help="Hessian of the Lagrangian (default the solver's own: gauss-newton with ipopt, "
        "exact with fatrop)",
    )
    group.add_argument(
        "--no-compile", action="store_true", help="do not compile the derivatives to C"
    )
    group.add_argument(
        "--fn-min", type=FORCE, help="lower bound of each palm normal force [N] (default 0)"
    )
    group.add_argument(
        "--no-cop-limit",
        action="store_true",
        help="let the centre of pressure leave the palm (planar arms only)",
    )
    group.add_argument(
        "--torque-limit", type=TORQUE_LIMIT, help="bound on every joint torque [N m]"
    )
    add_cost_options(group)
    add_grip_options(parser)


def task_from_args(args: argparse.Namespace, targets: Any = None):
    """The `bimanual.task.Task` of the flags; a motion's targets: ``targets``, or ``--targets``."""
    from ..task import Task

    extra: dict[str, Any] = {}
    if args.duration is not None:
        extra["duration"] = args.duration
    if args.fint is not None:
        values = end_values(args.fint, "--fint")
        extra["fint"] = (values[0], values[-1])
    for end in ("start", "goal"):
        for kind in ("velocity", "acceleration"):
            text = getattr(args, f"{end}_{kind}", None)
            if text is not None:
                extra[f"{end}_{kind}"] = float_list(text, (3,), f"--{end}-{kind}")
    if args.start or args.goal:
        if args.motion:
            raise InputError("give a motion START-GOAL or --start/--goal, not both")
        if getattr(args, "targets", None):
            raise InputError("--targets goes with a motion START-GOAL, not with --start/--goal")
        if not (args.start and args.goal):
            raise InputError("--start and --goal go together")
        start = float_list(args.start, (3,), "--start")
        goal = float_list(args.goal, (3,), "--goal")
        return Task(start=start, goal=goal, name="custom", **extra)
    if not args.motion:
        raise InputError("a motion (e.g. 1-3) or --start and --goal is required")
    targets = targets_from_args(args) if targets is None else targets
    return Task.parse_motion(args.motion, targets=targets, **extra)


OPTION_FLAGS = {
    "nodes": "--nodes",
    "solver": "--solver",
    "hessian": "--hessian",
    "compile": "--no-compile",
    "fn_min": "--fn-min",
    "cop_limit": "--no-cop-limit",
    "torque_limit": "--torque-limit",
    "viscosity": "--viscosity",
    "arm_weights": "--arm-weights",
    "object_damping": "--object-damping",
    "facets": "--facets",
    "fint_weight": "--fint-weight",
    "objective": "--objective",
    "cost": "--cost",
    "fint": "--fint",
    "start_velocity": "--start-velocity",
    "goal_velocity": "--goal-velocity",
    "start_acceleration": "--start-acceleration",
    "goal_acceleration": "--goal-acceleration",
    "grip": "--grip",
    **{name: f"--{name.replace('_', '-')}" for name in GRIP_PARAMETER_NAMES},
}
"""The command-line flag of each option (`bimanual.options.OcpOptions`, the per-instant QPs')."""
SWITCHES = {"compile", "cop_limit"}
"""Options whose flag is a switch (``--no-compile`` gives ``compile=False``): no value shown."""


def unsupported_option_message(error: OptionError) -> str:
    """An `OptionError` in the words of the command line: the flag, not the Python option."""
    flag = OPTION_FLAGS.get(error.option)
    if flag is None:
        return str(error)
    value = error.value
    if isinstance(value, (list, tuple)):
        value = ",".join(f"{v:g}" for v in value)
    elif isinstance(value, float):
        value = f"{value:g}"  # as it was typed: 3, not 3.0
    given = flag if error.option in SWITCHES else f"{flag} {value}"
    return f"{given} is not supported by the {error.model}" + (
        f" ({error.reason})" if error.reason else ""
    )


def ocp_values(args: argparse.Namespace) -> dict[str, Any]:
    """The optimal control options the user gave (`bimanual.options.OcpOptions` fields): the
    flags left out are not passed, so that each model takes its own default for them."""
    values = {
        "nodes": args.nodes,
        "solver": args.solver,
        "hessian": args.hessian,
        "compile": False if args.no_compile else None,
        "fn_min": args.fn_min,
        "cop_limit": False if args.no_cop_limit else None,
        "torque_limit": args.torque_limit,
        **grip_values(args),
    }
    values = {name: value for name, value in values.items() if value is not None}
    return {**values, **cost_option_values(args)}


def progress_solve(system, task, args: argparse.Namespace, **extra):
    """Solve with either model (`bimanual.solve`), with a progress line per stage on stderr."""
    from ..api import solve

    if getattr(args, "robot", None):
        say(f"solving {task.name} in 3-D ({args.robot}, N = {args.nodes}) ...")
    else:
        say(f"solving {task.name} ({args.cost}, N = {args.nodes}, {args.solver or 'ipopt'}) ...")
    started = time.perf_counter()
    solution = solve(system, task, cost=args.cost, **ocp_values(args), **extra)
    say(
        f"  build {solution.build_time:.2f} s, solve {solution.solve_time:.2f} s, "
        f"{solution.iterations} iterations, total {time.perf_counter() - started:.2f} s"
    )
    return solution


def add_json_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--json", metavar="FILE", help="also write the summary as JSON to FILE (- for stdout)"
    )


def add_distribution_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("per-instant QPs")
    group.add_argument(
        "--objective", choices=OBJECTIVES, help="default min_torque (3-D: min_torque only)"
    )
    group.add_argument(
        "--facets",
        type=FACETS,
        help="facets of each friction polyhedron (default 16; planar arms only: the 3-D QPs "
        "keep the optimal control's cone)",
    )
    group.add_argument(
        "--fint-weight",
        type=WEIGHT,
        help="weight of fint^2 in min_torque_fint (default 0.01; planar arms only)",
    )


def distribution_values(args: argparse.Namespace) -> dict[str, Any]:
    """The per-instant QP options the user gave (the left-out flags take the model's default)."""
    values = {"objective": args.objective, "facets": args.facets, "fint_weight": args.fint_weight}
    return {name: value for name, value in values.items() if value is not None}
