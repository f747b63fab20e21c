"""``bimanual inspect``: print the system; with ``--out``, write its description."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..json_text import jsonable
from ..output import check_output_dir, replace_dir
from .arguments import add_command, add_system_options, robot_system_from_args, system_from_args
from .report import EXIT_OK


def cmd_inspect(args: argparse.Namespace) -> int:
    """Print the system; with --out write system.json and the URDF copies."""
    from ..inspection import describe_system

    if args.out:
        check_output_dir(args.out, command=args.command)
    robots = robot_system_from_args(args)
    if robots is not None:
        from ..spatial.inspection import describe_spatial_system

        print(describe_spatial_system(robots))
        if args.out:
            with replace_dir(args.out, command=args.command) as folder:
                (Path(folder) / "system.json").write_text(
                    json.dumps(jsonable(robots.describe()), indent=2) + "\n"
                )
            print(f"\nwrote {Path(args.out) / 'system.json'}")
        return EXIT_OK
    system = system_from_args(args)
    print(describe_system(system))
    if args.out:
        with replace_dir(args.out, command=args.command) as folder:
            system.save(folder)
        print(f"\nwrote {Path(args.out) / 'system.json'} and the URDF files next to it")
    return EXIT_OK


def add_parser(subparsers) -> argparse.ArgumentParser:
    inspect = add_command(
        subparsers,
        "inspect",
        cmd_inspect,
        "print the system: segments, masses, shoulders, reach, targets",
    )
    add_system_options(inspect)
    inspect.add_argument(
        "--out", metavar="DIR", help="also write DIR/system.json and the URDF copies"
    )
    return inspect
