"""``bimanual scorecard [SPEC.toml] --out DIR``: model variants held against the paper's
findings (`bimanual.scorecards`)."""

from __future__ import annotations

import argparse

from ..errors import InputError
from ..output import check_output_dir
from .arguments import add_command
from .report import EXIT_OK, say, write_result
from .types import NODES, WORKERS, integer

EVALUATIONS = integer(0, 100)


def cmd_scorecard(args: argparse.Namespace) -> int:
    """Run the scorecard and write its folder; exit 0 when it ran (a variant that is refused
    or fails is a row of the table, not an error of the command)."""
    out = check_output_dir(args.out, command=args.command)  # before the work
    motions = None
    if args.motions is not None:
        motions = [m.strip() for m in args.motions.split(",") if m.strip()]
    if args.fit is not None:
        return _fit(args, out)
    for flag, value in (("--fit-models", args.fit_models), ("--evaluations", args.evaluations)):
        if value is not None:
            raise InputError(f"{flag} goes with --fit")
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
        variants,
        system=system,
        nodes=args.nodes,
        workers=args.workers,
        motions=motions,
        warm_start=not args.no_warm_start,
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


def _fit(args: argparse.Namespace, out) -> int:
    """``--fit``: each model's grid and local search (`bimanual.scorecards.fit`), written as
    ``fit.json`` and ``fit.csv`` (one row per evaluated point)."""
    if args.spec is not None:
        raise InputError("give a scorecard SPEC.toml or --fit FIT.toml, not both")
    if args.motions is not None or args.system is not None:
        raise InputError(
            "--fit scores the twelve motions of the shipped system: no --motions, --system"
        )
    from ..scorecards.fit import fit_scorecard, read_fit_spec
    from .sweep import _quiet_dask

    spec = read_fit_spec(None if args.fit == "" else args.fit)
    models = None
    if args.fit_models is not None:
        models = [m.strip() for m in args.fit_models.split(",") if m.strip()]
    _quiet_dask()
    say(f"fit: {len(models or spec)} models, N = {args.nodes}, {args.workers} workers ...")
    evaluations = 6 if args.evaluations is None else args.evaluations
    fits = fit_scorecard(
        spec,
        nodes=args.nodes,
        workers=args.workers,
        evaluations=evaluations,
        models=models,
        warm_start=not args.no_warm_start,
    )
    out = write_result(out, True, lambda f: _write_fit(fits, args, f), command=args.command)
    for model, fit in fits.items():
        best = fit.best
        print(
            f"{model:<12} best {best.parameters}: {best.holds} findings hold, "
            f"radius error {best.radius_error_m:.3g} m ({len(fit.grid)} grid, "
            f"{len(fit.searched)} searched): {', '.join(best.holding)}"
        )
    return EXIT_OK


def _write_fit(fits, args: argparse.Namespace, folder) -> None:
    import csv
    from pathlib import Path

    from ..json_text import json_text

    folder = Path(folder)
    description = {
        "nodes": args.nodes,
        "evaluations": 6 if args.evaluations is None else args.evaluations,
        "fits": {model: fit.to_dict() for model, fit in fits.items()},
    }
    (folder / "fit.json").write_text(json_text(description))
    with open(folder / "fit.csv", "w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(
            [
                "model",
                "stage",
                "parameters",
                "holds",
                "radius_error_m",
                "score",
                "status",
                "holding",
            ]
        )
        for model, fit in fits.items():
            for stage, points in (("grid", fit.grid), ("search", fit.searched)):
                for p in points:
                    text = ";".join(f"{k}={v}" for k, v in p.parameters.items())
                    writer.writerow(
                        [
                            model,
                            stage,
                            text,
                            p.holds,
                            f"{p.radius_error_m:.6g}",
                            f"{p.score:.6g}",
                            p.status,
                            ";".join(p.holding),
                        ]
                    )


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
    parser.add_argument(
        "--no-warm-start",
        action="store_true",
        help="solve every job from the model's own guess, not the heavy handle's free-grip "
        "jobs from the light handle's (the same optima, more iterations)",
    )
    parser.add_argument(
        "--fit",
        metavar="FIT.toml",
        nargs="?",
        const="",
        help="fit each model's parameters to the findings instead: a grid, then a local "
        "search (default grids: models/scorecard_fit.toml)",
    )
    parser.add_argument(
        "--fit-models", metavar="LIST", help="--fit: a comma-separated subset of its models"
    )
    parser.add_argument(
        "--evaluations",
        type=EVALUATIONS,
        metavar="K",
        help="--fit: scorecards of the local search per model (default 6; 0: the grid only)",
    )
    return parser
