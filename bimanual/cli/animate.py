"""``bimanual animate``: a result folder's movement as a self-contained HTML replay."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..errors import InputError
from ..output import check_output_file
from .arguments import add_command
from .report import EXIT_OK, say


def cmd_animate(args: argparse.Namespace) -> int:
    """Write the replay page of a ``bimanual solve`` result folder."""
    out = check_output_file(args.out, "--out")  # before any work: a bad --out wastes none
    folder = Path(args.result_dir)
    check_solved(folder)
    trial = Path(args.trial) if args.trial is not None else None
    if trial is not None and not trial.is_file():
        raise InputError(f"--trial {trial}: not a file (a trial CSV)")
    from ..api import load_solution
    from ..replays import replay_html, write_replay

    solution = load_solution(folder)
    if out == "-":
        print(replay_html(solution, trial), end="")
        return EXIT_OK
    write_replay(solution, out, trial)
    say(f"replay of {folder} in {out}")
    return EXIT_OK


def check_solved(folder: Path) -> None:
    """Refuse a folder that is not a result of ``bimanual solve``, or whose solve failed."""
    if not folder.is_dir():
        raise InputError(f"{folder}: not a folder (a result folder of bimanual solve)")
    summary = folder / "summary.json"
    if not (folder / "system.json").is_file() or not summary.is_file():
        raise InputError(
            f"{folder}: system.json or summary.json not found (not a result folder of bimanual solve)"
        )
    try:
        status = json.loads(summary.read_text()).get("status")
    except (OSError, ValueError, AttributeError):
        raise InputError(f"{summary}: not a summary written by bimanual solve") from None
    if status != "solved":
        raise InputError(
            f"{folder}: the solve did not succeed (status {status!r} in summary.json); "
            "there is no movement to replay"
        )


def add_parser(subparsers) -> argparse.ArgumentParser:
    animate = add_command(
        subparsers,
        "animate",
        cmd_animate,
        "replay a solved movement as a self-contained HTML page (play/pause, time slider)",
    )
    animate.add_argument(
        "result_dir", metavar="RESULT_DIR", help="a result folder of bimanual solve"
    )
    animate.add_argument(
        "--trial",
        metavar="TRIAL.csv",
        help="a recorded trial (the toolkit's trial CSV) whose handle path is drawn beside, "
        "aligned by normalised time t/T",
    )
    animate.add_argument(
        "--out", metavar="FILE.html", required=True, help="the page to write ('-': standard output)"
    )
    return animate
