"""The choices of the analysis pipeline (`bimanual.experiment.analysis`), with the paper's
defaults."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

from ..handle import Handle
from ..targets import TargetSet
from .signals import CUTOFF_HZ, FILTER_ORDER


@dataclass(frozen=True)
class AnalysisOptions:
    """Choices of the pipeline; the defaults are the paper's.

    Attributes:
        cutoff_hz: design cutoff of the Butterworth low-pass [Hz] (see `.signals`).
        order: its order.
        zero_phase: forward and backward (``filtfilt``) instead of causal.
        threshold: onset and offset at this fraction of each component's peak speed.
        points: samples of the normalised profiles.
        amplitude_threshold: without a motion, a component is significant when its measured
            amplitude exceeds this ``(x [m], y [m], phi [rad])``.
        handle: the handle model (sensor placement, palm distance).
        targets: the target set a trial's motion ``"A-B"`` refers to (``None``: the shipped
            set, or the session's own).
    """

    cutoff_hz: float = CUTOFF_HZ
    order: int = FILTER_ORDER
    zero_phase: bool = True
    threshold: float = 0.05
    points: int = 101
    amplitude_threshold: tuple[float, float, float] = (0.02, 0.02, 0.10)
    handle: Handle = field(default_factory=Handle)
    targets: TargetSet | None = None


def options_dict(options: AnalysisOptions) -> dict[str, Any]:
    """The options as JSON data (the handle and the target set as their own dictionaries)."""
    data = asdict(options)
    data["handle"] = options.handle.to_dict()
    data["targets"] = None if options.targets is None else options.targets.to_json()
    return data


__all__ = ["AnalysisOptions", "options_dict"]
