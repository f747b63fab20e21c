"""``--targets FILE``: a lab's own target set (the format of ``models/targets.toml``), shared by
the commands whose motions ``A-B`` name targets (``solve``, ``simulate-trials``, ``analyze``,
``compare``, ``predict``, ``identify``)."""

from __future__ import annotations

import argparse


def add_targets_option(parser) -> None:
    """``--targets FILE`` on ``parser`` (a parser or an argument group)."""
    parser.add_argument(
        "--targets",
        metavar="FILE",
        help="target set TOML (the format of models/targets.toml), or the targets.json of a "
        "solve or compare folder, that motions A-B refer to and are detected against (default: the "
        "shipped targets 1-4)",
    )


def targets_from_args(args: argparse.Namespace):
    """The `bimanual.targets.TargetSet` of ``--targets``, or ``None`` (the shipped set); a bad
    file is an `InputError` naming it."""
    path = getattr(args, "targets", None)
    if path is None:
        return None
    from ..targets import resolve_targets

    return resolve_targets(path)


def write_target_record(folder, targets) -> None:
    """``folder / "targets.json"``: the set a run's motion was named in (`TargetSet.to_json`:
    ``targets``, or the shipped set when ``None``), which ``--targets`` and `bm.plot` read back."""
    from ..json_text import json_text
    from ..targets import resolve_targets

    (folder / "targets.json").write_text(json_text(resolve_targets(targets).to_json()))
