"""Options and trial reading shared by ``bimanual predict`` and ``bimanual identify``."""

from __future__ import annotations

import argparse

from ..errors import InputError
from .arguments import end_values
from .target_options import add_targets_option
from .types import CUTOFF, NODES


def add_fit_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--motion", metavar="A-B", help="the motion, for its significant components"
    )
    add_targets_option(parser)
    parser.add_argument(
        "--fint",
        metavar="MODE",
        help="boundary interaction force: measured (default when the trial has force columns), "
        "free (default without), or START,END (either may be free)",
    )
    parser.add_argument(
        "--cutoff",
        type=CUTOFF,
        default=7.5,
        metavar="HZ",
        help="low-pass design cutoff of the trials' analysis [Hz] (default 7.5, the paper's); "
        "the boundary state is measured on the filtered recording",
    )
    parser.add_argument(
        "--nodes", type=NODES, default=100, help="shooting intervals N (default 100)"
    )
    parser.add_argument("--no-compile", action="store_true", help="do not compile the NLP to C")
    parser.add_argument("--out", metavar="DIR", required=True, help="output folder")


def fint_mode(text: str | None):
    if text is None:
        return "auto"
    if text.strip().lower() in ("measured", "free"):
        return text.strip().lower()
    values = end_values(text, "--fint")
    return (values[0], values[-1])


def analysed_trials(
    files: list[str], motion: str | None, cutoff_hz: float, need_all: bool = False, targets=None
):
    """Read and analyse trial files (low-pass at ``cutoff_hz``; motions ``A-B`` between
    ``targets``, a `bimanual.targets.TargetSet` or None: the shipped set); a file that cannot
    be analysed is an input error naming it (every file when ``need_all``, else only when none
    can be)."""
    from ..experiment import analyze, load_trials
    from ..experiment.analysis import AnalysisOptions
    from ..targets import resolve_targets

    if motion is not None:
        resolve_targets(targets).check_motion(motion)
    options = AnalysisOptions(cutoff_hz=cutoff_hz, targets=targets)
    result = analyze(load_trials(*files), motion=motion, options=options)
    if result.rejected and (need_all or not result.trials):
        first = result.rejected[0]
        raise InputError(
            first["error"]
            if first["file"] in first["error"]
            else f"{first['file']}: {first['error']}"
        )
    return result


def analysis_record(cutoff_hz: float, targets) -> dict:
    """What a fit records of its trials' analysis: the cutoff [Hz] and the target set
    (`TargetSet.to_json`; the shipped one when ``targets`` is None)."""
    from ..targets import resolve_targets

    return {"cutoff_hz": cutoff_hz, "targets": resolve_targets(targets).to_json()}
