"""A session analysed: every trial, then groups per (subject, motion), the paper's tables.

Everything that averages (mean paths, normalised profiles and their SD bands, means and SDs of
the per-trial measures) is computed within one group of one subject and one motion, so never
across trials whose significant components differ. A group of one trial has SD ``None``.

Tables:

- ``table``: one row per trial, the columns of `TrialResult.row` (``subject`` and ``motion``
  among them);
- ``by_motion_table``: one row per (subject, motion): ``n`` and the mean, SD of duration,
  peak interaction force, signed radius of curvature, normalised peak velocity and maximum
  path deviation;
- ``table1``: the paper's Table 1, a row per motion and for each subject the mean signed radius
  of curvature [m] (counter-clockwise positive), its SD and the number of trials with a radius
  (straight paths have none), and ``signs``: the sign of each subject's mean in subject order
  (``+``, ``-``, ``0`` for straight, ``.`` where the subject has no trial of the motion) and
  ``signs_agree`` (every subject with a mean has the same sign).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..json_text import json_text
from .analysis import (
    AnalysisOptions,
    AnalysisResult,
    TrialResult,
    analyze_trial,
    copy_manipulanda,
    mean_sd,
    options_dict,
)
from .session import Session, check_motion
from .trials import Trial, Trials

SESSION_FIGURE_KINDS = {
    "paths": ("trials and mean path per subject", "Figs. 4-7"),
    "velocity": ("normalised velocity profiles ± SD", "Fig. 11b"),
    "forces": ("interaction force and palm normal forces", "Figs. 8-10, 12"),
}
"""The figures of a session, per motion: kind -> (what it shows, the paper's figures)."""
FIGURES_FOLDER = "figures"
TABLE1_ORDER = ("2-3", "3-2", "4-1", "1-4")  # the motions of the paper's Table 1 first
MEASURES = {
    "duration_s": "duration_s",
    "fint_peak_N": "fint_peak_N",
    "radius_of_curvature_m": "radius_of_curvature_m",
    "normalized_peak_velocity": "normalized_peak_velocity",
    "path_deviation_max_m": "path_deviation_max_m",
}


def motion_order(motions) -> list[str]:
    """The paper's Table 1 motions first, then the others in numeric order."""
    motions = set(motions)
    first = [m for m in TABLE1_ORDER if m in motions]
    rest = sorted(
        motions - set(first),
        key=lambda m: [(0, int(p), "") if p.isdigit() else (1, 0, p) for p in m.split("-")],
    )
    return first + rest


def _sign(value: float | None, count: int) -> str:
    if count == 0:
        return "."
    if value is None:
        return "0"
    return "+" if value > 0 else "-"


@dataclass
class SessionResult:
    """Per-trial results of a session, grouped by subject and motion.

    Attributes:
        groups: ``{(subject, motion): AnalysisResult}``, each of one subject and one motion.
        rejected: what was not analysed, with ``file``, ``reason`` and ``error``.
        options: the pipeline's options.
        tolerance: the motion-detection tolerance used by `load_session`.
    """

    groups: dict[tuple[str, str], AnalysisResult]
    rejected: list[dict[str, str]]
    options: AnalysisOptions
    tolerance: dict[str, float]

    @property
    def subjects(self) -> list[str]:
        return sorted({subject for subject, _ in self.groups})

    @property
    def motions(self) -> list[str]:
        return motion_order(motion for _, motion in self.groups)

    @property
    def trials(self) -> list[TrialResult]:
        return [trial for group in self.groups.values() for trial in group.trials]

    @property
    def table(self) -> list[dict[str, Any]]:
        """One row per trial (``trials.csv``)."""
        return [trial.row() for trial in self.trials]

    @property
    def by_motion(self) -> dict[tuple[str, str], AnalysisResult]:
        """``{(subject, motion): AnalysisResult}``: mean path, ``sd_path``,
        ``normalized_velocity`` and ``force_profiles()`` (mean, SD) and ``summary()``."""
        return self.groups

    @property
    def by_motion_table(self) -> list[dict[str, Any]]:
        """A row per (subject, motion): n, and the mean and SD of each measure."""
        rows = []
        for motion in self.motions:
            for subject in self.subjects:
                group = self.groups.get((subject, motion))
                if group is None:
                    continue
                row: dict[str, Any] = {
                    "subject": subject,
                    "motion": motion,
                    "n": len(group.trials),
                    "significant": "+".join(group.trials[0].significant),
                }
                for key in MEASURES:
                    stats = mean_sd([r[key] for r in group.table])
                    row[f"{key}_mean"], row[f"{key}_sd"] = stats["mean"], stats["sd"]
                rows.append(row)
        return rows

    @property
    def table1(self) -> list[dict[str, Any]]:
        """The paper's Table 1: per motion, ``{subject: {"mean", "sd", "n"}}`` of the signed
        radius of curvature [m], ``signs`` and ``signs_agree`` (see the module docstring)."""
        rows = []
        for motion in self.motions:
            row: dict[str, Any] = {"motion": motion}
            signs = []
            for subject in self.subjects:
                group = self.groups.get((subject, motion))
                radii = [r.radius_of_curvature for r in group.trials] if group else []
                stats = mean_sd(radii)
                row[subject] = stats
                signs.append(_sign(stats["mean"], len(radii)))
            row["signs"] = " ".join(signs)
            present = [s for s in signs if s in "+-0"]
            row["signs_agree"] = bool(present) and len(set(present)) == 1
            rows.append(row)
        return rows

    def table1_rows(self) -> list[dict[str, Any]]:
        """`table1` flattened to the columns of ``table1.csv``: ``motion``, then per subject
        ``<S>_mean_m``, ``<S>_sd_m``, ``<S>_n``, then ``signs``, ``signs_agree``."""
        rows = []
        for row in self.table1:
            flat: dict[str, Any] = {"motion": row["motion"]}
            for subject in self.subjects:
                cell = row[subject]
                flat[f"{subject}_mean_m"] = cell["mean"]
                flat[f"{subject}_sd_m"] = cell["sd"]
                flat[f"{subject}_n"] = cell["n"]
            flat["signs"], flat["signs_agree"] = row["signs"], row["signs_agree"]
            rows.append(flat)
        return rows

    def summary(self) -> dict[str, Any]:
        """Everything of ``summary.json`` (NaN written as ``null``)."""
        options = options_dict(self.options)
        summary: dict[str, Any] = {
            "trials": len(self.trials),
            "subjects": self.subjects,
            "motions": self.motions,
            "groups": len(self.groups),
            "rejected": self.rejected,
            "unmatched": [r for r in self.rejected if r.get("reason") == "unmatched"],
            "motion_tolerance": self.tolerance,
            "by_motion": self.by_motion_table,
            "table1": self.table1,
            "options": options,
        }
        if len(self.groups) == 1:  # one subject and one motion: the group's own measures
            group = next(iter(self.groups.values()))
            summary["motion"] = group.motion
            for key in MEASURES:
                summary[key] = mean_sd([r[key] for r in group.table])
        return summary

    def save(self, out_dir: str | Path) -> Path:
        """``trials.csv``/``.json``, ``by_motion.csv``/``.json``, ``table1.csv``/``.json``,
        ``summary.json`` (whose ``figures`` lists the session's figures, `figure_index`) and the
        manipulandum URDF(s). The figures themselves (``figures/`` with ``figures/index.md``):
        `bimanual.figures.save`, `bimanual.experiment.figures.plot_session`."""
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        for name, rows in (
            ("trials", self.table),
            ("by_motion", self.by_motion_table),
            ("table1", self.table1_rows()),
        ):
            write_csv(out_dir / f"{name}.csv", rows)
            (out_dir / f"{name}.json").write_text(
                json_text(self.table1 if name == "table1" else rows)
            )
        summary = self.summary()
        summary["figures"] = self.figure_index()
        summary["manipulandum_urdf"] = copy_manipulanda(self.trials, out_dir)
        (out_dir / "summary.json").write_text(json_text(summary))
        return out_dir

    def figure_index(self, folder: str = FIGURES_FOLDER) -> list[dict[str, str]]:
        """The figures of this session, one per motion and kind of `SESSION_FIGURE_KINDS`:
        ``{"file": "figures/paths-2-3.png", "motion", "shows", "paper"}``."""
        return [
            {
                "file": f"{folder}/{kind}-{motion}.png",
                "motion": motion,
                "shows": shows,
                "paper": paper,
            }
            for motion in self.motions
            for kind, (shows, paper) in SESSION_FIGURE_KINDS.items()
        ]

    def __bool__(self) -> bool:
        return bool(self.groups)


def write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    """Rows as CSV, ``None`` as an empty field."""
    columns = list(rows[0]) if rows else []
    with path.open("w", newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=columns)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: ("" if v is None else v) for k, v in row.items()})


