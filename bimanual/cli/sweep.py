"""``bimanual sweep SPEC.toml --out DIR``: a grid of cases on Dask (`bimanual.sweeps`), a row per case."""

from __future__ import annotations

import argparse
import logging
import sys
from collections import Counter
from pathlib import Path

from ..errors import InputError
from .arguments import add_command


def cmd_sweep(args: argparse.Namespace) -> int:
    """Run the sweep; exit 0 when every case has a row (whatever its status)."""
    from ..sweeps.run import sweep
    from ..sweeps.spec import SweepSpec

    if args.scheduler is None and args.workers < 1:
        raise InputError(f"--workers must be a positive integer, got {args.workers}")
    _quiet_dask()
    spec = SweepSpec.from_toml(args.spec)
    try:
        table = sweep(
            None,
            spec,
            out=args.out,
            client=args.scheduler,
            workers=args.workers,
            save_cases=args.save_cases,
            progress=sys.stderr.isatty() or args.verbose,
        )
    except KeyboardInterrupt:
        print(
            f"bimanual: interrupted; finished cases are in {args.out}/, re-run to resume",
            file=sys.stderr,
        )
        return 130
    counts = Counter(table["status"])
    listed = ", ".join(f"{n} {status}" for status, n in sorted(counts.items()))
    stored = sorted(p.name for p in Path(args.out).glob("results.*"))[0]
    compiled = int(table["compiled"].fillna(False).astype(bool).sum()) if "compiled" in table else 0
    print(f"{len(table)} cases ({listed}), {compiled} ran compiled; table {args.out}/{stored}")
    return 0


def _quiet_dask() -> None:
    """Keep Dask's INFO lines (scheduler, nanny, worker addresses) off the terminal."""
    import distributed  # noqa: F401 - configures its loggers on import

    for name in list(logging.root.manager.loggerDict):
        if name.split(".")[0] in ("distributed", "tornado", "bokeh", "asyncio"):
            logging.getLogger(name).setLevel(logging.ERROR)


def add_parser(subparsers) -> argparse.ArgumentParser:
    sweep = add_command(
        subparsers, "sweep", cmd_sweep, "solve a grid of cases on Dask, a row per case"
    )
    sweep.add_argument("spec", metavar="SPEC.toml", help="sweep spec (see docs: Sweeps)")
    sweep.add_argument(
        "--out", metavar="DIR", required=True, help="results folder (re-run to resume)"
    )
    sweep.add_argument(
        "--scheduler", metavar="ADDRESS", help="existing Dask scheduler, tcp://HOST:PORT"
    )
    sweep.add_argument(
        "--workers", type=int, default=2, metavar="N", help="local worker processes (default 2)"
    )
    sweep.add_argument(
        "--save-cases", action="store_true", help="also write DIR/cases/<case>/ per solved case"
    )
    return sweep
