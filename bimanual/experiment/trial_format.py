"""The trial CSV format: one file per recorded movement, one row per sample.

| column | unit | meaning |
|---|---|---|
| `t` | s | sample time; increasing, at one constant rate of 20 Hz or more |
| `q1`, `q2`, `q3` | rad | manipulandum encoder angles (to the pose by its URDF, Pinocchio) |
| `x`, `y`, `phi` | m, m, rad | or the handle pose: centre P (world frame), rotation about +z |
| `fl_x`, `fl_y`, `fl_z` | N | optional: force of the left 6-axis sensor, in its own frame |
| `ml_x`, `ml_y`, `ml_z` | N m | its moment about the sensor origin |
| `fr_x` ... `mr_z` | N, N m | the same for the right sensor (both sensors or none) |
| `subject` | text | optional label; one value for the whole file |
| `motion` | text | optional label `A-B` between two targets; one value for the whole file |

Kinematics come as encoder angles (``q1, q2, q3``) or as the pose (``x, y, phi``); when both
are present, the encoder angles are used. The world frame: origin midway between the shoulders,
x to the subject's right, y forward, z up; ``phi`` is the angle of the object's x axis (from the
left palm to the right palm) from the world's x axis, counter-clockwise seen from above.

A sensor frame has its x axis along the palm normal into the handle and z up (the palm frame's
axes: ``fl_x`` is the left palm's normal force ``fn``, positive when pushing); its origin is
placed by the handle model (``sensor_left``, ``sensor_right`` in the object frame of
``models/handles.toml``). Empty cells, NaN or infinite values in a used column, a time column
that is not increasing or changes its rate, and one sensor without the other are refused with
the file, column and row named.
"""

from __future__ import annotations

from ..errors import InputError

SENSOR_COLUMNS = {
    side: [f"f{side[0]}_{a}" for a in "xyz"] + [f"m{side[0]}_{a}" for a in "xyz"]
    for side in ("left", "right")
}
"""The twelve sensor columns, per side: force x, y, z [N], then moment x, y, z [N m]."""
LABEL_COLUMNS = ("subject", "motion")  # text columns: one value per file
MAX_SAMPLE_STEP_S = 0.05
"""Longest sampling interval of a trial [s] (20 Hz; the analysis filters at 7.5 Hz)."""


class TrialError(InputError):
    """A trial file that cannot be analysed; the message names the file, column and row."""


__all__ = ["LABEL_COLUMNS", "MAX_SAMPLE_STEP_S", "SENSOR_COLUMNS", "TrialError"]
