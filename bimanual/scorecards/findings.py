"""The paper's findings, each held against a model by one rule.

A model's solves are reduced to *traces* (`Trace`: arrays by node of one motion) and every
finding is a short function of the traces that returns ``(model_value, holds, detail)``.
Numbers quoted as the paper's say where in the paper they stand; thresholds that the paper does
not give are the toolkit's and are named constants here.

==================================  ============================================================
finding                             rule (model value; holds when)
==================================  ============================================================
table1_2-3_radius_m (and 3-2,       signed radius of the least-squares circle through the
4-1, 1-4)                           handle's path (`bimanual.path_metrics`, counter-clockwise
                                    positive) [m]; holds when its sign is Table 1's and its
                                    magnitude lies in the subjects' range S1-S4 widened by
                                    `RADIUS_WIDENING` (50 %) of the range's ends. A straight
                                    path has an infinite radius and does not hold.
straightest_is_1-3                  path deviation (largest distance from the chord) of 1-3 over
                                    the least of the other nine non-sagittal motions; holds < 1.
sagittal_spread_below_frontal       mean path deviation of 1-4, 4-1 over that of 2-3, 3-2;
                                    holds < 1 (section 4: spread < 0.01 m sagittal, < 0.05 m
                                    frontal).
fint_speed_correlation_min          least, over the twelve motions, of the Pearson correlation
                                    of the handle's speed and fint over the nodes; holds > 0.
fint_rises_4-1                      normalised time t/T of fint's peak in 4-1; holds when the
                                    peak exceeds the start by `RISE_FRACTION` of the start and
                                    lies in the second half (the rise runs "through a larger
                                    part of the motion", Fig. 9).
fint_rises_then_falls_1-4           normalised time of fint's peak in 1-4; holds when the peak
                                    exceeds the start by `RISE_FRACTION` and lies in the first
                                    half, a fall following (Fig. 10).
fint_higher_near_body               Pearson correlation of fint and y (distance from the body)
                                    over the nodes of 1-4 and 4-1 together; holds < 0.
shear_ratio_max                     largest ``|ft_left - ft_right| / fint`` over the nodes of the
                                    twelve motions; holds < `SHEAR_RATIO_LIMIT` (0.05; section 4:
                                    the tangential component is "negligible").
left_palm_first_1-3                 ``min(mean_first, -mean_second)`` of ``fn_left - fn_right``
                                    over the first and second half of 1-3 [N]; holds > 0 (the
                                    pushing palm first, the braking one after, Fig. 12b).
grip_load_ratio                     peak fint over peak resultant force ``F_R`` (weight
                                    included) in 2-3, the paper's example; holds within
                                    [`GRIP_LOAD_RANGE`] = [0.5, 2], the paper's "around 1" (peak
                                    fint 8-11 N, F_R about 10 N; discussion) and well below the
                                    3-7 of precision grasping.
heavy_handle_raises_fint            mean fint of the 1.95 kg handle minus that of the 0.85 kg
                                    one over 4-1 and 1-4 with fint free at both ends [N];
                                    holds > 0 (section 4.3, Fig. 15). Free ends: 10 N cannot
                                    hold the heavy handle (each palm carries 9.56 N of weight,
                                    and needs fn >= 9.56 N with mu = 1).
==================================  ============================================================

Table 1's signs and the toolkit's counter-clockwise-positive reading: the paper does not state
its convention; with the shipped targets (2 left of 3, 1 near the body) the toolkit reads the
table as counter-clockwise positive, as `bimanual.experiment` does (frontal motions bow forward,
sagittal ones to the subject's left) — a reading, not the paper's statement.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from ..path_metrics import max_perpendicular_deviation, signed_radius_of_curvature

TABLE1_M = {
    "2-3": (-0.53, -0.48, -0.45, -0.46),
    "3-2": (0.53, 0.57, 0.61, 0.59),
    "4-1": (0.49, 0.50, 0.50, 0.49),
    "1-4": (-0.52, -0.51, -0.52, -0.51),
}
"""The paper's Table 1: signed radius of curvature [m] of subjects S1-S4 by motion."""

RADIUS_WIDENING = 0.5
"""The subjects' range of |radius| widened by 50 % of its ends: [0.5 min, 1.5 max]."""
RISE_FRACTION = 0.02
"""A rise of fint counts when its peak exceeds the start value by 2 % of it."""
SHEAR_RATIO_LIMIT = 0.05
"""Internal shear below 5 % of fint is negligible (the paper: "negligible", section 4)."""
GRIP_LOAD_RANGE = (0.5, 2.0)
"""Peak fint over peak resultant: within a factor 2 of the paper's "around 1"."""

