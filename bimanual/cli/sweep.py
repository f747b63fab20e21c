"""``bimanual sweep SPEC.toml --out DIR``: a grid of cases on Dask (`bimanual.sweeps`), a row per case."""

from __future__ import annotations

import argparse
import logging
import sys
from collections import Counter
from pathlib import Path

from .arguments import add_command
from .report import EXIT_OK
from .types import WORKERS


def cmd_sweep(args: argparse.Namespace) -> int:
    """Run the sweep; exit 0 when every case has a row (whatever its status).

    Before any work: ``--out`` (`check_sweep_dir`), with ``--scheduler`` the scheduler
    (`check_scheduler`), the spec (its fields and size). Ctrl-C ends with one line saying where
    the finished cases are, exit 130 (the common handler of `bimanual.cli.main`).
    """
    from ..sweeps.cluster import check_scheduler
    from ..sweeps.folder import check_sweep_dir

    check_sweep_dir(args.out)
    if args.scheduler is not None:
        check_scheduler(args.scheduler)
    from ..sweeps.spec import SweepSpec  # CasADi: after the quick checks

    spec = SweepSpec.from_toml(args.spec)
    from ..sweeps.run import sweep

    _quiet_dask()
    try:
        table = sweep(
            None,
            spec,
            out=args.out,
            client=args.scheduler,
            workers=args.workers,
            save_cases=args.save_cases,
            progress=sys.stderr.isatty() or args.verbose,
            warm_start=not args.no_warm_start,
        )
    except KeyboardInterrupt:
        _quiet_dask(logging.CRITICAL + 1)  # the rest of Dask's shutdown, at exit, without a word
        raise KeyboardInterrupt(
            f"interrupted; finished cases are in {args.out}/, re-run to resume"
        ) from None
    counts = Counter(table["status"])
    listed = ", ".join(f"{n} {status}" for status, n in sorted(counts.items()))
    stored = sorted(p.name for p in Path(args.out).glob("results.*"))[0]
    compiled = int(table["compiled"].fillna(False).astype(bool).sum()) if "compiled" in table else 0
    print(f"{len(table)} cases ({listed}), {compiled} ran compiled; table {args.out}/{stored}")
    return EXIT_OK


def _quiet_dask(level: int = logging.ERROR) -> None:
    """Keep Dask's INFO lines (scheduler, nanny, worker addresses) off the terminal, and the
    event loops' "Exception in callback" reports altogether: they come from the loop's own
    callbacks when a Ctrl-C or a closing cluster cancels them (the sweep's errors reach it as
    exceptions of its futures, and go to its table)."""
    import distributed  # noqa: F401 - configures its loggers on import

    for name in list(logging.root.manager.loggerDict):
        if name.split(".")[0] in ("distributed", "bokeh"):
            logging.getLogger(name).setLevel(level)
    for name in ("tornado", "asyncio"):  # parents: their children, made later, inherit it
        logging.getLogger(name).setLevel(logging.CRITICAL + 1)


def add_parser(subparsers) -> argparse.ArgumentParser:
    sweep = add_command(
        subparsers, "sweep", cmd_sweep, "solve a grid of cases on Dask, a row per case"
    )
    sweep.add_argument("spec", metavar="SPEC.toml", help="sweep spec (see docs: Sweeps)")
    sweep.add_argument(
        "--out",
        metavar="DIR",
        required=True,
        help="results folder (re-run to resume; one sweep at a time: a second is refused)",
    )
    sweep.add_argument(
        "--scheduler", metavar="ADDRESS", help="existing Dask scheduler, tcp://HOST:PORT"
    )
    sweep.add_argument(
        "--workers", type=WORKERS, default=2, metavar="N", help="local worker processes (default 2)"
    )
    sweep.add_argument(
        "--save-cases", action="store_true", help="also write DIR/cases/<case>/ per solved case"
    )
    sweep.add_argument(
        "--no-warm-start",
        action="store_true",
        help="solve every case from the model's own guess, not from the nearest solved case of "
        "its motion (the same optima, more iterations)",
    )
    return sweep
