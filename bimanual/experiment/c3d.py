"""C3D motion-capture files as trials, with a marker map (read with ezc3d).

A marker map is a small TOML file:

```toml
[pose]
left = "LPALM"      # marker at the left palm's contact centre
right = "RPALM"     # marker at the right palm's contact centre

[forces]            # optional: analog channels of the two 6-axis sensors
fl_x = "Fx1"        # keys: the sensor columns of the trial CSV format, fl_x ... mr_z
fl_y = "Fy1"        # (all twelve or none), values: ANALOG:LABELS of the C3D
# ...

[frame]             # optional: the toolkit's world frame in the C3D's coordinates
right = "+X"        # the C3D axis along the subject's right (world +x); default "+X"
forward = "+Y"      # the C3D axis pointing forward (world +y); default "+Y"
origin = [0, 0, 0]  # the world origin (midway between the shoulders), in POINT:UNITS
```

Pose. With ``L`` and ``R`` the two markers' positions in the horizontal plane, the handle
centre is their midpoint ``P = (L + R) / 2`` and the heading is the direction from the left to
the right marker, the object's x axis: ``phi = atan2(R_y - L_y, R_x - L_x)`` (unwrapped over
the trial), so that ``phi = 0`` when the right marker lies to the subject's right of the left
one, as in the trial CSV format (`bimanual.experiment.trial_format`). The markers are brought
into the toolkit's world frame (x to the subject's right, y forward, z up, origin midway between
the shoulders), in which the targets that motions are detected against are given: a point ``c``
of the C3D has ``x = (c - origin) . e_right`` and ``y = (c - origin) . e_forward``, with
``e_right`` and ``e_forward`` the C3D axes named in ``[frame]`` (``"+X"``, ``"-Y"``, ``"+Z"``,
...; two different axes with ``e_right x e_forward = e_up``, ``up`` the lab's vertical, default
``"+Z"``: a mirrored frame is refused, since it would flip ``phi`` and the curvature's sign);
without ``[frame]`` the C3D's X is the subject's right, its Y forward, its origin the world's.
The points' unit is the C3D's ``POINT:UNITS`` (``mm``, ``cm`` or ``m``); the time of frame ``k`` is
``(first_frame + k) / POINT:RATE``. A frame where a marker is missing (a NaN coordinate or a
negative residual) is refused with the marker and frame named.

Forces. Each channel holds one sensor column, in the sensor frame of the CSV format (x along
the palm normal into the handle, z up), in the unit of its ``ANALOG:UNITS``: ``N`` for forces,
``N m`` or ``N mm`` for moments (empty: SI assumed). The analog rate is a whole multiple ``r``
of the point rate (the C3D rule); each point frame ``k`` takes the mean of the ``r`` analog
samples centred on sample ``k r`` (the one recorded with the frame), fewer at the ends.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..readers import checked_file, read_toml, refuse_unknown_keys
from .trial_format import SENSOR_COLUMNS, TrialError

POINT_UNITS_M = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}
"""Metres per unit of the C3D's ``POINT:UNITS``."""
FORCE_UNITS_N = {"": 1.0, "n": 1.0}
MOMENT_UNITS_NM = {"": 1.0, "nm": 1.0, "n.m": 1.0, "n*m": 1.0, "n m": 1.0}
MOMENT_UNITS_NM.update({"nmm": 1e-3, "n.mm": 1e-3, "n*mm": 1e-3, "n mm": 1e-3})
MAP_KEYS = ("pose", "forces", "frame")
AXES = {
    f"{sign}{axis}": (index, float(f"{sign}1")) for sign in "+-" for index, axis in enumerate("XYZ")
}
"""C3D axis names of ``[frame]``: coordinate index and sign."""


