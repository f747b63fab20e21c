"""``bimanual scorecard [SPEC.toml] --out DIR``: model variants held against the paper's
findings (`bimanual.scorecards`)."""

from __future__ import annotations

import argparse

from ..output import check_output_dir
from .arguments import add_command
from .report import EXIT_OK, say, write_result
from .types import NODES, WORKERS


def cmd_scorecard(args: argparse.Namespace) -> int:
    """Run the scorecard and write its folder; exit 0 when it ran (a variant that is refused
    or fails is a row of the table, not an error of the command)."""
    out = check_output_dir(args.out, command=args.command)  # before the work
    motions = None
    if args.motions is not None:
        motions = [m.strip() for m in args.motions.split(",") if m.strip()]
    from ..scorecards.run import scorecard  # CasADi, Dask: after the quick checks
    from ..scorecards.variants import read_spec

    variants = read_spec(args.spec)
    system = None
    if args.system is not None:
        from ..system import BimanualSystem

        system = BimanualSystem.from_json(args.system)
    from .sweep import _quiet_dask

    _quiet_dask()
    say(f"scorecard: {len(variants)} models, N = {args.nodes}, {args.workers} workers ...")
    card = scorecard(
        variants, system=system, nodes=args.nodes, workers=args.workers, motions=motions
    )
    from ..scorecards.files import write_scorecard

    paper = card.statuses.get("paper", {}).get("status")
    out = write_result(
        out, paper == "solved", lambda f: write_scorecard(card, f), command=args.command
    )
    counts = card.holds_count()
    total = len(card.rows) // max(len(card.variants), 1)
    for variant in card.variants:
        state = card.statuses[variant.name]
        note = (
            f" ({state['status']}: {state['message'][:100]})" if state["status"] != "solved" else ""
        )
        print(f"{variant.name:<20} {counts[variant.name]:>2}/{total} findings hold{note}")
    print(f"{card.elapsed_s:.1f} s; table {out}/scorecard.csv, figure {out}/scorecard.png")
    return EXIT_OK


def add_parser(subparsers) -> argparse.ArgumentParser:
    parser = add_command(
        subparsers,
        "scorecard",
        cmd_scorecard,
        "solve model variants over the twelve motions (Dask) and hold them against the paper",
    )
    parser.add_argument(
        "spec",
        metavar="SPEC.toml",
        nargs="?",
        help="models to score, a [models.NAME] table each (default: models/scorecard.toml)",
    )
    parser.add_argument("--out", metavar="DIR", required=True, help="results folder")
    parser.add_argument(
        "--nodes",
        type=NODES,
        default=50,
        metavar="N",
        help="shooting intervals of every solve (default 50)",
    )
    parser.add_argument(
        "--workers",
        type=WORKERS,
        default=2,
        metavar="W",
        help="local Dask worker processes (default 2)",
    )
    parser.add_argument(
        "--motions",
        metavar="LIST",
        help="a comma-separated subset of the twelve motions (e.g. 1-3,2-3)",
    )
    parser.add_argument(
        "--system",
        metavar="FILE",
        help="system.json every model starts from (default: the shipped one)",
    )
    return parser
