"""``bimanual export``: a solved movement as an OpenSim motion (.mot), markers (.trc) or CSV."""

from __future__ import annotations

import argparse

from .arguments import add_command
from .report import EXIT_OK, say
from .types import Range, number

FORMATS = ("mot", "trc", "csv")
"""The formats (`bimanual.exports.FORMATS`, repeated here so that ``--help`` stays light)."""

RATE = number(Range(0.0, 1e5, low_open=True, unit="Hz"))


def cmd_export(args: argparse.Namespace) -> int:
    """Write the movement of a result folder in the chosen format."""
    from ..exports import export_motion

    motion = export_motion(args.result_dir, args.out, format=args.format, rate=args.rate)
    frames = f"{len(motion.t)} frames"
    if motion.resampled:
        frames += f" resampled at {motion.rate:.6g} Hz"
    say(f"bimanual: {len(motion.joints)} joints, {len(motion.markers)} markers, {frames}")
    print(args.out)
    return EXIT_OK


def add_parser(subparsers) -> argparse.ArgumentParser:
    export = add_command(
        subparsers,
        "export",
        cmd_export,
        "a solved movement as an OpenSim motion file (joint angles), a TRC marker file "
        "(handle and palms) or a CSV",
    )
    export.add_argument("result_dir", metavar="RESULT_DIR", help="folder written by bimanual solve")
    export.add_argument(
        "--format",
        choices=FORMATS,
        help="mot: joint angles [deg]; trc: handle and palm markers [mm, OpenSim axes]; "
        "csv: both in SI units (default: the suffix of --out)",
    )
    export.add_argument("--out", metavar="FILE", required=True, help="the file to write")
    export.add_argument(
        "--rate",
        type=RATE,
        metavar="HZ",
        help="resample at this many frames per second (default: the solution's nodes; a TRC "
        "of non-uniform nodes is resampled at their mean rate)",
    )
    return export