def analyze_session(
    session: Session, motion: str | None = None, options: AnalysisOptions | None = None
) -> SessionResult:
    """Analyse every trial of ``session`` with its own motion (or ``motion`` for all) and group
    the results by subject and motion; trials that fail go to ``rejected`` with the reason.
    The motions refer to ``options.targets``, else to the session's target set."""
    options = options or AnalysisOptions()
    if options.targets is None:
        options = replace(options, targets=session.targets)
    rejected = list(session.rejected)
    grouped: dict[tuple[str, str], list[TrialResult]] = {}
    for trial in session:
        try:
            result = analyze_trial(trial, motion or trial.motion, options)
        except (InputError, ValueError, ArithmeticError) as error:
            rejected.append(
                {
                    "file": trial.file,
                    "subject": trial.subject,
                    "reason": "analysis",
                    "error": str(error),
                }
            )
            continue
        grouped.setdefault((result.subject, result.motion), []).append(result)
    groups = {}
    for motion_name in motion_order(m for _, m in grouped):
        for subject in sorted(s for s, m in grouped if m == motion_name):
            trials = sorted(grouped[(subject, motion_name)], key=lambda r: r.file)
            groups[(subject, motion_name)] = AnalysisResult(trials, [], motion_name, options)
    return SessionResult(groups, rejected, options, dict(session.tolerance))