SAGITTAL = ("1-4", "4-1")
FRONTAL = ("2-3", "3-2")
HEAVY_MOTIONS = ("4-1", "1-4")
"""The motions of the paper's Fig. 15 (heavy handle), solved with both handles, fint free."""


@dataclass
class Trace:
    """One solved motion of a model, by node: what the rules read.

    Arrays: ``t`` [s], ``xy`` handle centre path (n x 2) [m], ``speed`` [m/s], ``fint``,
    ``fn_left``, ``fn_right``, ``ft_left``, ``ft_right``, ``resultant`` (magnitude of the
    palms' total force on the handle, weight included) [N].
    """

    motion: str
    t: np.ndarray
    xy: np.ndarray
    speed: np.ndarray
    fint: np.ndarray
    fn_left: np.ndarray
    fn_right: np.ndarray
    ft_left: np.ndarray
    ft_right: np.ndarray
    resultant: np.ndarray

    @classmethod
    def from_solution(cls, solution) -> Trace:
        f = solution.forces
        horizontal = np.hypot(f.fn_left - f.fn_right, f.ft_left + f.ft_right)
        return cls(
            motion=solution.task.name,
            t=np.asarray(solution.t, float),
            xy=np.asarray(solution.p[:, :2], float),
            speed=np.hypot(solution.pd[:, 0], solution.pd[:, 1]),
            fint=np.asarray(f.fint, float),
            fn_left=np.asarray(f.fn_left, float),
            fn_right=np.asarray(f.fn_right, float),
            ft_left=np.asarray(f.ft_left, float),
            ft_right=np.asarray(f.ft_right, float),
            resultant=np.hypot(horizontal, f.fz_left + f.fz_right),
        )


@dataclass(frozen=True)
class Outcome:
    """A rule's answer: the model's value, whether the finding holds, a word on why."""

    model_value: float
    holds: bool
    detail: str = ""


class MissingMotion(Exception):
    """A rule needs a motion the model did not solve."""


Traces = Mapping[str, Trace]
"""Traces by job key: the motion (``"1-3"``), or ``"4-1@heavy"`` / ``"4-1@light"`` for the
free-fint solves of `HEAVY_MOTIONS`."""


def _get(traces: Traces, key: str) -> Trace:
    if key not in traces:
        raise MissingMotion(key)
    return traces[key]


def pearson(a: np.ndarray, b: np.ndarray) -> float:
    """Pearson correlation of two arrays; NaN when either is constant."""
    a, b = np.asarray(a, float) - np.mean(a), np.asarray(b, float) - np.mean(b)
    scale = math.sqrt(float(a @ a) * float(b @ b))
    return float(a @ b) / scale if scale > 1e-300 else math.nan


def radius_outcome(radius: float | None, subjects: tuple[float, ...]) -> Outcome:
    """Sign of Table 1 and |radius| in the subjects' range widened by `RADIUS_WIDENING`."""
    if radius is None:
        return Outcome(math.inf, False, "straight path (infinite radius)")
    sign = math.copysign(1.0, subjects[0])
    magnitudes = [abs(v) for v in subjects]
    low = (1 - RADIUS_WIDENING) * min(magnitudes)
    high = (1 + RADIUS_WIDENING) * max(magnitudes)
    holds = math.copysign(1.0, radius) == sign and low <= abs(radius) <= high
    return Outcome(
        float(radius), bool(holds), f"|r| in [{low:.3f}, {high:.3f}] m, sign {sign:+.0f}"
    )


def _table1(motion: str) -> Callable[[Traces], Outcome]:
    def rule(traces: Traces) -> Outcome:
        radius = signed_radius_of_curvature(_get(traces, motion).xy)
        return radius_outcome(radius, TABLE1_M[motion])

    rule.__doc__ = f"Signed radius of {motion} against Table 1 (S1-S4)."
    return rule


def _deviation(traces: Traces, motion: str) -> float:
    return max_perpendicular_deviation(_get(traces, motion).xy)


