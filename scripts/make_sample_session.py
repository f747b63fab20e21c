"""Regenerate the sample session shipped with the package, ``bimanual/data/sessions/S3/``.

    python scripts/make_sample_session.py

It runs ``bimanual simulate-trials 1-3 --trials 4 --seed 3 --nodes 50 --no-compile`` (synthetic
trials of the default system's prediction of 1->3, encoders at 200 Hz and both force sensors),
keeps trials 1-3 as trial CSV files, and writes trial 4 as a C3D file (``trial_004.c3d``, the
format of `bimanual.experiment.c3d`) with its marker map ``markers.toml``: markers ``LPALM`` and
``RPALM`` at the palms' contact centres ``P -+ (w/2) e_x(phi)`` in mm, and the twelve sensor
readings as analog channels at 1000 Hz (five samples per point frame, linearly interpolated),
forces in N, moments in N mm. ``system.json`` (with its URDF copies) and ``truth.json`` are the
ones simulate-trials wrote. ``bimanual sample-data --out DIR`` copies the session to ``DIR/S3``.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import ezc3d
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TARGET = ROOT / "bimanual" / "data" / "sessions" / "S3"
SIMULATE = ["simulate-trials", "1-3", "--trials", "4", "--seed", "3", "--nodes", "50"]
MARKERS = ("LPALM", "RPALM")
CHANNELS = {  # sensor column of the trial CSV format: analog channel of the C3D
    f"{k}{s}_{a}": f"{k.upper()}{a}{n}"
    for s, n in (("l", 1), ("r", 2))
    for k in "fm"
    for a in "xyz"
}
ANALOG_PER_FRAME = 5


def marker_map() -> str:
    lines = [
        "# Marker map of trial_004.c3d (the C3D format page of the docs)",
        "[pose]",
        f'left = "{MARKERS[0]}"   # marker at the left palm\'s contact centre',
        f'right = "{MARKERS[1]}"  # marker at the right palm\'s contact centre',
        "",
        "[forces]  # analog channels of the two 6-axis sensors, in the sensor frames",
    ]
    lines += [f'{column} = "{channel}"' for column, channel in CHANNELS.items()]
    return "\n".join(lines) + "\n"


def write_c3d(csv_path: Path, c3d_path: Path, width: float) -> None:
    """The trial CSV as a C3D file (see the module docstring)."""
    sys.path.insert(0, str(ROOT))
    from bimanual.experiment import read_trial

    trial = read_trial(csv_path)
    header = csv_path.read_text().splitlines()[0].split(",")
    table = np.loadtxt(csv_path, delimiter=",", skiprows=1)
    columns = {name: table[:, j] for j, name in enumerate(header)}
    rate = 1.0 / float(np.median(np.diff(trial.t)))
    across = (width / 2) * np.column_stack([np.cos(trial.pose[:, 2]), np.sin(trial.pose[:, 2])])
    points = np.ones((4, 2, len(trial.t)))
    for k, palm in enumerate((trial.pose[:, :2] - across, trial.pose[:, :2] + across)):
        points[0, k], points[1, k], points[2, k] = palm[:, 0] * 1e3, palm[:, 1] * 1e3, 1.1e3
    analog_t = trial.t[0] + np.arange(len(trial.t) * ANALOG_PER_FRAME) / (rate * ANALOG_PER_FRAME)
    analogs = [
        np.interp(analog_t, trial.t, columns[c]) * (1e3 if c[0] == "m" else 1.0) for c in CHANNELS
    ]
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [rate]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = MARKERS
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    c3d["data"]["points"] = points
    c3d["parameters"]["ANALOG"]["RATE"]["value"] = [rate * ANALOG_PER_FRAME]
    c3d["parameters"]["ANALOG"]["LABELS"]["value"] = tuple(CHANNELS.values())
    c3d["parameters"]["ANALOG"]["UNITS"]["value"] = [
        "Nmm" if c[0] == "m" else "N" for c in CHANNELS
    ]
    c3d["data"]["analogs"] = np.array(analogs)[None]
    c3d.write(str(c3d_path))


def main() -> None:
    with tempfile.TemporaryDirectory() as scratch:
        made = Path(scratch) / "S3"
        command = [sys.executable, "-m", "bimanual.cli", *SIMULATE, "--no-compile", "--out", made]
        subprocess.run(command, check=True, cwd=ROOT)
        (made / ".bimanual-result").unlink(missing_ok=True)
        width = json.loads((made / "system.json").read_text())["object"]["width"]
        write_c3d(made / "trial_004.csv", made / "trial_004.c3d", width)
        (made / "trial_004.csv").unlink()
        (made / "markers.toml").write_text(marker_map())
        truth = json.loads((made / "truth.json").read_text())
        truth["trials"][-1]["file"] = "trial_004.c3d"
        (made / "truth.json").write_text(json.dumps(truth, indent=2) + "\n")
        if TARGET.exists():
            shutil.rmtree(TARGET)
        shutil.copytree(made, TARGET)
    size = sum(p.stat().st_size for p in TARGET.iterdir())
    print(f"wrote {TARGET} ({size / 1e3:.0f} kB)")


if __name__ == "__main__":
    main()
