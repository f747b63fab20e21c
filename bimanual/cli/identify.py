"""``bimanual identify``: identify the weights of a cost mix from recorded trials."""

from __future__ import annotations

import argparse
import time

from ..output import check_output_dir
from .arguments import add_command, add_system_options, system_from_args
from .fit_options import add_fit_options, analysed_trials, analysis_record, fint_mode
from .report import EXIT_OK, say, write_result
from .target_options import targets_from_args
from .types import BOOTSTRAP, RESOLUTION, SEED


def cmd_identify(args: argparse.Namespace) -> int:
    """Identify the weights of a cost mix from recorded trials."""
    from ..figures import save
    from ..identification import identify

    out = check_output_dir(
        args.out, command=args.command
    )  # before the work: a bad folder wastes no solve
    system = system_from_args(args)
    terms = [t.strip() for t in args.terms.split(",") if t.strip()]
    targets = targets_from_args(args)
    result = analysed_trials(args.files, args.motion, args.cutoff, True, targets)
    started = time.perf_counter()

    def progress(done: int, total: int, what: str) -> None:
        say(f"  [{done}/{total}] {what} ({time.perf_counter() - started:.0f} s)")

    identification = identify(
        system,
        result.trials,
        terms=terms,
        fint=fint_mode(args.fint),
        nodes=args.nodes,
        resolution=args.resolution,
        bootstrap=args.bootstrap,
        seed=args.seed,
        progress=progress,
        warm_start=not args.no_warm_start,
        compile=False if args.no_compile else "auto",
    )
    identification.options["analysis"] = analysis_record(args.cutoff, targets)
    solved = not identification.identifiability.get("failed_solves")
    out = write_result(
        out,
        solved,
        lambda folder: save(identification, folder),
        command=args.command,
    )
    weights = ", ".join(f"{k} {v:.3f}" for k, v in identification.weights.items())
    print(f"weights: {weights}")
    for term, (low, high) in identification.ci95.items():
        print(f"  95 % CI {term}: [{low:.3f}, {high:.3f}]")
    print(f"fit error {identification.fit_error:.4g}, leave-one-out {identification.loo_error:.4g}")
    print(identification.identifiability["message"])
    print(f"files in {out}/ ({identification.time_s:.1f} s)")
    return EXIT_OK


def add_parser(subparsers) -> argparse.ArgumentParser:
    ident = add_command(
        subparsers,
        "identify",
        cmd_identify,
        "identify the weights of a cost mix from recorded trials",
    )
    ident.add_argument("files", nargs="+", metavar="FILES", help="trial CSV files or glob patterns")
    ident.add_argument(
        "--terms",
        default="torque_change,min_jerk",
        help="cost terms to mix (default torque_change,min_jerk)",
    )
    ident.add_argument(
        "--no-warm-start",
        action="store_true",
        help="solve every weight of the grid from the quintic guess, not from its nearest "
        "solved neighbour (the same optima, more iterations)",
    )
    ident.add_argument(
        "--resolution",
        type=RESOLUTION,
        default=None,
        help="grid steps per weight (default by terms)",
    )
    ident.add_argument(
        "--bootstrap",
        type=BOOTSTRAP,
        default=200,
        help="bootstrap resamples of the trials (default 200)",
    )
    ident.add_argument("--seed", type=SEED, default=0, help="seed of the bootstrap")
    add_fit_options(ident)
    add_system_options(ident, spatial=False)
    return ident
