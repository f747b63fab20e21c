"""Recorded trials: reading and checking trial files, handle pose and palm forces.

A trial is a CSV file (the format of `bimanual.experiment.trial_format`: time ``t`` [s],
encoder angles ``q1, q2, q3`` or the pose ``x, y, phi``, optional sensor readings
``fl_x ... mr_z``) or a C3D file read with a marker map (`bimanual.experiment.c3d`).
"""

from __future__ import annotations

import functools
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..contact import PALM_SIGN, contact_point_in_object
from ..errors import InputError
from ..handle import Handle
from ..readers import expand, read_csv_rows
from ..resources import urdf_path
from .trial_format import LABEL_COLUMNS, MAX_SAMPLE_STEP_S, SENSOR_COLUMNS, TrialError

# the manipulandum stands in front of the subject, its first link pointing at the subject
MANIPULANDUM_BASE = (0.0, 0.95, -math.pi / 2)
SAMPLING_TOLERANCE = 0.01  # relative spread of the sample interval accepted as one rate
MARKER_MAP = "markers.toml"  # the marker map of the C3D files beside it, when none is given

logger = logging.getLogger(__name__)


@dataclass
class Manipulandum:
    """The passive 3-link manipulandum: encoder angles to handle pose.

    ``phi`` is measured from the handle's heading at zero encoder angles, so that
    ``phi = q1 + q2 + q3``.
    """

    urdf: Path = field(default_factory=lambda: urdf_path("manipulandum.urdf"))
    base: tuple[float, float, float] = MANIPULANDUM_BASE
    handle_frame: str = "handle"

    def __post_init__(self) -> None:
        from ..arm import load_urdf_model, place_model

        self.model = place_model(load_urdf_model(self.urdf, "manipulandum"), self.base)
        if not self.model.existFrame(self.handle_frame):
            raise InputError(f"manipulandum URDF {self.urdf} has no frame {self.handle_frame!r}")
        self.frame_id = self.model.getFrameId(self.handle_frame)
        self._data = self.model.createData()

    def pose(self, encoders: np.ndarray) -> np.ndarray:
        """Handle poses ``[x, y, phi]`` (n x 3) for encoder angles (n x 3)."""
        poses = np.empty((len(encoders), 3))
        for k, q in enumerate(encoders):
            pin.framesForwardKinematics(self.model, self._data, q)
            placement = self._data.oMf[self.frame_id]
            yaw = math.atan2(placement.rotation[1, 0], placement.rotation[0, 0])
            poses[k] = [placement.translation[0], placement.translation[1], yaw - self.base[2]]
        poses[:, 2] = np.unwrap(np.mod(poses[:, 2] + math.pi, 2 * math.pi) - math.pi)
        return poses

    @functools.cached_property
    def arm(self):
        """The manipulandum as an `Arm` (its closed-form IK), built once on first use."""
        from ..arm import Arm

        return Arm("manipulandum", self.urdf, self.base, self.handle_frame)

    def encoders(self, poses: np.ndarray) -> np.ndarray:
        """Encoder angles for handle poses (closed-form IK of the planar 3R chain)."""
        arm = self.arm
        out = np.empty((len(poses), 3))
        for k, (x, y, phi) in enumerate(poses):
            out[k] = arm.ik([x, y, phi + self.base[2]], f"handle pose {k}", check_limits=False)
        return np.unwrap(out, axis=0)


@dataclass
class Trial:
    """One recorded movement, raw (unfiltered) samples.

    Attributes:
        file: where it came from.
        subject: the subject's label (the folder name by default).
        t: sample times [s].
        pose: handle pose ``[x, y, phi]`` (n x 3).
        encoders: the raw encoder angles when the file had them (n x 3), else ``None``.
        sensors: raw sensor readings per side (n x 6: force xyz, moment xyz), or ``None``.
        manipulandum: the manipulandum whose kinematics turned the encoders into poses (the
            analysis filters the encoder angles and applies the same kinematics again).
        labels: the file's text columns (``subject``, ``motion``) when it had them.
        motion: the motion ``"A-B"`` when known (given, from a column or manifest, or detected
            by `load_session`), else ``None``.
    """

    file: str
    subject: str
    t: np.ndarray
    pose: np.ndarray
    encoders: np.ndarray | None = None
    sensors: dict[str, np.ndarray] | None = None
    manipulandum: Manipulandum | None = None
    labels: dict[str, str] = field(default_factory=dict)
    motion: str | None = None

    @property
    def name(self) -> str:
        """The file name without its folder (unique within a subject)."""
        return Path(self.file).name

    @property
    def rate_hz(self) -> float:
        return 1.0 / float(np.median(np.diff(self.t)))


class Trials(list):
    """A list of `Trial` with the files that could not be read in ``rejected``."""

    def __init__(self, trials=(), rejected=()):
        super().__init__(trials)
        self.rejected: list[dict[str, str]] = list(rejected)


