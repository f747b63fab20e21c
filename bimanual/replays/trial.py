"""A recorded trial's handle path for a replay, aligned with the prediction by normalised time.

The trial goes through the experiment pipeline (`bimanual.experiment.analyze_trial`: low-pass,
five-point derivative, onset and offset at 5 % of each significant component's peak speed), and
its handle position at normalised time ``s = t / T`` of the prediction is the filtered pose at
``onset + s (offset - onset)`` (paper eq. 1), so that both start and end together whatever the
trial's own duration.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

PATH_SAMPLES = 101
"""Points of the trial's whole path drawn from onset to offset."""


@dataclass(frozen=True)
class TrialPath:
    """A trial's handle path in the world's horizontal plane [m].

    Attributes:
        label: the trial's file name.
        path: ``PATH_SAMPLES x 2`` points ``(x, y)`` from onset to offset.
        onset: the movement's onset [s]; ``duration``: ``offset - onset`` [s].
        t, pose: the trial's sample times [s] and filtered poses ``[x, y, phi]``.
    """

    label: str
    path: np.ndarray
    onset: float
    duration: float
    t: np.ndarray
    pose: np.ndarray

    def at(self, fractions: np.ndarray) -> np.ndarray:
        """Handle ``(x, y)`` at normalised times ``fractions`` (``len x 2``) [m]."""
        times = self.onset + np.asarray(fractions, dtype=float) * self.duration
        return np.column_stack([np.interp(times, self.t, self.pose[:, j]) for j in (0, 1)])


def trial_path(trial: Any) -> TrialPath:
    """The `TrialPath` of a trial CSV file (a path), a `bimanual.experiment.Trial`, or an
    analysed `bimanual.experiment.TrialResult`. A file that cannot be read raises
    `bimanual.experiment.TrialError` naming it."""
    from ..experiment import Trial, TrialResult, analyze_trial, read_trial

    if isinstance(trial, (str, Path)):
        trial = read_trial(trial)
    if isinstance(trial, Trial):
        trial = analyze_trial(trial)
    if not isinstance(trial, TrialResult):
        from ..errors import InputError

        raise InputError(
            f"trial must be a trial file, a Trial or a TrialResult, got {type(trial).__name__}"
        )
    times = trial.onset + np.linspace(0.0, 1.0, PATH_SAMPLES) * trial.duration
    path = np.column_stack([np.interp(times, trial.t, trial.pose[:, j]) for j in (0, 1)])
    return TrialPath(trial.name, path, trial.onset, trial.duration, trial.t, trial.pose)
