"""Output of the command line: exit statuses, progress lines, human-readable text and JSON."""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..json_text import json_text
from ..output import destination, replace_dir, write_text

EXIT_OK, EXIT_INPUT, EXIT_PROBLEM, EXIT_INTERRUPTED = 0, 2, 3, 130
EXIT_FAILURE = 1  # the toolkit failed (the figures' process): one line, nothing written


def say(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def write_json(path: str | Path | None, data: dict[str, Any]) -> None:
    """The summary as JSON to ``path`` (``-``: standard output), NaN written as null."""
    if not path:
        return
    text = json_text(data)
    if str(path) == "-":
        sys.stdout.write(text)
        sys.stdout.flush()
    else:
        write_text(path, text)


def write_result(
    out: Path, succeeded: bool, write: Callable[[Path], Any], command: str | None = None
) -> Path:
    """Write a run's result folder with ``write(folder)``, atomically (`replace_dir`); returns
    where it went.

    A run that did not succeed never replaces an earlier result that did: it goes beside it
    (`bimanual.output.destination`, ``<out>.failed``), and a line on standard error says so.
    """
    target = destination(out, succeeded, command=command)
    with replace_dir(target, succeeded=succeeded, command=command) as folder:
        write(folder)
    if target != out:
        say(
            f"bimanual: {out}/ holds an earlier result that succeeded, kept as it was; "
            f"this run's files are in {target}/"
        )
    return target


def report(args: argparse.Namespace, text: str) -> None:
    """Human-readable output: standard output, or standard error when ``--json -`` owns stdout."""
    if getattr(args, "json", None) == "-":
        say(text)
    else:
        print(text)


def number(value: float | None, spec: str) -> str:
    """``value`` formatted, or ``-`` where there is none (no instant solved, say)."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return format(value, spec)


def report_infeasible(distribution) -> int:
    """Exit 0 if every instant is solved; else say which instants failed and why, exit 3."""
    bad = distribution.infeasible_instants
    if not bad:
        return EXIT_OK
    total = len(distribution.t)
    friction = [item for item in bad if item["cause"] == "friction"]
    if friction:
        worst = max(friction, key=lambda item: item["missing_margin_N"])
        say(
            f"bimanual: friction constraint: {len(friction)} of {total} instants infeasible "
            f"(first at t = {friction[0]['t']:.3f} s; largest missing margin "
            f"{worst['missing_margin_N']:.3g} N at t = {worst['t']:.3f} s)"
        )
    for cause in sorted({item["cause"] for item in bad} - {"friction"}):
        times = [item["t"] for item in bad if item["cause"] == cause]
        say(
            f"bimanual: {len(times)} of {total} instants not solved: {cause} "
            f"(first at t = {times[0]:.3f} s)"
        )
    return EXIT_PROBLEM
