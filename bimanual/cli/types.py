"""Argument types of the command line: every count and physical number checked at the edge.

Each option that takes a number is declared with one of these types, so that argparse refuses
a bad value before any work, in one line naming the flag and the range::

    bimanual: error: argument --nodes: must be an integer in [10, 2000], got '0'

`integer` and `number` are the two factories; `RANGES` is the table of the bounds the commands
use (one place to read them, and the fuzz test of ``tests/test_fuzz.py`` draws from it). The
models check their inputs again (a value from Python or a file goes through the same checks),
but from the command line nothing reaches them that these types refuse.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from dataclasses import dataclass

from ..handle import OBJECT_DAMPING_RANGE
from ..option_checks import ARM_PAIR_HIGH, NODES_RANGE

MAX_TRIALS = 1000
"""Trials one ``simulate-trials`` run may write (about 0.1 s and 80 kB each: two minutes)."""
MAX_BOOTSTRAP = 100_000
"""Bootstrap resamples of an identification (each one refits the error grid: cheap)."""
MAX_SEED = 2**32 - 1
"""Seeds are those of NumPy's generators: 0 to 2^32 - 1."""


@dataclass(frozen=True)
class Range:
    """Bounds of a number: ``low <= value <= high``, open at an end where ``*_open``."""

    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False
    high_open: bool = False
    unit: str = ""

    def holds(self, value: float) -> bool:
        above = value > self.low if self.low_open else value >= self.low
        below = value < self.high if self.high_open else value <= self.high
        return math.isfinite(value) and above and below

    def text(self) -> str:
        low, high = _shown(self.low), _shown(self.high)
        if self.high == math.inf:
            bound = f"> {low}" if self.low_open else f">= {low}"
        elif self.low == -math.inf:
            bound = f"< {high}" if self.high_open else f"<= {high}"
        else:
            bound = f"{'(' if self.low_open else '['}{low}, {high}{')' if self.high_open else ']'}"
            bound = f"in {bound}"
        return f"{bound}{' ' + self.unit if self.unit else ''}"


def _shown(value: float) -> str:
    """A bound as text: integers in full (2^32 - 1 is 4294967295), others as ``:g``."""
    if math.isfinite(value) and float(value).is_integer() and abs(value) < 1e15:
        return str(int(value))
    return f"{value:g}"


def integer(low: int, high: int) -> Callable[[str], int]:
    """An argparse type: an integer in ``[low, high]``."""

    def parse(text: str) -> int:
        try:
            value = int(text.strip())
        except ValueError:
            value = None
        if value is None or not low <= value <= high:
            raise argparse.ArgumentTypeError(f"must be an integer in [{low}, {high}], got {text!r}")
        return value

    parse.__name__ = "integer"
    parse.range = Range(low, high)  # type: ignore[attr-defined]
    return parse


def number(bounds: Range = Range()) -> Callable[[str], float]:
    """An argparse type: a finite number within ``bounds`` (never NaN or infinity)."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not bounds.holds(value):
            kind = "a finite number" if bounds == Range() else f"a number {bounds.text()}"
            raise argparse.ArgumentTypeError(f"must be {kind}, got {text!r}")
        return value

    parse.__name__ = "number"
    parse.range = bounds  # type: ignore[attr-defined]
    return parse


def arm_pair(bounds: Range) -> Callable[[str], tuple[float, float]]:
    """An argparse type: ``B`` (both arms) or ``BL,BR`` (left, right), each within ``bounds``."""

    def parse(text: str) -> tuple[float, float]:
        parts = text.split(",")
        try:
            values = [float(part) for part in parts]
        except ValueError:
            values = []
        if len(values) == 1:
            values = values * 2
        if len(values) != 2 or not all(bounds.holds(v) for v in values):
            raise argparse.ArgumentTypeError(
                f"must be one number or LEFT,RIGHT, each {bounds.text()}, got {text!r}"
            )
        return values[0], values[1]

    parse.__name__ = "arm pair"
    parse.range = bounds  # type: ignore[attr-defined]
    return parse


POSITIVE = Range(0.0, low_open=True)
NODES = integer(*NODES_RANGE)
SEED = integer(0, MAX_SEED)
HANDLE_MASS = number(Range(0.0, 100.0, low_open=True, unit="kg"))
OBJECT_DAMPING = number(Range(*OBJECT_DAMPING_RANGE, unit="N s/m"))
VISCOSITY = arm_pair(Range(0.0, ARM_PAIR_HIGH["viscosity"], unit="N m s/rad"))
ARM_WEIGHTS = arm_pair(Range(0.0, ARM_PAIR_HIGH["arm_weights"]))
FRICTION = number(Range(0.0, 10.0, low_open=True))


def grip_parameter(name: str) -> Callable[[str], float]:
    """The argparse type of a grip model's parameter, its range that of `bimanual.grip_models`."""
    from ..grip_models import parameter

    p = parameter(name)
    return number(Range(p.low, p.high, low_open=p.low_open, high_open=p.high_open, unit=p.unit))


DURATION = number(Range(0.0, 60.0, low_open=True, unit="s"))
FORCE = number(Range(0.0, 1e4, unit="N"))
TORQUE_LIMIT = number(Range(0.0, 1e4, low_open=True, unit="N m"))
CUTOFF = number(Range(0.0, 1e4, low_open=True, unit="Hz"))
TOLERANCE = number(Range(0.0, 1.0, low_open=True, unit="m"))
FACETS = integer(4, 1024)
WEIGHT = number(Range(0.0, 1e6))
TRIALS = integer(1, MAX_TRIALS)
BOOTSTRAP = integer(1, MAX_BOOTSTRAP)
RESOLUTION = integer(2, 100)
WORKERS = integer(1, 256)
SKEW = number(Range(-0.5, 0.5, low_open=True))
FINITE = number()
STATURE = number(Range(0.5, 2.5, unit="m"))
BODY_MASS = number(Range(10.0, 400.0, unit="kg"))
