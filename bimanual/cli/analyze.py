"""``bimanual analyze``: analyse recorded trials as in the paper (a session of subjects and motions)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..output import check_output_dir, check_output_file
from .arguments import add_command, add_json_option
from .report import EXIT_OK, report, say, write_json, write_result
from .target_options import add_targets_option, targets_from_args
from .types import CUTOFF, TOLERANCE

PRINTED_TRIAL_ROWS = 40  # a longer per-trial table is only written to trials.csv


def cmd_analyze(args: argparse.Namespace) -> int:
    """Analyse recorded trials as in the paper: a session of subjects and motions."""
    from ..experiment import AnalysisOptions, analyze, load_session
    from ..figures import save
    from ..handle import Handle

    out = check_output_dir(
        args.out
        if args.out is not None
        else Path("results") / f"analysis-{args.motion or 'session'}",
        command=args.command,
    )
    json_path = check_output_file(args.json)  # checked before the work, as the folder
    targets = targets_from_args(args)
    session = load_session(
        *args.files,
        subject_from=args.subject_from,
        subject_pattern=args.subject_pattern,
        motion=args.motion,
        manifest=args.manifest,
        targets=targets,
        markers=args.markers,
        **({"tolerance_m": args.motion_tolerance} if args.motion_tolerance else {}),
    )
    handle = Handle.named(args.handle)
    options = AnalysisOptions(
        cutoff_hz=args.cutoff, zero_phase=not args.causal, handle=handle, targets=targets
    )
    result = analyze(session, options=options)
    force_subjects = args.force_subjects.split(",") if args.force_subjects else None
    out = write_result(  # an analysis replaces an earlier one whole, or not at all
        out,
        bool(result.trials),
        lambda folder: save(result, folder, force_subjects=force_subjects),
        command=args.command,
    )
    summary = json.loads((out / "summary.json").read_text())
    tolerance = summary["motion_tolerance"]
    report(
        args,
        f"{summary['trials']} trials analysed in {summary['groups']} groups "
        f"({len(summary['subjects'])} subjects, {len(summary['motions'])} motions), "
        f"{len(summary['rejected'])} rejected "
        f"({len(summary['unmatched'])} matching no motion within "
        f"{tolerance['position_m']:g} m / {tolerance['orientation_rad']:g} rad)",
    )
    if result.trials:
        table = result.table
        columns = [c for c in table[0] if c != "file"]
        if len(table) <= PRINTED_TRIAL_ROWS:
            report(args, "\nTrials\n" + _text_table(table, columns))
        else:
            report(args, f"\nTrials: {len(table)} rows in {out / 'trials.csv'}")
        compact = [
            {
                "subject": row["subject"],
                "motion": row["motion"],
                "n": row["n"],
                "duration_s": _mean_sd_text(row, "duration_s", ".3f"),
                "fint_peak_N": _mean_sd_text(row, "fint_peak_N", ".2f"),
                "radius_m": _mean_sd_text(row, "radius_of_curvature_m", "+.3f"),
            }
            for row in summary["by_motion"]
        ]
        report(args, "\nPer subject and motion: mean (SD); all columns in by_motion.csv")
        report(args, _text_table(compact))
        report(args, "\nTable 1: signed radius of curvature (counter-clockwise positive)")
        report(args, _table1_text(result))
    for item in summary["rejected"]:
        say(f"  rejected ({item['reason']}) {item['error']}")
    report(args, f"\nfiles in {out}/ (figures listed in {out / 'figures' / 'index.md'})")
    write_json(json_path, summary)
    if not result.trials:
        shown = ", ".join(args.files) if len(args.files) <= 3 else f"{len(args.files)} inputs"
        raise InputError(
            f"{shown}: no trial could be analysed ({len(summary['rejected'])} rejected, "
            f"listed above and in {out / 'summary.json'})"
        )
    return EXIT_OK


def _text_table(rows: list[dict[str, Any]], columns: list[str] | None = None) -> str:
    """Rows as aligned text columns; numbers to 4 significant digits, ``None`` as ``-``."""
    if not rows:
        return "(none)"
    columns = columns or list(rows[0])

    def cell(value: Any) -> str:
        if value is None:
            return "-"
        if isinstance(value, float):
            return format(value, ".4g")
        return str(value)

    body = [[cell(row.get(c)) for c in columns] for row in rows]
    widths = [max(len(c), *(len(line[k]) for line in body)) for k, c in enumerate(columns)]
    lines = ["  ".join(c.ljust(w) for c, w in zip(columns, widths))]
    lines += ["  ".join(v.ljust(w) for v, w in zip(line, widths)) for line in body]
    return "\n".join(lines)


def _mean_sd_text(row: dict[str, Any], key: str, spec: str) -> str:
    mean, sd = row[f"{key}_mean"], row[f"{key}_sd"]
    if mean is None:
        return "-"
    return f"{mean:{spec}} ({'-' if sd is None else format(sd, spec.lstrip('+'))})"


def _table1_text(result) -> str:
    rows = []
    for row in result.table1:
        line: dict[str, Any] = {"motion": row["motion"].replace("-", "->")}
        for subject in result.subjects:
            cell = row[subject]
            if cell["mean"] is None:
                line[subject] = "-" if cell["n"] == 0 else "straight"
            else:
                sd = "-" if cell["sd"] is None else f"{cell['sd']:.3f}"
                line[subject] = f"{cell['mean']:+.3f} m (SD {sd}, n {cell['n']})"
        line["signs"] = row["signs"] + (" agree" if row["signs_agree"] else " differ")
        rows.append(line)
    return _text_table(rows)


def add_parser(subparsers) -> argparse.ArgumentParser:
    analyze = add_command(
        subparsers,
        "analyze",
        cmd_analyze,
        "analyse recorded trials as in the paper (section 2): a session of subjects and motions",
    )
    analyze.add_argument(
        "files",
        nargs="+",
        metavar="DIR_OR_FILES",
        help="session folders (one folder per subject), trial files (.csv, or .c3d with "
        "--markers) or glob patterns",
    )
    analyze.add_argument(
        "--markers",
        metavar="MAP.toml",
        help="marker map of the C3D files: [pose] left/right markers, optional [forces] "
        "channels (default: a markers.toml beside each C3D file)",
    )
    add_targets_option(analyze)
    analyze.add_argument(
        "--motion",
        metavar="A-B",
        help="the motion of every trial (default: a motion column, the manifest, or detected "
        "from the start and end poses)",
    )
    analyze.add_argument(
        "--subject-from",
        default="folder",
        choices=("folder", "column", "pattern"),
        help="subject of each trial: its folder (default), its 'subject' column, or "
        "--subject-pattern matched on its path",
    )
    analyze.add_argument(
        "--subject-pattern",
        default=r"(?P<subject>S\d+)",
        metavar="REGEX",
        help="regular expression for --subject-from pattern (group 'subject', else the first "
        "group, else the match; default (?P<subject>S\\d+))",
    )
    analyze.add_argument("--manifest", metavar="FILE", help="CSV with file, subject, motion")
    analyze.add_argument(
        "--motion-tolerance",
        type=TOLERANCE,
        metavar="M",
        help="largest distance of a trial's start or end pose from its target [m] (default 0.04)",
    )
    analyze.add_argument(
        "--force-subjects",
        metavar="S3,S4",
        help="subjects drawn in the force figures (default: all)",
    )
    analyze.add_argument(
        "--handle", default="light", help="handle of models/handles.toml (sensor placement)"
    )
    analyze.add_argument(
        "--cutoff", type=CUTOFF, default=7.5, help="low-pass design cutoff [Hz] (default 7.5)"
    )
    analyze.add_argument(
        "--causal", action="store_true", help="causal filter instead of zero-phase"
    )
    analyze.add_argument(
        "--out", metavar="DIR", help="output folder (default results/analysis-session)"
    )
    add_json_option(analyze)
    return analyze
