"""Experiment sessions: the trials of many subjects and motions, each labelled with both.

A session is read from folders, files or glob patterns (``data/S1/*.csv``, ``data/S2/*.csv``,
...), optionally with a manifest. Every trial gets

- a **subject**: its manifest entry's ``subject``, else the name of its folder (the first
  folder below a session folder given as the source, or the file's own folder); or its
  ``subject`` column (``subject_from="column"``; a manifest's ``subject`` counts as a column),
  or the part of its path that a regular expression matches (``subject_from="pattern"``: the
  group named ``subject``, else the first group, else the whole match);
- a **motion** ``"A-B"``: the one given to `load_session` for all trials, else the file's
  ``motion`` column, else the manifest's, else **detected** from the recording: the start and
  end poses (the mean of the first and of the last `REST_SAMPLES` raw samples) are matched to
  the nearest targets of the target set (the shipped one, or ``targets=``); each must lie
  within ``tolerance_m`` of the target's position and ``tolerance_rad`` of its orientation.
  A trial that matches no pair of distinct targets is **unmatched**: it is listed in
  ``rejected`` with the distances, never guessed.

A manifest is a CSV file ``manifest.csv`` (found in a session folder, or given) with a column
``file`` (relative to the manifest's folder) and optional ``subject`` and ``motion`` columns.

Trial files are CSV (`bimanual.experiment.trial_format`) or C3D (`bimanual.experiment.c3d`,
with ``markers=`` or a ``markers.toml`` beside them). Files that cannot be read, unmatched
trials, empty subject folders, sources that match no file and two different files with the
same name in one subject are listed in ``Session.rejected`` (``file``, ``subject`` where
known, ``reason``, ``error``); the rest is kept.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from ..errors import InputError
from ..readers import expand, files_in, read_csv_rows
from ..targets import TargetSet, resolve_targets
from .trials import Manipulandum, Trial, TrialError, Trials, check_c3d_markers, read_trial

SubjectSource = Literal["folder", "column", "pattern"]
SUBJECT_SOURCES = ("folder", "column", "pattern")
DEFAULT_SUBJECT_PATTERN = r"(?P<subject>S\d+)"
MANIFEST = "manifest.csv"
REST_SAMPLES = 10  # raw samples averaged for the start and the end pose (50 ms at 200 Hz)
TOLERANCE_M = 0.04  # below half the closest targets' distance (0.14 m for the shipped set)
TOLERANCE_RAD = 0.25


@dataclass(frozen=True)
class MotionMatch:
    """The motion of a trial detected from its end poses, or why none matches.

    Attributes:
        motion: ``"A-B"``, or ``None`` when unmatched.
        start_target, end_target: the nearest targets of the start and end poses.
        start_error_m, end_error_m: the distances of those poses from the targets' positions.
        reason: why the trial is unmatched (empty when matched).
    """

    motion: str | None
    start_target: str
    end_target: str
    start_error_m: float
    end_error_m: float
    reason: str = ""


def _nearest(pose: np.ndarray, targets: dict[str, tuple[float, ...]]):
    names = list(targets)
    positions = np.array([targets[k][:2] for k in names])
    with np.errstate(over="ignore", invalid="ignore"):  # absurd recordings: inf, not a warning
        distances = np.linalg.norm(positions - pose[:2], axis=1)
    best = int(np.argmin(distances))
    angle = abs(float(pose[2]) - targets[names[best]][2])
    return names[best], float(distances[best]), angle


def detect_motion(
    pose: np.ndarray,
    tolerance_m: float = TOLERANCE_M,
    tolerance_rad: float = TOLERANCE_RAD,
    targets: TargetSet | dict[str, tuple[float, ...]] | str | Path | None = None,
) -> MotionMatch:
    """Match a recorded pose sequence (n x 3, ``[x, y, phi]``) to a motion between targets.

    The start pose is the mean of the first `REST_SAMPLES` samples, the end pose that of the
    last; each is matched to the nearest target of ``targets`` (a `bimanual.targets.TargetSet`,
    a target file, or poses by id; default the shipped set).
    """
    if not (isinstance(targets, dict) and "targets" not in targets):
        targets = resolve_targets(targets).targets
    pose = np.asarray(pose, dtype=float)
    count = min(REST_SAMPLES, len(pose))
    with np.errstate(over="ignore", invalid="ignore"):
        ends = (pose[:count].mean(axis=0), pose[-count:].mean(axis=0))
    (start, d_start, a_start), (end, d_end, a_end) = (_nearest(p, targets) for p in ends)
    problems = []
    for which, target, distance, angle in (
        ("start", start, d_start, a_start),
        ("end", end, d_end, a_end),
    ):
        if distance > tolerance_m:
            problems.append(
                f"its {which} pose is {distance:.3f} m from the nearest target {target} "
                f"(tolerance {tolerance_m:g} m)"
            )
        elif angle > tolerance_rad:
            problems.append(
                f"its {which} orientation is {angle:.3f} rad from target {target}'s "
                f"(tolerance {tolerance_rad:g} rad)"
            )
    if not problems and start == end:
        problems.append(f"it starts and ends at target {start}")
    motion = None if problems else f"{start}-{end}"
    return MotionMatch(motion, start, end, d_start, d_end, "; ".join(problems))


def check_motion(motion: str, targets: TargetSet | str | Path | None = None) -> str:
    """``motion`` if it names two distinct targets (of ``targets``, default the shipped set)
    as ``A-B``; else an `InputError`."""
    return resolve_targets(targets).check_motion(motion)


class Session(Trials):
    """Trials of several subjects and motions (each `Trial` has ``subject`` and ``motion``).

    ``rejected`` lists what could not be used, each with ``file``, ``reason`` (``unreadable``,
    ``unmatched``, ``no subject``, ``bad motion``, ``duplicate``, ``empty folder``, ``no files``,
    ``missing``: listed in a manifest but absent)
    and ``error`` (the message); ``tolerance`` records the motion-detection tolerance and
    ``targets`` the `bimanual.targets.TargetSet` the motions refer to.
    """

    def __init__(self, trials=(), rejected=(), tolerance=None, subject_from="folder", targets=None):
        super().__init__(trials, rejected)
        self.targets = resolve_targets(targets)
        self.tolerance = tolerance or {"position_m": TOLERANCE_M, "orientation_rad": TOLERANCE_RAD}
        self.subject_from = subject_from

    @property
    def subjects(self) -> list[str]:
        return sorted({trial.subject for trial in self})

    @property
    def motions(self) -> list[str]:
        return sorted({trial.motion for trial in self if trial.motion})


def _read_manifest(path: Path) -> dict[Path, dict[str, str]]:
    table = read_csv_rows(path, "CSV text file (a manifest)")
    rows = [dict(zip(table[0], row)) for row in table[1:]] if table else []
    if rows and "file" not in rows[0]:
        raise InputError(f"{path}: manifest needs a column 'file'")
    out = {}
    for row in rows:
        name = (row.get("file") or "").strip()
        if name:
            labels = {k: (row.get(k) or "").strip() for k in ("subject", "motion")}
            out[(path.parent / name).resolve()] = {k: v for k, v in labels.items() if v}
    return out


def _gather(sources, subject_from: str, rejected: list) -> tuple[list, dict]:
    """``(path, folder_subject)`` for every trial file of the sources, and the manifests."""
    files: list[tuple[Path, str]] = []
    manifest: dict[Path, dict[str, str]] = {}
    for source in sources:
        source_path = Path(source)
        if source_path.is_dir():
            if (source_path / MANIFEST).is_file():
                manifest.update(_read_manifest(source_path / MANIFEST))
            found = sorted(
                [p for p in files_in(source_path, ".csv") if p.name != MANIFEST]
                + files_in(source_path, ".c3d")
            )
            if subject_from == "folder":
                for folder in sorted(p for p in source_path.iterdir() if p.is_dir()):
                    if not any(f.is_relative_to(folder) for f in found):
                        rejected.append(
                            {
                                "file": str(folder),
                                "subject": folder.name,
                                "reason": "empty folder",
                                "error": f"{folder}: subject folder holds no trial files (*.csv, *.c3d)",
                            }
                        )
            if not found:
                rejected.append(
                    {
                        "file": str(source_path),
                        "reason": "no files",
                        "error": f"{source_path}: folder holds no trial files (*.csv, *.c3d)",
                    }
                )
            for path in found:
                relative = path.relative_to(source_path).parts
                files.append(
                    (path, relative[0] if len(relative) > 1 else source_path.resolve().name)
                )
            continue
        matches = [m for m in expand(source) if not m.is_dir() and m.name != MANIFEST]
        if not matches:
            rejected.append(
                {
                    "file": str(source),
                    "reason": "no files",
                    "error": f"no trial file matches {str(source)!r}",
                }
            )
        files += [(m, m.resolve().parent.name) for m in matches]
    return files, manifest


def load_session(
    *sources: str | Path,
    subject_from: SubjectSource = "folder",
    subject_pattern: str = DEFAULT_SUBJECT_PATTERN,
    motion: str | None = None,
    manifest: str | Path | None = None,
    manipulandum: Manipulandum | None = None,
    tolerance_m: float = TOLERANCE_M,
    tolerance_rad: float = TOLERANCE_RAD,
    targets: TargetSet | str | Path | None = None,
    markers=None,
) -> Session:
    """Read every trial of ``sources`` (folders, files, glob patterns) with its subject and
    motion (see the module docstring), motions between ``targets`` (a target set or file,
    default the shipped set), C3D files with ``markers`` (a marker map or its file, default a
    ``markers.toml`` beside each). Raises `InputError` only for bad arguments or when no
    source holds a single trial file; everything else is listed in ``rejected``.

    Examples:
        A session folder with a folder per subject (here the trials of `simulate_trials`' example):

        >>> import bimanual as bm
        >>> session = bm.experiment.load_session("session")
        >>> sorted(session.subjects), sorted(session.motions)
        (['S1'], ['1-3'])
    """
    if subject_from not in SUBJECT_SOURCES:
        raise InputError(f"subject_from must be one of {SUBJECT_SOURCES}, got {subject_from!r}")
    if not sources:
        raise InputError("no session folder or trial file given")
    if not (tolerance_m > 0 and tolerance_rad > 0):
        raise InputError("the motion-detection tolerances must be positive")
    try:
        regex = re.compile(subject_pattern)
    except re.error as error:
        raise InputError(
            f"subject pattern {subject_pattern!r} is not a regular expression: {error}"
        ) from None
    targets = resolve_targets(targets)
    if motion is not None:
        motion = check_motion(motion, targets)
    rejected: list[dict[str, str]] = []
    files, labels_of = _gather(sources, subject_from, rejected)
    if manifest is not None:
        if not Path(manifest).is_file():
            raise InputError(f"manifest {manifest}: file not found")
        labels_of.update(_read_manifest(Path(manifest)))
    present = {path.resolve() for path, _ in files}
    for listed in sorted(set(labels_of) - present):
        if not listed.is_file():
            rejected.append(
                {
                    "file": str(listed),
                    "reason": "missing",
                    "error": f"{listed}: listed in the manifest but not found",
                }
            )
    if not files:
        shown = ", ".join(str(s) for s in sources)
        raise InputError(f"{shown}: no trial files (*.csv, *.c3d) to analyse")
    markers = check_c3d_markers([path for path, _ in files], markers)
    manipulandum = manipulandum or Manipulandum()
    session = Session(
        rejected=rejected,
        tolerance={"position_m": tolerance_m, "orientation_rad": tolerance_rad},
        subject_from=subject_from,
        targets=targets,
    )
    seen_paths: set[Path] = set()
    names: dict[tuple[str, str], str] = {}

    def reject(path, reason, error, subject=None):
        item = {"file": str(path), "reason": reason, "error": error}
        if subject:
            item["subject"] = subject
        session.rejected.append(item)

    for path, folder_subject in files:
        resolved = path.resolve()
        if resolved in seen_paths:  # given twice (overlapping patterns): read once
            continue
        seen_paths.add(resolved)
        try:
            trial: Trial = read_trial(path, folder_subject, manipulandum, markers)
        except TrialError as error:
            reject(path, "unreadable", str(error))
            continue
        listed = labels_of.get(resolved, {})
        if subject_from == "column":
            subject = trial.labels.get("subject") or listed.get("subject")
            if not subject:
                reject(path, "no subject", f"{path}: no 'subject' column (nor a manifest entry)")
                continue
        elif subject_from == "pattern":
            found = regex.search(path.as_posix())
            if not found:
                reject(
                    path,
                    "no subject",
                    f"{path}: the subject pattern {subject_pattern!r} "
                    "does not match the file's path",
                )
                continue
            if "subject" in found.groupdict():
                subject = found.group("subject")
            else:
                subject = found.group(1) if found.groups() else found.group(0)
        else:  # a manifest's subject wins over the folder's name
            subject = listed.get("subject") or folder_subject
        trial.subject = subject
        key = (subject, trial.name)
        if key in names:
            reject(
                path,
                "duplicate",
                f"{path}: subject {subject} already has a trial named {trial.name} "
                f"({names[key]}); trial names must be unique within a subject",
                subject,
            )
            continue
        given = motion or trial.labels.get("motion") or listed.get("motion")
        if given:
            try:
                trial.motion = check_motion(given, targets)
            except InputError as error:
                reject(path, "bad motion", f"{path}: {error}", subject)
                continue
            seen = detect_motion(trial.pose, tolerance_m, tolerance_rad, targets).motion
            if seen is not None and seen != trial.motion:  # a label the poses contradict
                reject(
                    path,
                    "motion mismatch",
                    f"{path}: labelled {trial.motion}, but it starts and ends at the targets "
                    f"of {seen}",
                    subject,
                )
                continue
        else:
            match = detect_motion(trial.pose, tolerance_m, tolerance_rad, targets)
            if match.motion is None:
                reject(path, "unmatched", f"{path}: matches no motion: {match.reason}", subject)
                continue
            trial.motion = match.motion
        names[key] = str(path)
        session.append(trial)
    return session


__all__ = [
    "MotionMatch",
    "SUBJECT_SOURCES",
    "Session",
    "check_motion",
    "detect_motion",
    "load_session",
]