def _read_columns(path: Path) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """Numeric columns and the text labels (`LABEL_COLUMNS`) of a CSV file."""
    try:
        rows = read_csv_rows(path, "CSV text file of a trial")
    except InputError as error:
        raise TrialError(str(error)) from None
    if not rows:
        raise TrialError(f"{path}: empty file")
    header = [h.strip() for h in rows[0]]
    duplicated = sorted({name for name in header if header.count(name) > 1})
    if duplicated:
        raise TrialError(f"{path}: column(s) {', '.join(map(repr, duplicated))} appear twice")
    numeric = [name for name in header if name not in LABEL_COLUMNS]
    columns = {name: np.empty(len(rows) - 1) for name in numeric}
    text_values: dict[str, set[str]] = {name: set() for name in header if name in LABEL_COLUMNS}
    for r, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise TrialError(f"{path}: row {r} has {len(row)} fields, the header {len(header)}")
        for name, text in zip(header, row):
            if name in text_values:
                text_values[name].add(text.strip())
                continue
            try:
                columns[name][r - 2] = float(text) if text.strip() else math.nan
            except ValueError:
                raise TrialError(
                    f"{path}: column {name!r}, row {r}: {text!r} is not a number"
                ) from None
    labels = {}
    for name, values in text_values.items():
        values.discard("")
        if len(values) > 1:
            raise TrialError(
                f"{path}: column {name!r} holds several values ({', '.join(sorted(values))}); "
                "a trial file belongs to one subject and one motion"
            )
        if values:
            labels[name] = values.pop()
    return columns, labels


def _check_numbers(path: Path, columns: dict[str, np.ndarray], names: list[str]) -> None:
    for name in names:
        bad = np.flatnonzero(~np.isfinite(columns[name]))
        if bad.size:
            what = "a gap (NaN)" if np.isnan(columns[name][bad[0]]) else "an infinite value"
            raise TrialError(f"{path}: column {name!r} has {what} at row {bad[0] + 2}")


def _check_time(path: Path, t: np.ndarray, minimum: int) -> None:
    if t.size < minimum:
        raise TrialError(
            f"{path}: {t.size} samples, too short for the filter (needs at least {minimum})"
        )
    steps = np.diff(t)
    bad = np.flatnonzero(steps <= 0)
    if bad.size:
        raise TrialError(f"{path}: column 't' is not increasing at row {bad[0] + 3}")
    typical = np.median(steps[:10])  # the rate the recording starts with
    if typical > MAX_SAMPLE_STEP_S:
        unit = " (milliseconds? times must be in seconds)" if t[-1] - t[0] > 60 else ""
        raise TrialError(
            f"{path}: column 't' steps by {typical:.4g} s, a sampling rate of "
            f"{1 / typical:.3g} Hz, too slow to analyse{unit}"
        )
    off = np.flatnonzero(np.abs(steps - typical) > SAMPLING_TOLERANCE * typical)
    if off.size:
        raise TrialError(
            f"{path}: column 't' changes its sampling rate at row {off[0] + 3} "
            f"(step {steps[off[0]]:.4g} s, {typical:.4g} s before)"
        )


def read_trial(
    path: str | Path,
    subject: str | None = None,
    manipulandum: Manipulandum | None = None,
    markers=None,
) -> Trial:
    """Read and check one trial file, CSV or C3D (``.c3d``, with the marker map ``markers``: a
    `bimanual.experiment.c3d.MarkerMap` or its file); a bad file raises `TrialError` naming it.
    """
    from .signals import minimum_samples

    path = Path(path)
    if is_c3d(path):
        return _read_c3d_trial(path, subject, markers)
    columns, labels = _read_columns(path)  # a missing file, a folder, a broken link: named
    if "t" not in columns:
        raise TrialError(f"{path}: missing column 't'")
    if all(c in columns for c in ("q1", "q2", "q3")):
        kinematics = ["q1", "q2", "q3"]
    elif all(c in columns for c in ("x", "y", "phi")):
        kinematics = ["x", "y", "phi"]
    else:
        raise TrialError(f"{path}: missing kinematic columns: need q1, q2, q3 or x, y, phi")
    sides = [s for s in SENSOR_COLUMNS if any(c in columns for c in SENSOR_COLUMNS[s])]
    for side in sides:
        missing = [c for c in SENSOR_COLUMNS[side] if c not in columns]
        if missing:
            raise TrialError(f"{path}: missing column(s) {', '.join(missing)} of the {side} sensor")
    if len(sides) == 1:
        raise TrialError(f"{path}: forces of the {sides[0]} sensor only; both sensors are needed")
    _check_numbers(
        path, columns, ["t"] + kinematics + [c for s in sides for c in SENSOR_COLUMNS[s]]
    )
    _check_time(path, columns["t"], minimum_samples() + 10)
    values = np.column_stack([columns[c] for c in kinematics])
    if kinematics[0] == "q1":
        manipulandum = manipulandum or Manipulandum()
        encoders = values
        pose = manipulandum.pose(values)
    else:
        manipulandum, encoders, pose = None, None, values
    sensors = {s: np.column_stack([columns[c] for c in SENSOR_COLUMNS[s]]) for s in sides} or None
    return Trial(
        str(path),
        subject or labels.get("subject") or path.parent.name,
        columns["t"],
        pose,
        encoders,
        sensors,
        manipulandum=manipulandum,
        labels=labels,
    )