@dataclass(frozen=True)
class MarkerMap:
    """Which C3D markers and analog channels make a trial (see the module docstring).

    Attributes:
        left, right: the markers at the left and right palm's contact centres.
        forces: analog channel of each sensor column (``fl_x`` ... ``mr_z``), or ``None``.
        right_axis, forward_axis: the C3D axes along world +x and +y (``"+X"``, ``"-Y"``, ...).
        origin: the world origin in C3D coordinates, in the C3D's ``POINT:UNITS``.
        source: the map's file (``""`` when made in Python).
    """

    left: str
    right: str
    forces: dict[str, str] | None = None
    right_axis: str = "+X"
    forward_axis: str = "+Y"
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    source: str = ""

    def to_world(self, points_c3d: np.ndarray, scale: float) -> np.ndarray:
        """World ``(x, y)`` [m] (n x 2) of C3D points (n x 3, in units of ``scale`` m)."""
        relative = (np.asarray(points_c3d) - np.asarray(self.origin)) * scale
        (right, right_sign), (forward, forward_sign) = (
            AXES[self.right_axis],
            AXES[self.forward_axis],
        )
        return np.column_stack(
            [right_sign * relative[:, right], forward_sign * relative[:, forward]]
        )


def read_marker_map(path: str | Path) -> MarkerMap:
    """Read a marker map; a bad one is an `InputError` naming the file and what is wrong."""
    path = Path(path)
    table = read_toml(path, "TOML text file (a marker map)")
    refuse_unknown_keys(path, table, MAP_KEYS)
    pose = table.get("pose")
    if not isinstance(pose, dict):
        raise InputError(f'{path}: needs a table [pose] with left = "MARKER", right = "MARKER"')
    for side in ("left", "right"):
        if not isinstance(pose.get(side), str) or not pose[side].strip():
            raise InputError(f"{path}: [pose] needs {side} = the name of a marker (a string)")
    extra = sorted(set(pose) - {"left", "right"})
    if extra:
        raise InputError(f"{path}: unknown key(s) in [pose]: {', '.join(extra)}")
    forces = table.get("forces")
    if forces is not None:
        forces = _read_forces(path, forces)
    frame = _read_frame(path, table.get("frame", {}))
    return MarkerMap(pose["left"].strip(), pose["right"].strip(), forces, **frame, source=str(path))


def _read_frame(path: Path, frame) -> dict:
    """The ``[frame]`` table as `MarkerMap` fields (checked)."""
    if not isinstance(frame, dict):
        raise InputError(f"{path}: [frame] must be a table (right, forward, origin)")
    unknown = sorted(set(frame) - {"right", "forward", "up", "origin"})
    if unknown:
        raise InputError(f"{path}: unknown key(s) in [frame]: {', '.join(unknown)}")
    right, forward = frame.get("right", "+X"), frame.get("forward", "+Y")
    up = frame.get("up", "+Z")
    for key, axis in (("right", right), ("forward", forward), ("up", up)):
        if axis not in AXES:
            raise InputError(
                f"{path}: [frame] {key} must be a C3D axis ({', '.join(AXES)}), got {axis!r}"
            )
    if AXES[right][0] == AXES[forward][0]:
        raise InputError(f"{path}: [frame] right and forward name one axis ({right}, {forward})")
    if not np.allclose(np.cross(_unit(right), _unit(forward)), _unit(up)):
        raise InputError(
            f"{path}: [frame] right = {right!r} and forward = {forward!r} make a left-handed frame "
            f"with up = {up!r} (right x forward must be up; a mirrored frame would flip phi and "
            "the sign of the curvature): give up = the lab's vertical axis, or other axes"
        )
    origin = frame.get("origin", [0.0, 0.0, 0.0])
    numbers = isinstance(origin, list) and len(origin) == 3
    numbers = numbers and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) for v in origin
    )
    if not numbers or not all(math.isfinite(v) for v in origin):
        raise InputError(f"{path}: [frame] origin must be three finite numbers, got {origin!r}")
    return {"right_axis": right, "forward_axis": forward, "origin": tuple(map(float, origin))}


def _unit(axis: str) -> np.ndarray:
    """The unit vector of a C3D axis name of `AXES` (``"-Y"``: ``(0, -1, 0)``)."""
    index, sign = AXES[axis]
    vector = np.zeros(3)
    vector[index] = sign
    return vector


