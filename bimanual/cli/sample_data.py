"""``bimanual sample-data``: copy the sample session shipped with the package into a folder."""

from __future__ import annotations

import argparse
import shutil

from ..output import check_output_dir, replace_dir
from ..resources import session_path
from .arguments import add_command
from .report import EXIT_OK


def cmd_sample_data(args: argparse.Namespace) -> int:
    """Copy the shipped sample session (``bimanual.resources.session_path()``) into ``--out``."""
    out = check_output_dir(args.out, command=args.command)
    source = session_path()
    with replace_dir(out, command=args.command) as partial:  # whole, or not at all
        shutil.copytree(source, partial, dirs_exist_ok=True)
    for subject in sorted(p for p in out.iterdir() if p.is_dir()):
        files = sorted(p.name for p in subject.iterdir())
        trials = [f for f in files if f.endswith((".csv", ".c3d"))]
        print(
            f"{subject}/: {len(trials)} trials ({', '.join(trials)}), "
            + ", ".join(f for f in files if f not in trials)
        )
    return EXIT_OK


def add_parser(subparsers) -> argparse.ArgumentParser:
    sample = add_command(
        subparsers,
        "sample-data",
        cmd_sample_data,
        "copy the sample session shipped with bimanual (subject S3: trials of 1-3 as CSV and "
        "C3D, its marker map and system.json) into a folder",
    )
    sample.add_argument(
        "--out", metavar="DIR", default="data", help="output folder (default data: data/S3/...)"
    )
    return sample