def straightest_is_13(traces: Traces) -> Outcome:
    others = [m for m in traces if "@" not in m and m not in SAGITTAL and m != "1-3"]
    if len(others) < 9:
        missing = 9 - len(others)
        raise MissingMotion(f"{missing} of the nine other non-sagittal motions")
    deviations = {m: _deviation(traces, m) for m in others}
    nearest = min(deviations, key=deviations.get)
    ratio = _deviation(traces, "1-3") / max(deviations[nearest], 1e-12)
    return Outcome(ratio, ratio < 1, f"next straightest {nearest}")


def sagittal_below_frontal(traces: Traces) -> Outcome:
    sagittal = np.mean([_deviation(traces, m) for m in SAGITTAL])
    frontal = np.mean([_deviation(traces, m) for m in FRONTAL])
    ratio = float(sagittal / max(frontal, 1e-12))
    return Outcome(
        ratio, ratio < 1, f"sagittal {sagittal * 1e3:.2f} mm, frontal {frontal * 1e3:.2f} mm"
    )


def fint_speed_correlation_min(traces: Traces) -> Outcome:
    motions = [m for m in traces if "@" not in m]
    if len(motions) < 12:
        raise MissingMotion(f"{12 - len(motions)} of the twelve motions")
    values = {m: pearson(traces[m].speed, traces[m].fint) for m in motions}
    worst = min(values, key=lambda m: -math.inf if math.isnan(values[m]) else values[m])
    value = values[worst]
    return Outcome(value, bool(value > 0), f"least in {worst}")


def _peak(trace: Trace) -> tuple[float, bool]:
    """Normalised time of fint's peak, and whether the peak rises `RISE_FRACTION` above the start."""
    k = int(np.argmax(trace.fint))
    when = float((trace.t[k] - trace.t[0]) / (trace.t[-1] - trace.t[0]))
    rises = trace.fint[k] > trace.fint[0] * (1 + RISE_FRACTION)
    return when, bool(rises)


def fint_rises_41(traces: Traces) -> Outcome:
    when, rises = _peak(_get(traces, "4-1"))
    return Outcome(when, rises and when >= 0.5, "peak rises" if rises else "no rise")


def fint_rises_then_falls_14(traces: Traces) -> Outcome:
    when, rises = _peak(_get(traces, "1-4"))
    return Outcome(when, rises and when < 0.5, "peak rises" if rises else "no rise")


def fint_higher_near_body(traces: Traces) -> Outcome:
    fint = np.concatenate([_get(traces, m).fint for m in SAGITTAL])
    y = np.concatenate([_get(traces, m).xy[:, 1] for m in SAGITTAL])
    value = pearson(y, fint)
    return Outcome(value, bool(value < 0), "correlation of fint and y")


def shear_ratio_max(traces: Traces) -> Outcome:
    motions = [m for m in traces if "@" not in m]
    if not motions:
        raise MissingMotion("the twelve motions")
    ratios = {
        m: float(np.max(np.abs(t.ft_left - t.ft_right) / np.maximum(t.fint, 1e-9)))
        for m, t in ((m, traces[m]) for m in motions)
    }
    worst = max(ratios, key=ratios.get)
    return Outcome(ratios[worst], ratios[worst] < SHEAR_RATIO_LIMIT, f"largest in {worst}")


def left_palm_first_13(traces: Traces) -> Outcome:
    trace = _get(traces, "1-3")
    s = (trace.t - trace.t[0]) / (trace.t[-1] - trace.t[0])
    dominance = trace.fn_left - trace.fn_right
    first, second = float(np.mean(dominance[s < 0.5])), float(np.mean(dominance[s > 0.5]))
    value = min(first, -second)
    return Outcome(value, value > 0, f"fn_left - fn_right: {first:+.2f} N, then {second:+.2f} N")


def grip_load_ratio(traces: Traces) -> Outcome:
    trace = _get(traces, "2-3")
    ratio = float(np.max(trace.fint) / np.max(trace.resultant))
    low, high = GRIP_LOAD_RANGE
    return Outcome(ratio, low <= ratio <= high, f"peak F_R {np.max(trace.resultant):.2f} N")


def heavy_raises_fint(traces: Traces) -> Outcome:
    light = np.mean([np.mean(_get(traces, f"{m}@light").fint) for m in HEAVY_MOTIONS])
    heavy = np.mean([np.mean(_get(traces, f"{m}@heavy").fint) for m in HEAVY_MOTIONS])
    value = float(heavy - light)
    return Outcome(value, value > 0, f"mean fint {light:.2f} N -> {heavy:.2f} N")


