"""``bimanual urdf``: the left and right arm URDFs of a subject."""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from ..errors import InputError
from ..output import check_output_dir, write_files
from .arguments import add_command
from .report import EXIT_OK
from .types import BODY_MASS, STATURE


def cmd_urdf(args: argparse.Namespace) -> int:
    """Write the left and right arm URDFs of a subject."""
    from ..anthropometry import Subject
    from ..urdf_writer import write_arm_urdfs

    check_output_dir(args.out, replace=False, command=args.command)
    if args.subject:
        subject = Subject.from_toml(args.subject)
    else:
        if args.height is None or args.mass is None:
            raise InputError("give --height and --mass, or --subject FILE")
        subject = Subject(height_m=args.height, mass_kg=args.mass, sex=args.sex, name=args.name)
    with tempfile.TemporaryDirectory(prefix="bimanual-urdf-") as build:
        built = write_arm_urdfs(subject, build)
        files = {path.name: path.read_text() for path in built.values()}
    write_files(
        args.out, files, command=args.command
    )  # both or neither, never over a folder of someone else's
    paths = {side: Path(args.out) / path.name for side, path in built.items()}
    for side, path in paths.items():
        print(f"{side}: {path}")
    return EXIT_OK


def add_parser(subparsers) -> argparse.ArgumentParser:
    urdf = add_command(
        subparsers,
        "urdf",
        cmd_urdf,
        "write left and right arm URDFs from anthropometrics (de Leva 1996)",
    )
    urdf.add_argument("--height", type=STATURE, help="body height [m]")
    urdf.add_argument("--mass", type=BODY_MASS, help="body mass [kg]")
    urdf.add_argument("--sex", default="male", choices=("male", "female"))
    urdf.add_argument("--name", default="subject", help="label of the subject")
    urdf.add_argument("--subject", metavar="FILE", help="subject TOML instead of --height/--mass")
    urdf.add_argument("--out", metavar="DIR", required=True, help="output folder")
    return urdf
