"""The command-line options of the model's variants: the grip model (``--grip`` and its
parameters, `bimanual.grip_models`) and the per-arm cost terms (``--viscosity``,
``--arm-weights``), and the option values the user gave."""

from __future__ import annotations

import argparse
from typing import Any

from ..choices import GRIPS
from ..grip_models import PARAMETER_NAMES as GRIP_PARAMETER_NAMES
from .types import ARM_WEIGHTS, VISCOSITY, grip_parameter


def add_cost_options(group) -> None:
    """``--viscosity`` and ``--arm-weights``, the options of the per-arm cost terms."""
    group.add_argument(
        "--viscosity",
        type=VISCOSITY,
        metavar="B[,BR]",
        help="joint viscosity of the cost commanded_torque_change [N m s/rad], both arms or "
        "LEFT,RIGHT (default 0)",
    )
    group.add_argument(
        "--arm-weights",
        type=ARM_WEIGHTS,
        metavar="WL,WR",
        help="weights of the left and right arm's share of the per-arm cost terms "
        "(torque_change, commanded_torque_change, torque; default 1,1)",
    )


def cost_option_values(args: argparse.Namespace) -> dict[str, Any]:
    """``viscosity`` and ``arm_weights`` where given."""
    values = {
        "viscosity": getattr(args, "viscosity", None),
        "arm_weights": getattr(args, "arm_weights", None),
    }
    return {name: value for name, value in values.items() if value is not None}


METAVARS = {
    "safety_margin": "SM",
    "reaction_time": "S",
    "slip_probability": "P",
    "noise_cv": "K",
    "timing_error": "S",
    "grip_offset": "N",
    "grip_gain": "K",
}


def add_grip_options(parser: argparse.ArgumentParser) -> None:
    """``--grip NAME`` and the grip models' parameters (`bimanual.grip_models`)."""
    from ..grip_models import PARAMETERS

    group = parser.add_argument_group("grip model")
    group.add_argument(
        "--grip",
        choices=GRIPS,
        help="what the palms keep beyond holding the handle: coulomb (default, the paper's "
        "cones), margin, stop, chance, coupled; the end squeezes not given become the least "
        "the model admits at rest",
    )
    for grip, parameters in PARAMETERS.items():
        for p in parameters:
            unit = f" [{p.unit}]" if p.unit else ""
            group.add_argument(
                f"--{p.name.replace('_', '-')}",
                type=grip_parameter(p.name),
                metavar=METAVARS[p.name],
                help=f"--grip {grip}: {p.meaning}{unit}, in {p.interval()} (default {p.default:g})",
            )


def grip_values(args: argparse.Namespace) -> dict[str, Any]:
    """The grip model's options the user gave (`add_grip_options`)."""
    names = ("grip", *GRIP_PARAMETER_NAMES)
    return {name: getattr(args, name) for name in names if getattr(args, name, None) is not None}
