"""A predicted movement in the formats of OpenSim and motion capture: ``.mot``, ``.trc``, CSV.

`export_motion` writes one file from a solution (either model) or its result folder.

**mot**: an OpenSim motion file of the joint coordinates (`mot_text`), a header

```text
bimanual 1-3
version=1
nRows=21
nColumns=7
inDegrees=yes
endheader
time    left_1    left_2    left_3    right_1    right_2    right_3
```

then one tab-separated row per frame: time [s] and each joint, named as its ``q_`` column of
``solution.csv`` without the prefix (planar ``left_1 ... right_3``; 3-D ``left_<joint>``).
Revolute joints are in degrees (``q`` [rad] x 180/pi), prismatic ones in metres (OpenSim's
``inDegrees`` converts rotational coordinates only). The name line starts with a letter:
OpenSim's reader takes a first line of digits and dashes, such as ``1-3``, for data.

**trc**: the marker file of OpenSim's TRC reader (`trc_text`): the handle centre ``P`` and the
palms' contact centres (`MARKERS`) in millimetres (`TRC_UNITS`: the unit motion-capture systems
write and OpenSim's example files use; OpenSim scales by the ``Units`` field), in OpenSim's
ground axes (`OPENSIM_AXES`: X forward, Y up, Z to the subject's right, a rotation of the
toolkit's x right, y forward, z up; the origin the toolkit's, midway between the shoulders at
shoulder height). Frames at a uniform rate: the nodes when they are uniform, else resampled
(linear interpolation) at ``(frames - 1) / duration``.

**csv**: time, the same joint coordinates and marker points as a plain CSV in SI units and the
toolkit's world axes, the unit in each column's name (`csv_columns`).

The palm points are the contact centres ``P + R(p) [-+ w/2, 0, 0]`` of the handle's pose
(`bimanual.contact.contact_point_in_object`; equal to the palm frames' forward kinematics while
the grasp holds), ``P`` their midpoint. ``rate`` [Hz] resamples every format onto
``t = 0, 1/rate, ...`` (linear interpolation between nodes; the end kept when it falls on the
grid). A solve that did not succeed is refused (`InputError`): its motion is not a prediction.

Example:

```python
import bimanual as bm

bm.export_motion("results/1-3", "1-3.mot")  # joint angles for OpenSim
bm.export_motion("results/1-3", "1-3.trc", format="trc")  # handle and palm markers
```
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from .contact import contact_point_in_object
from .errors import InputError
from .output import check_output_file, write_text

FORMATS = ("mot", "trc", "csv")
"""The export formats (`export_motion`'s ``format``)."""

ExportFormat = Literal["mot", "trc", "csv"]

MARKERS = ("handle", "palm_left", "palm_right")
"""Marker names: the handle centre ``P`` and the left and right palm contact centres."""

TRC_UNITS = "mm"
"""Length unit of the TRC markers (OpenSim converts by the ``Units`` header field)."""

OPENSIM_AXES = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
"""Rows: OpenSim's ground X (forward), Y (up), Z (right) in the toolkit's world axes
(x right, y forward, z up): ``[X, Y, Z] = OPENSIM_AXES @ [x, y, z]``, a proper rotation."""

UNIFORM_TOLERANCE = 1e-9
"""Largest relative spread of the node steps for a time grid to count as uniform."""

SIDES = ("left", "right")


@dataclass
class MotionExport:
    """The exported quantities of a movement, by frame.

    Attributes:
        name: the movement's name (the task's, e.g. ``1-3``).
        t: time from the start [s] (frames).
        joints: joint coordinate by name (``left_1``, ``left_<joint>``) [rad or m].
        revolute: whether each joint of ``joints`` is revolute (else prismatic).
        markers: marker position by name (`MARKERS`), toolkit world axes [m] (frames x 3).
        resampled: whether the frames were interpolated between the solution's nodes.
    """

    name: str
    t: np.ndarray
    joints: dict[str, np.ndarray]
    revolute: dict[str, bool]
    markers: dict[str, np.ndarray]
    resampled: bool = False

    @property
    def rate(self) -> float:
        """Frames per second of a uniform grid (mean rate otherwise) [Hz]."""
        return (len(self.t) - 1) / float(self.t[-1] - self.t[0])

    def is_uniform(self) -> bool:
        """Whether the frames are equally spaced (`UNIFORM_TOLERANCE`)."""
        steps = np.diff(self.t)
        return bool(np.ptp(steps) <= UNIFORM_TOLERANCE * steps.mean())

    def resampled_at(self, rate: float) -> MotionExport:
        """The movement at ``t = 0, 1/rate, ...`` up to its end, linearly interpolated."""
        duration = float(self.t[-1] - self.t[0])
        frames = int(math.floor(duration * rate + 1e-9)) + 1
        if frames < 2:
            raise InputError(f"--rate {rate:g} Hz gives fewer than two frames in {duration:g} s")
        t = self.t[0] + np.arange(frames) / rate
        at = lambda values: np.interp(t, self.t, values)  # noqa: E731
        return MotionExport(
            name=self.name,
            t=t - self.t[0],
            joints={name: at(values) for name, values in self.joints.items()},
            revolute=self.revolute,
            markers={
                name: np.column_stack([at(values[:, j]) for j in range(3)])
                for name, values in self.markers.items()
            },
            resampled=True,
        )

    def uniform(self) -> MotionExport:
        """Itself on a uniform grid, else resampled at its mean rate (same number of frames)."""
        return self if self.is_uniform() else self.resampled_at(self.rate)


def motion_of(solution: Any) -> MotionExport:
    """The joint coordinates and marker points of a solution (planar or 3-D) at its nodes."""
    system = solution.system
    joints: dict[str, np.ndarray] = {}
    revolute: dict[str, bool] = {}
    for side in SIDES:
        for name, kind, values in zip(
            joint_labels(solution, side), _joint_kinds(system, side), solution.q[side].T
        ):
            joints[f"{side}_{name}"] = np.asarray(values, dtype=float)
            revolute[f"{side}_{name}"] = kind == "revolute"
    palms = {side: _palm_points(system, solution.p, side) for side in SIDES}
    markers = {
        "handle": (palms["left"] + palms["right"]) / 2,
        "palm_left": palms["left"],
        "palm_right": palms["right"],
    }
    t = np.asarray(solution.t, dtype=float)
    return MotionExport(str(solution.task.name), t - t[0], joints, revolute, markers)


def joint_labels(solution: Any, side: str) -> list[str]:
    """The joints' names in ``solution.csv`` after ``q_<side>_``: ``1, 2, 3`` for a planar arm,
    the URDF joint names for a 3-D one."""
    arm = solution.system.arms[side]
    names = getattr(arm, "joint_names", None)
    return list(names) if names is not None else [str(j + 1) for j in range(arm.model.nq)]


def _joint_kinds(system: Any, side: str) -> list[str]:
    from .symbolic import joint_kinds

    return joint_kinds(system.arms[side].model)


def _palm_points(system: Any, p: np.ndarray, side: str) -> np.ndarray:
    """Palm ``side``'s contact centre at each pose ``p`` (frames x 3) [m], world axes."""
    if hasattr(system, "palm_target"):  # a 3-D system: the handle's full pose
        return np.array([system.palm_target(np.asarray(row), side)[1] for row in p])
    lever = contact_point_in_object(side, system.handle.width)
    phi = p[:, 2]
    x = p[:, 0] + lever[0] * np.cos(phi) - lever[1] * np.sin(phi)
    y = p[:, 1] + lever[0] * np.sin(phi) + lever[1] * np.cos(phi)
    return np.column_stack([x, y, np.zeros_like(x)])


# -- the formats ---------------------------------------------------------------------------------


def _degrees(motion: MotionExport) -> dict[str, np.ndarray]:
    return {
        name: np.degrees(values) if motion.revolute[name] else values
        for name, values in motion.joints.items()
    }


def mot_text(motion: MotionExport) -> str:
    """An OpenSim motion file (``.mot``) of the joint coordinates, revolute ones in degrees."""
    columns = {"time": motion.t, **_degrees(motion)}
    header = [
        f"bimanual {motion.name}",
        "version=1",
        f"nRows={len(motion.t)}",
        f"nColumns={len(columns)}",
        "inDegrees=yes",
        "endheader",
        "\t".join(columns),
    ]
    rows = np.column_stack(list(columns.values()))
    return "\n".join(header + ["\t".join(f"{v:.10g}" for v in row) for row in rows]) + "\n"


def trc_text(motion: MotionExport, file_name: str) -> str:
    """An OpenSim TRC marker file: `MARKERS` in `TRC_UNITS`, `OPENSIM_AXES`, uniform frames
    numbered from 1 (``motion`` must be uniform: `MotionExport.uniform`)."""
    if not motion.is_uniform():
        raise ValueError("a TRC file needs uniform frames (MotionExport.uniform)")
    rate, frames, names = motion.rate, len(motion.t), list(motion.markers)
    scale = 1000.0 if TRC_UNITS == "mm" else 1.0
    lines = [
        f"PathFileType\t4\t(X/Y/Z)\t{file_name}",
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\t"
        "OrigDataStartFrame\tOrigNumFrames",
        f"{rate:.10g}\t{rate:.10g}\t{frames}\t{len(names)}\t{TRC_UNITS}\t{rate:.10g}\t1\t{frames}",
        "Frame#\tTime\t" + "\t".join(f"{name}\t\t" for name in names).rstrip("\t"),
        "\t\t" + "\t".join(f"X{i}\tY{i}\tZ{i}" for i in range(1, len(names) + 1)),
        "",
    ]
    points = np.hstack([scale * motion.markers[name] @ OPENSIM_AXES.T for name in names])
    for k in range(frames):
        values = "\t".join(f"{v:.6f}" for v in points[k])
        lines.append(f"{k + 1}\t{motion.t[k]:.10g}\t{values}")
    return "\n".join(lines) + "\n"


def csv_columns(motion: MotionExport) -> list[str]:
    """The CSV's header: ``t_s``, each joint with ``_rad`` or ``_m``, each marker's
    ``<name>_x_m, <name>_y_m, <name>_z_m`` (toolkit world axes)."""
    joints = [f"{name}_{'rad' if motion.revolute[name] else 'm'}" for name in motion.joints]
    markers = [f"{name}_{axis}_m" for name in motion.markers for axis in "xyz"]
    return ["t_s"] + joints + markers


def csv_text(motion: MotionExport) -> str:
    """Time, joint coordinates and marker points as CSV (SI units, full precision)."""
    rows = np.column_stack(
        [motion.t, *motion.joints.values(), *(motion.markers[name] for name in motion.markers)]
    )
    stream = io.StringIO()
    stream.write(",".join(csv_columns(motion)) + "\n")
    for row in rows:
        stream.write(",".join(repr(float(v)) for v in row) + "\n")
    return stream.getvalue()


# -- the entry point -----------------------------------------------------------------------------


def exported_text(motion: MotionExport, format: ExportFormat, file_name: str) -> str:
    """The text of ``motion`` in ``format`` (a TRC resamples a non-uniform grid)."""
    if format == "mot":
        return mot_text(motion)
    if format == "trc":
        return trc_text(motion.uniform(), file_name)
    if format == "csv":
        return csv_text(motion)
    raise InputError(f"--format {format!r}: unknown export format; known: {', '.join(FORMATS)}")


def export_motion(
    result: Any,
    path: str | Path,
    format: ExportFormat | None = None,
    rate: float | None = None,
) -> MotionExport:
    """Write a solved movement to ``path`` as ``mot``, ``trc`` or ``csv`` (module docstring).

    Args:
        result: a solution (`bimanual.Solution`, `bimanual.SpatialSolution`) or the folder
            ``bimanual solve`` wrote it to.
        path: the file to write (atomically: nothing is left half-written).
        format: ``"mot"``, ``"trc"`` or ``"csv"``; default ``path``'s suffix.
        rate: frames per second [Hz] to resample at (default: the solution's nodes).

    Returns:
        The frames written (``resampled`` when they were interpolated between the nodes).

    Raises:
        InputError: an unknown format, a folder that holds no result, a solve that did not
            succeed, a rate that is not positive, a path that cannot be written.

    Examples:
        A result folder of `bimanual solve` (here the one `load_solution`'s example saved), as
        an OpenSim motion and as TRC markers resampled at 100 Hz over its 1 s:

        >>> import bimanual as bm
        >>> motion = bm.export_motion("results/1-3", "1-3.mot")
        >>> sorted(motion.joints)[:2], len(motion.t)  # the 21 nodes of N = 20
        (['left_1', 'left_2'], 21)
        >>> len(bm.export_motion("results/1-3", "1-3.trc", rate=100).t)
        101
    """
    if str(path) == "-":  # a binary-safe file format, not a stream: say so, write no "./-"
        raise InputError("--out -: export writes a file; give its path (e.g. --out 1-3.mot)")
    format = _format_of(path, format)
    path = check_output_file(path, "--out")
    if rate is not None and not (math.isfinite(rate) and rate > 0):
        raise InputError(f"--rate must be a positive number of frames per second, got {rate!r}")
    solution = _solution_of(result)
    motion = motion_of(solution)
    if rate is not None:
        motion = motion.resampled_at(rate)
    if format == "trc":
        motion = motion.uniform()
    write_text(path, exported_text(motion, format, Path(path).name))
    return motion


def _format_of(path: str | Path, format: str | None) -> str:
    """``format``, or the suffix of ``path`` when none is given; an unknown one is refused."""
    if format is None:
        suffix = Path(path).suffix.lstrip(".").lower()
        if suffix not in FORMATS:
            raise InputError(
                f"--out {path}: no --format given and the suffix {suffix or '(none)'!r} is not "
                f"one of {', '.join(FORMATS)}"
            )
        return suffix
    if format not in FORMATS:
        raise InputError(f"--format {format!r}: unknown export format; known: {', '.join(FORMATS)}")
    return format


def _solution_of(result: Any) -> Any:
    """The solution itself, or the one in a result folder; refused unless it solved."""
    where = "the solution"
    if isinstance(result, (str, Path)):
        from .api import load_solution

        where, result = str(result), load_solution(result)
    if result.status != "solved":
        message = f": {result.message}" if getattr(result, "message", "") else ""
        raise InputError(
            f"{where}: the solve did not succeed (status {result.status}{message}); only a "
            "solved movement is exported"
        )
    return result