def _read_forces(path: Path, forces) -> dict[str, str]:
    columns = [c for side in SENSOR_COLUMNS.values() for c in side]
    if not isinstance(forces, dict):
        raise InputError(f"{path}: [forces] must be a table of column = channel")
    unknown = sorted(set(forces) - set(columns))
    if unknown:
        raise InputError(
            f"{path}: unknown key(s) in [forces]: {', '.join(unknown)}; "
            f"known: the sensor columns {', '.join(columns)}"
        )
    missing = [c for c in columns if c not in forces]
    if missing:
        raise InputError(
            f"{path}: [forces] lacks {', '.join(missing)}: give the twelve channels of both "
            "sensors, or none"
        )
    bad = [c for c in columns if not isinstance(forces[c], str) or not forces[c].strip()]
    if bad:
        raise InputError(f"{path}: [forces] {bad[0]} must name an analog channel (a string)")
    return {c: forces[c].strip() for c in columns}


def resolve_markers(markers: MarkerMap | str | Path | None) -> MarkerMap | None:
    """A `MarkerMap` from a map or its file (``None`` stays ``None``)."""
    if markers is None or isinstance(markers, MarkerMap):
        return markers
    if isinstance(markers, (str, Path)):
        return read_marker_map(markers)
    raise InputError(f"markers must be a MarkerMap or a map file, got {type(markers).__name__}")


def _parameter(c3d, group: str, name: str, default=None):
    try:
        return c3d["parameters"][group][name]["value"]
    except KeyError:
        return default


def _labels(c3d, group: str) -> list[str]:
    return [str(label).strip() for label in _parameter(c3d, group, "LABELS", [])]


def _point_scale(path: Path, c3d) -> float:
    units = _parameter(c3d, "POINT", "UNITS", [])
    unit = str(units[0]).strip().lower() if len(units) else ""
    if unit not in POINT_UNITS_M:
        raise TrialError(
            f"{path}: POINT:UNITS is {unit!r}; known units: {', '.join(POINT_UNITS_M)}"
        )
    return POINT_UNITS_M[unit]


def _marker(path: Path, c3d, name: str, scale: float, markers: MarkerMap, labels) -> np.ndarray:
    """A marker's horizontal position [m] in the world frame, per frame (n x 2)."""
    index = labels.index(name)
    xyz = np.asarray(c3d["data"]["points"][:3, index, :], dtype=float).T
    residuals = c3d["data"].get("meta_points", {}).get("residuals")
    gone = ~np.all(np.isfinite(xyz), axis=1)
    if residuals is not None and np.size(residuals):
        gone |= np.asarray(residuals)[0, index, :] < 0
    if gone.any():
        frames = np.flatnonzero(gone)
        raise TrialError(
            f"{path}: marker {name!r} is missing in {frames.size} frame(s), first at frame "
            f"{frames[0]}; fill the gap or cut the trial"
        )
    return markers.to_world(xyz, scale)


def _analog_scale(path: Path, c3d, index: int, column: str, channel: str) -> float:
    units = list(_parameter(c3d, "ANALOG", "UNITS", []))
    unit = str(units[index]).strip().lower() if index < len(units) else ""
    known = FORCE_UNITS_N if column[0] == "f" else MOMENT_UNITS_NM
    if unit not in known:
        kind = "N" if column[0] == "f" else "N m or N mm"
        raise TrialError(
            f"{path}: analog channel {channel!r} ({column}) has the unit {unit!r}, not {kind}"
        )
    return known[unit]


