"""Trial files for the C3D tests, written without the package's readers.

`write_pose_trial` writes a trial CSV of a minimum-jerk movement between two poses (closed form)
with constant sensor readings plus a small ripple; `write_c3d_twin` writes the same recording as
a C3D file with ezc3d: two markers at the palms' contact centres ``P -+ (w/2) e_x(phi)`` (the
geometry of DESIGN.md), in mm or m, and the twelve sensor columns as analog channels at a whole
multiple of the point rate (each analog sample holds the CSV row of its nearest point frame).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

SENSOR = [f"{k}{s}_{a}" for s in "lr" for k in "fm" for a in "xyz"]
CHANNELS = {column: f"CH_{column.upper()}" for column in SENSOR}
MAP_TEXT = '[pose]\nleft = "LPALM"\nright = "RPALM"\n'
FORCES_TEXT = "[forces]\n" + "".join(f'{c} = "{ch}"\n' for c, ch in CHANNELS.items())


def write_pose_trial(
    path: Path, start, goal, rate=200.0, duration=1.0, rest=0.4, bow=0.01, extra=None
) -> Path:
    """A trial CSV (``t, x, y, phi`` and the sensor columns) of a minimum-jerk movement whose
    path bows ``bow`` [m] to the left of the chord at mid-path; ``extra`` adds text columns."""
    t = np.arange(0.0, rest + duration + rest, 1.0 / rate)
    s = np.clip((t - rest) / duration, 0.0, 1.0)
    shape = 10 * s**3 - 15 * s**4 + 6 * s**5
    chord = np.asarray(goal, float) - np.asarray(start, float)
    pose = np.asarray(start) + np.outer(shape, chord)
    left = np.array([-chord[1], chord[0]]) / np.hypot(chord[0], chord[1])
    pose[:, :2] += bow * np.sin(math.pi * shape)[:, None] * left
    ripple = np.sin(2 * math.pi * 1.3 * t)
    columns = {"t": t, "x": pose[:, 0], "y": pose[:, 1], "phi": pose[:, 2]}
    base = {"f_x": 6.0, "f_y": 0.3, "f_z": 4.2, "m_x": 0.01, "m_y": -0.02, "m_z": 0.05}
    for side, sign in (("l", 1.0), ("r", -1.0)):
        for key, value in base.items():
            name = f"{key[0]}{side}_{key[2]}"
            columns[name] = value + 0.5 * sign * ripple * (1 + 4 * shape)
    rows = np.column_stack(list(columns.values())).tolist()
    extra = extra or {}
    with path.open("w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(list(columns) + list(extra))
        writer.writerows(row + list(extra.values()) for row in rows)
    return path


def read_csv(path: Path) -> dict[str, np.ndarray]:
    with path.open() as stream:
        rows = list(csv.reader(stream))
    table = np.array(rows[1:], dtype=float)
    return {name: table[:, j] for j, name in enumerate(rows[0])}


def write_c3d_twin(
    csv_path: Path,
    c3d_path: Path,
    unit: str = "mm",
    ratio: int = 5,
    width: float = 0.30,
    moment_unit: str = "Nm",
    forces: bool = True,
    labels=("LPALM", "RPALM"),
    to_lab=None,
) -> Path:
    """The C3D twin of a pose trial CSV (see the module docstring); ``to_lab`` maps world
    points [m] (n x 3) to the C3D's coordinates [m] (default: the same)."""
    import ezc3d

    columns = read_csv(csv_path)
    t = columns["t"]
    rate = 1.0 / float(np.median(np.diff(t)))
    phi = columns["phi"]
    centre = np.column_stack([columns["x"], columns["y"]])
    across = (width / 2) * np.column_stack([np.cos(phi), np.sin(phi)])
    scale = {"mm": 1000.0, "m": 1.0}[unit]
    points = np.ones((4, 2, len(t)))
    for k, palm in enumerate((centre - across, centre + across)):  # left, right contact centres
        world = np.column_stack([palm, np.full(len(palm), 1.1)])  # at shoulder height
        points[:3, k] = (world if to_lab is None else to_lab(world)).T * scale
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [rate]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = tuple(labels)
    c3d["parameters"]["POINT"]["UNITS"]["value"] = [unit]
    c3d["data"]["points"] = points
    if forces:
        nearest = np.rint(np.arange(len(t) * ratio) / ratio).astype(int).clip(0, len(t) - 1)
        moment_scale = {"Nm": 1.0, "Nmm": 1000.0}[moment_unit]
        values = [columns[c][nearest] * (moment_scale if c[0] == "m" else 1.0) for c in SENSOR]
        c3d["parameters"]["ANALOG"]["RATE"]["value"] = [rate * ratio]
        c3d["parameters"]["ANALOG"]["LABELS"]["value"] = tuple(CHANNELS[c] for c in SENSOR)
        c3d["parameters"]["ANALOG"]["UNITS"]["value"] = [
            moment_unit if c[0] == "m" else "N" for c in SENSOR
        ]
        c3d["data"]["analogs"] = np.array(values)[None]
    c3d.write(str(c3d_path))
    return c3d_path
