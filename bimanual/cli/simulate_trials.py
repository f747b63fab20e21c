"""``bimanual simulate-trials``: synthetic recordings made from a model prediction."""

from __future__ import annotations

import argparse

from ..choices import KINEMATICS
from ..errors import InputError
from ..output import check_output_dir, replace_dir
from .arguments import (
    add_command,
    add_system_options,
    add_task_options,
    progress_solve,
    system_from_args,
    task_from_args,
)
from .report import EXIT_OK, EXIT_PROBLEM, say
from .types import FINITE, FORCE, MAX_TRIALS, SEED, SKEW, TRIALS


def cmd_simulate_trials(args: argparse.Namespace) -> int:
    """Synthetic recordings made from a model prediction."""
    import numpy as np

    from ..experiment import Bend, simulate_trials

    if args.grip_speed is not None and args.grip_acceleration is not None:
        raise InputError("give --grip-speed or --grip-acceleration, not both")
    grip = {}
    if args.grip_speed is not None:
        grip = {"grip_gain": args.grip_speed, "grip_on": "speed"}
    elif args.grip_acceleration is not None:
        grip = {"grip_gain": args.grip_acceleration, "grip_on": "acceleration"}
    elif args.grip_base is not None:
        raise InputError("--grip-base goes with --grip-speed or --grip-acceleration")
    bend = Bend(skew=args.skew, radius_m=args.radius, grip_base_N=args.grip_base, **grip)
    out = check_output_dir(
        args.out, command=args.command
    )  # before the solve: a bad folder wastes no work
    system = system_from_args(args)
    task = task_from_args(args)
    if bend.radius_m is not None:  # refused before the solve, not after
        from ..experiment import bow_path

        bow_path(np.zeros((1, 2)), task.start, task.goal, bend.radius_m)
    solution = progress_solve(system, task, args)
    if solution.status != "solved":
        say(f"bimanual: {solution.status}: {solution.message}")
        return EXIT_PROBLEM
    with replace_dir(
        out, command=args.command
    ) as partial:  # a new set of trials replaces the old one whole
        paths = simulate_trials(
            solution,
            partial,
            trials=args.trials,
            seed=args.seed,
            kinematics=args.kinematics,
            bend=bend,
        )
    print(f"wrote {len(paths)} trials ({args.kinematics}) and truth.json into {out}/")
    return EXIT_OK


def add_parser(subparsers) -> argparse.ArgumentParser:
    simulate = add_command(
        subparsers,
        "simulate-trials",
        cmd_simulate_trials,
        "write synthetic trials made from a model prediction",
    )
    add_task_options(simulate)
    add_system_options(simulate, spatial=False)
    simulate.add_argument(
        "--trials",
        type=TRIALS,
        default=10,
        help=f"number of trials, 1 to {MAX_TRIALS} (default 10)",
    )
    simulate.add_argument("--seed", type=SEED, default=0, help="random seed (default 0)")
    simulate.add_argument("--kinematics", default="encoders", choices=KINEMATICS)
    bend = simulate.add_argument_group("departures from the model")
    bend.add_argument(
        "--skew",
        type=SKEW,
        default=0.0,
        help="timing skew in (-0.5, 0.5]: > 0 brings the velocity peak early (default 0)",
    )
    bend.add_argument(
        "--radius",
        type=FINITE,
        metavar="R",
        help="bow the path on a circle of signed radius R [m] (counter-clockwise positive)",
    )
    bend.add_argument(
        "--grip-speed",
        type=FINITE,
        metavar="K",
        help="interaction force f0 + K |v| [K in N s/m]",
    )
    bend.add_argument(
        "--grip-acceleration",
        type=FINITE,
        metavar="K",
        help="interaction force f0 + K |a| [K in N s^2/m]",
    )
    bend.add_argument(
        "--grip-base",
        type=FORCE,
        metavar="F0",
        help="f0 of the grip [N] (default: the model's interaction force at the start)",
    )
    simulate.add_argument("--out", metavar="DIR", required=True, help="output folder")
    return simulate