def _forces(path: Path, c3d, forces: dict[str, str], frames: int) -> dict[str, np.ndarray]:
    """The sensor readings per side (frames x 6), each channel averaged onto the frames."""
    labels = _labels(c3d, "ANALOG")
    missing = [f"{channel} ({c})" for c, channel in forces.items() if channel not in labels]
    if missing:
        raise TrialError(
            f"{path}: no analog channel {', '.join(missing)}; its channels: "
            f"{', '.join(labels) or 'none'}"
        )
    point_rate = float(c3d["header"]["points"]["frame_rate"])
    analog_rate = float(c3d["header"]["analogs"]["frame_rate"])
    ratio = analog_rate / point_rate
    if ratio < 1 or not math.isclose(ratio, round(ratio), abs_tol=1e-6):
        raise TrialError(
            f"{path}: the analog rate {analog_rate:g} Hz is not a whole multiple of the point "
            f"rate {point_rate:g} Hz"
        )
    ratio = round(ratio)
    samples = np.asarray(c3d["data"]["analogs"], dtype=float)[0]
    # frame k: the samples k r - (r - 1) // 2 ... k r + r // 2, clipped to the recording
    first = np.clip(np.arange(frames) * ratio - (ratio - 1) // 2, 0, None)
    last = np.clip(np.arange(frames) * ratio + ratio // 2 + 1, None, samples.shape[1])
    cumulative = np.concatenate([np.zeros((samples.shape[0], 1)), np.cumsum(samples, axis=1)], 1)
    per_frame = (cumulative[:, last] - cumulative[:, first]) / np.maximum(last - first, 1)
    if np.any(last <= first):
        raise TrialError(f"{path}: fewer analog samples than point frames")
    out = {}
    for side, columns in SENSOR_COLUMNS.items():
        readings = []
        for column in columns:
            index = labels.index(forces[column])
            values = per_frame[index] * _analog_scale(path, c3d, index, column, forces[column])
            if not np.all(np.isfinite(values)):
                raise TrialError(f"{path}: analog channel {forces[column]!r} has gaps (NaN)")
            readings.append(values)
        out[side] = np.column_stack(readings)
    return out


def read_c3d(path: str | Path, markers: MarkerMap) -> tuple[np.ndarray, np.ndarray, dict | None]:
    """Times [s] (n), handle poses ``[x, y, phi]`` (n x 3) and sensor readings per side (n x 6,
    or ``None``) of a C3D file; problems of the file raise `TrialError` naming it."""
    import ezc3d

    try:  # a missing or unreadable file is this trial's problem (a session lists it rejected)
        path = checked_file(path, "C3D file")
    except TrialError:
        raise
    except InputError as error:
        raise TrialError(str(error)) from None
    try:
        c3d = ezc3d.c3d(str(path))
    except Exception as error:  # ezc3d raises plain RuntimeError/IOError on a bad file
        raise TrialError(f"{path}: not a readable C3D file ({error})") from None
    labels = _labels(c3d, "POINT")
    absent = [name for name in (markers.left, markers.right) if name not in labels]
    if absent:
        raise TrialError(
            f"{path}: no marker {', '.join(map(repr, absent))} (named in "
            f"{markers.source or 'the marker map'}); its markers: {', '.join(labels) or 'none'}"
        )
    scale = _point_scale(path, c3d)
    left, right = (
        _marker(path, c3d, name, scale, markers, labels) for name in (markers.left, markers.right)
    )
    frames = len(left)
    rate = float(c3d["header"]["points"]["frame_rate"])
    if frames < 2 or not rate > 0:
        raise TrialError(f"{path}: {frames} point frame(s) at {rate:g} Hz: nothing to analyse")
    t = (int(c3d["header"]["points"]["first_frame"]) + np.arange(frames)) / rate
    across = right - left
    if np.any(np.linalg.norm(across, axis=1) == 0):
        raise TrialError(f"{path}: markers {markers.left!r} and {markers.right!r} coincide")
    phi = np.unwrap(np.arctan2(across[:, 1], across[:, 0]))
    pose = np.column_stack([(left + right) / 2, phi])
    sensors = None if markers.forces is None else _forces(path, c3d, markers.forces, frames)
    return t, pose, sensors


__all__ = ["MarkerMap", "read_c3d", "read_marker_map", "resolve_markers"]