@dataclass(frozen=True)
class Finding:
    """A finding of the paper: its name, what the paper says (and where), its rule."""

    name: str
    paper: str
    where: str
    rule: Callable[[Traces], Outcome] = field(repr=False)
    description: str = ""

    def evaluate(self, traces: Traces) -> tuple[Outcome, str, str]:
        """``(outcome, status, message)``: status ``ok``, or ``missing`` (a motion the model did
        not solve; the outcome is NaN and does not hold)."""
        try:
            return self.rule(traces), "ok", ""
        except MissingMotion as missing:
            return Outcome(math.nan, False), "missing", f"not solved: {missing}"

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "paper": self.paper,
            "where": self.where,
            "rule": self.description or (self.rule.__doc__ or "").strip(),
        }


def _radius_finding(motion: str) -> Finding:
    values = TABLE1_M[motion]
    return Finding(
        f"table1_{motion}_radius_m",
        f"{np.mean(values):+.3f}",
        "Table 1 (mean of S1-S4)",
        _table1(motion),
        f"signed radius of {motion} (CCW positive) [m]; holds: Table 1's sign and |r| in the "
        f"range of S1-S4 ({min(map(abs, values)):.2f}-{max(map(abs, values)):.2f} m) widened by "
        f"{RADIUS_WIDENING:.0%}",
    )


FINDINGS: tuple[Finding, ...] = (
    *(_radius_finding(m) for m in TABLE1_M),
    Finding(
        "straightest_is_1-3",
        "< 1",
        "section 4 (oblique motions), discussion",
        straightest_is_13,
        "path deviation of 1-3 over the least of the nine other non-sagittal; holds < 1",
    ),
    Finding(
        "sagittal_spread_below_frontal",
        "< 1 (0.01 m vs 0.05 m)",
        "section 4, Figs. 4-5",
        sagittal_below_frontal,
        "mean path deviation sagittal (1-4, 4-1) over frontal (2-3, 3-2); holds < 1",
    ),
    Finding(
        "fint_speed_correlation_min",
        "> 0",
        "section 4 (Force history), discussion",
        fint_speed_correlation_min,
        "least over the twelve motions of corr(speed, fint) over the nodes; holds > 0",
    ),
    Finding(
        "fint_rises_4-1",
        ">= 0.5 (late peak)",
        "section 4, Fig. 9",
        fint_rises_41,
        f"t/T of fint's peak in 4-1; holds: peak > start by {RISE_FRACTION:.0%}, t/T >= 0.5",
    ),
    Finding(
        "fint_rises_then_falls_1-4",
        "< 0.5 (peak, then fall)",
        "section 4, Fig. 10",
        fint_rises_then_falls_14,
        f"t/T of fint's peak in 1-4; holds: peak > start by {RISE_FRACTION:.0%}, t/T < 0.5",
    ),
    Finding(
        "fint_higher_near_body",
        "< 0",
        "section 4 (Force history)",
        fint_higher_near_body,
        "corr(y, fint) over the nodes of 1-4 and 4-1; holds < 0",
    ),
    Finding(
        "shear_ratio_max",
        f"< {SHEAR_RATIO_LIMIT} (negligible)",
        "section 4 (Force history)",
        shear_ratio_max,
        f"max |ft_left - ft_right| / fint over the twelve motions; holds < {SHEAR_RATIO_LIMIT}",
    ),
    Finding(
        "left_palm_first_1-3",
        "> 0",
        "section 4, Fig. 12b",
        left_palm_first_13,
        "min(mean first half, -mean second half) of fn_left - fn_right in 1-3 [N]; holds > 0",
    ),
    Finding(
        "grip_load_ratio",
        "about 1 (8-11 N / 10 N)",
        "discussion",
        grip_load_ratio,
        f"peak fint / peak resultant (weight included) in 2-3; holds in {list(GRIP_LOAD_RANGE)}",
    ),
    Finding(
        "heavy_handle_raises_fint",
        "> 0",
        "section 4.3, Fig. 15",
        heavy_raises_fint,
        "mean fint 1.95 kg minus 0.85 kg over 4-1, 1-4, fint free at the ends [N]; holds > 0",
    ),
)
"""The findings, in the order of the table and figure."""

FINDING_NAMES = tuple(f.name for f in FINDINGS)


def evaluate(traces: Traces) -> list[tuple[Finding, Outcome, str, str]]:
    """Every finding against one model's traces: ``(finding, outcome, status, message)``."""
    return [(finding, *finding.evaluate(traces)) for finding in FINDINGS]