def analyze(
    trials: Trials | list[Trial],
    motion: str | None = None,
    options: AnalysisOptions | None = None,
    **option_values: Any,
):
    """Analyse a batch of trials of one motion (``"A-B"`` between targets, or ``None``), or a
    whole session.

    A `Session` (from `load_session`) gives a `SessionResult`: every trial with its own motion,
    grouped by subject and motion. Other trials give an `AnalysisResult`. Trials that cannot be
    analysed are listed in ``rejected`` with the reason; the others are still analysed. Keyword
    arguments set fields of `AnalysisOptions`, in place of ``options``.

    Examples:
        >>> import bimanual as bm
        >>> result = bm.experiment.analyze(bm.experiment.load_trials("session/S1/*.csv"), "1-3")
        >>> len(result.trials), result.rejected
        (3, [])
        >>> session = bm.experiment.analyze(bm.experiment.load_session("session"))
        >>> type(session).__name__
        'SessionResult'
    """
    if options is not None and option_values:
        raise InputError(
            f"give options=AnalysisOptions(...) or the options {', '.join(option_values)} "
            "as keywords, not both"
        )
    unknown = sorted(set(option_values) - set(AnalysisOptions.__dataclass_fields__))
    if unknown:
        raise InputError(f"unknown analysis option(s) {', '.join(unknown)}")
    options = options or AnalysisOptions(**option_values)
    if motion is not None:
        motion = check_motion(motion, options.targets or getattr(trials, "targets", None))
    if isinstance(trials, Session):
        return analyze_session(trials, motion, options)
    rejected = list(getattr(trials, "rejected", []))
    results = []
    for trial in trials:
        try:
            results.append(analyze_trial(trial, motion, options))
        except InputError as error:  # TrialError included; anything else is a bug, not the data
            rejected.append({"file": trial.file, "error": str(error)})
    return AnalysisResult(results, rejected, motion, options)


__all__ = ["SessionResult", "analyze", "analyze_session", "motion_order"]