def is_c3d(path: str | Path) -> bool:
    """Whether ``path`` names a C3D file (by its suffix, ``.c3d`` in any case)."""
    return Path(path).suffix.lower() == ".c3d"


def _read_c3d_trial(path: Path, subject: str | None, markers) -> Trial:
    from .c3d import read_c3d, resolve_markers
    from .signals import minimum_samples

    markers = resolve_markers(markers)
    if markers is None and (path.parent / MARKER_MAP).is_file():
        markers = resolve_markers(path.parent / MARKER_MAP)
    if markers is None:
        raise InputError(
            f"{path}: a C3D file needs a marker map (--markers MAP.toml on the command line, "
            f"markers= in Python, or a {MARKER_MAP} beside it)"
        )
    t, pose, sensors = read_c3d(path, markers)
    _check_time(path, t, minimum_samples() + 10)
    return Trial(str(path), subject or path.parent.name, t, pose, sensors=sensors)


def check_c3d_markers(paths, markers):
    """The marker map of ``markers`` (a map or its file), read once; a C3D file among
    ``paths`` without one (given, or a `MARKER_MAP` beside it) is an `InputError` naming it."""
    from .c3d import resolve_markers

    markers = resolve_markers(markers)
    if markers is None:
        for path in paths:
            if is_c3d(path) and not (Path(path).parent / MARKER_MAP).is_file():
                _read_c3d_trial(Path(path), None, None)  # raises, naming the file
    return markers


def load_trials(
    *patterns: str | Path,
    strict: bool = False,
    manipulandum: Manipulandum | None = None,
    markers=None,
) -> Trials:
    """Read the trial files matching glob ``patterns`` (sorted); bad files go to ``.rejected``.

    With ``strict=True`` the first bad file raises instead. Encoder angles become poses with
    ``manipulandum`` (the shipped one by default), which the analysis uses again. C3D files
    (``.c3d``) need ``markers``, a marker map or its TOML file (`bimanual.experiment.c3d`).

    Examples:
        Trials written by `bimanual.experiment.simulate_trials` (its example):

        >>> import bimanual as bm
        >>> trials = bm.experiment.load_trials("session/S1/*.csv")
        >>> len(trials), trials.rejected
        (3, [])
    """
    paths: list[Path] = []
    for pattern in patterns:
        matches = expand(pattern)
        if not matches:
            raise InputError(f"no trial file matches {str(pattern)!r}")
        paths += matches
    unique, seen = [], set()
    for path in paths:
        if path.resolve() not in seen:
            seen.add(path.resolve())
            unique.append(path)
    if len(unique) < len(paths):  # a file named twice (or matched by two patterns) counts once
        logger.warning("%d trial file(s) given more than once, read once", len(paths) - len(unique))
        paths = unique
    markers = check_c3d_markers(paths, markers)
    manipulandum = manipulandum or Manipulandum()
    trials = Trials()
    for path in paths:
        try:
            trials.append(read_trial(path, manipulandum=manipulandum, markers=markers))
        except TrialError as error:
            if strict:
                raise
            trials.rejected.append({"file": str(path), "error": str(error)})
    return trials


def palm_forces(
    sensors: dict[str, np.ndarray], pose: np.ndarray, handle: Handle
) -> dict[str, np.ndarray]:
    """Palm components ``fn, ft, fz, mz`` per palm and ``fint`` from the sensor readings.

    The sensor frame shares the palm frame's axes: ``fn = f_x``; ``ft`` is along the object's
    y axis (``f_y`` for the left, ``-f_y`` for the right sensor); ``mz`` is moved from the
    sensor origin ``s`` to the contact centre ``c``: ``mz = m_z + ((s - c) x f)_z``.
    """
    out = {}
    for side, sensor_origin in (("left", handle.sensor_left), ("right", handle.sensor_right)):
        reading = sensors[side]
        sign = PALM_SIGN[side]  # sensor axes = palm axes: (a, b) in them is sign (a, b) in P's
        contact = contact_point_in_object(side, handle.width)
        offset = np.asarray(sensor_origin) - contact  # object frame
        force_x_obj, force_y_obj = sign * reading[:, 0], sign * reading[:, 1]
        moment = reading[:, 5] + offset[0] * force_y_obj - offset[1] * force_x_obj
        out[f"fn_{side}"] = reading[:, 0]
        out[f"ft_{side}"] = sign * reading[:, 1]
        out[f"fz_{side}"] = reading[:, 2]
        out[f"mz_{side}"] = moment
    out["fint"] = out["fn_left"] + out["fn_right"]
    return out
