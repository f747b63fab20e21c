"""What a sweep runs: the grid of cases (subjects x motions x masses x mu x durations x costs).

A spec file is TOML; every key may be left out for its default, an unknown key is an error::

    nodes = 100                 # shooting intervals N of every solve
    solver = "ipopt"            # or "fatrop"
    compile = "auto"            # "auto", true or false: see bimanual.sweep (compile policy)
    fint = 10.0                 # interaction force at both ends [N]
    viscosity = [0.5, 0.5]      # joint viscosity of commanded_torque_change [N m s/rad]
    arm_weights = [1.0, 1.0]    # weights of the left and right arm's per-arm cost terms
    grip = "stop"               # grip model (bimanual.grip_models), with its parameters:
    reaction_time = 0.2         # e.g. stop's [s]; without fint, the ends at the model's least
    system = "system.json"      # template system (default: the shipped one)
    targets = "targets.toml"    # target set of the motions (default: the shipped 1-4)
    [grid]
    subject = ["models/subjects/default.toml", "tall.toml"]  # subject TOML files or globs
    motion = ["1-3", "2-3"]     # or ["all"]: the twelve motions between targets 1-4
    mass = [0.85, 1.95]         # handle mass [kg]
    mu = [1.0]                  # friction coefficient
    duration = [1.0]            # movement time [s]
    cost = ["torque_change", "min_jerk"]

Paths in the file are relative to the file. Defaults: no subject (the template system's own
arms), motion ``["1-3"]``, the template's handle mass and ``mu``, the target set's duration
(1.0 s), the cost ``"torque_change"``, no viscosity and arm weights (1, 1) (both are checked as
`bimanual.OcpOptions` fields and against every cost of the grid, `bimanual.costs`). The
manipulandum's drag is the template system's (``object.object_damping`` of its
``system.json``).

Every field is checked when the spec is made, with an `InputError` naming the field: its type,
the numbers' ranges (mass > 0 kg, ``mu`` in [0, `bimanual.system.MAX_MU`], durations in
`bimanual.ocp.DURATION_RANGE_S`, ``fint`` in (0, `bimanual.ocp.MAX_FINT_N`]), a value given
twice, and the size of the grid: at most `MAX_CASES` cases, counted as the product of the
axes' lengths (the grid is never expanded to count it).
"""

from __future__ import annotations

import contextlib
import glob
import itertools
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from ..costs import check_cost_options, parse_cost
from ..errors import InputError
from ..grip_models import PARAMETER_NAMES as GRIP_PARAMETER_NAMES
from ..options import OcpOptions, check_nodes
from ..readers import read_toml
from ..targets import TargetSet, resolve_targets

MAX_CASES = 100_000
"""Cases of one sweep at most: a results table of 10^5 rows is rewritten after every group, and
a grid far larger is a typo more often than a plan (split it into several sweeps)."""

TOP_KEYS = (
    "nodes",
    "solver",
    "compile",
    "fint",
    "system",
    "targets",
    "viscosity",
    "arm_weights",
    "grip",
    *GRIP_PARAMETER_NAMES,
    "grid",
)
GRID_KEYS = ("subject", "motion", "mass", "mu", "duration", "cost")
CASE_COLUMNS = ("subject", "motion", "mass", "mu", "duration", "cost")


def all_motions(targets: TargetSet | None = None) -> list[str]:
    """The ordered motions between the targets (of the shipped set: ``1-2, 1-3, ..., 4-3``)."""
    return resolve_targets(targets).motions()


@dataclass(frozen=True)
class Case:
    """One solve of a sweep: the grid values (``subject`` is the subject's label)."""

    subject: str
    motion: str
    mass: float
    mu: float
    duration: float
    cost: str

    @property
    def key(self) -> str:
        """Identity of the case in a results table (resumed sweeps skip finished keys)."""
        return "|".join(
            [self.subject, self.motion, repr(self.mass), repr(self.mu), repr(self.duration)]
            + [self.cost]
        )


def _values(values: Any, name: str) -> list[Any]:
    """A grid axis as a list: one value or a list of values, none given twice."""
    values = list(values) if isinstance(values, (list, tuple)) else [values]
    seen: set = set()
    for value in values:
        with contextlib.suppress(TypeError):  # unhashable: the type check refuses it
            if value in seen:
                raise InputError(f"sweep spec: {name} holds {value!r} twice")
            seen.add(value)
    return values


def _numbers(
    values: Any, name: str, low: float, high: float, low_open: bool, unit: str = ""
) -> tuple[float, ...]:
    """Finite numbers in ``(low, high]`` (``low_open``) or ``[low, high]``."""
    out = []
    if math.isinf(high):
        shown = f"{'>' if low_open else '>='} {low:g}{unit}"
    else:
        shown = f"in {'(' if low_open else '['}{low:g}, {high:g}]{unit}"
    for v in _values(values, name):
        number = not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v)
        if not number or v > high or v < low or (low_open and v == low):
            raise InputError(f"sweep spec: {name}: {v!r} is not a finite number {shown}")
        out.append(float(v))
    return tuple(out)


def _strings(values: Any, name: str) -> tuple[str, ...]:
    values = _values(str(values) if isinstance(values, Path) else values, name)
    if not all(isinstance(v, (str, Path)) for v in values):
        bad = next(v for v in values if not isinstance(v, (str, Path)))
        raise InputError(f"sweep spec: {name} must be a string or a list of strings, got {bad!r}")
    return tuple(str(v) for v in values)


def _limits() -> dict[str, tuple[float, float, bool, str]]:
    """Each number's range, from the modules that own the rules (imported when needed)."""
    from ..ocp import DURATION_RANGE_S, MAX_FINT_N
    from ..system import MAX_MU

    return {
        "mass": (0.0, math.inf, True, " kg"),
        "mu": (0.0, MAX_MU, False, ""),
        "duration": (*DURATION_RANGE_S, False, " s"),
        "fint": (0.0, MAX_FINT_N, True, " N"),
    }


@dataclass(frozen=True)
class SweepSpec:
    """The grid of a sweep and the settings every solve shares.

    Args:
        subjects: subject TOML files or glob patterns (relative to ``base_dir``); ``None``: the
            template system's own arms.
        motions: ``"all"`` (the twelve motions) or motions such as ``["1-3", "2-3"]``.
        masses: handle masses [kg]; ``None``: the template's.
        mu: friction coefficients; ``None``: the template's.
        durations: movement times [s]; ``None``: the target set's (1.0 s).
        costs: cost names or weighted sums (see `bimanual.costs`).
        nodes: shooting intervals ``N``.
        solver: ``"ipopt"`` or ``"fatrop"``.
        compile: ``"auto"`` (compile an NLP only when enough cases share it), ``True`` or
            ``False``.
        fint: interaction force at both ends [N]; ``None`` (a spec with a ``grip`` and no
            ``fint``): the least the grip model admits at rest.
        grip: the grip model (`bimanual.grip_models`), ``None`` for the default Coulomb cones.
        grip_parameters: its parameters by option name (``reaction_time``, ...).
        system: a ``system.json`` template (``None``: the template passed to `sweep`).
        targets: a target file (relative to ``base_dir``) the motions run between (``None``:
            the shipped set); its ``duration_s`` is the default duration.
        viscosity: ``(B_left, B_right)`` of the cost ``commanded_torque_change`` [N m s/rad].
        arm_weights: ``(w_left, w_right)`` of the per-arm cost terms.
        base_dir: folder the relative paths start from (a spec file's folder).
    """

    subjects: tuple[str, ...] | None = None
    motions: tuple[str, ...] | str = ("1-3",)
    masses: tuple[float, ...] | None = None
    mu: tuple[float, ...] | None = None
    durations: tuple[float, ...] | None = None
    costs: tuple[str, ...] = ("torque_change",)
    nodes: int = 100
    solver: str = "ipopt"
    compile: bool | str = "auto"
    fint: float | None = 10.0
    system: str | None = None
    targets: str | None = None
    viscosity: tuple[float, float] | None = None
    arm_weights: tuple[float, float] | None = None
    grip: str | None = None
    grip_parameters: dict[str, float] = field(default_factory=dict)
    base_dir: str = field(default=".")

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if self.targets is not None and not isinstance(self.targets, (str, Path)):
            raise InputError(f"sweep spec: targets must be a file name, got {self.targets!r}")
        target_set = self.target_set()
        all_ = self.motions in ("all", ["all"], ("all",))
        motions = target_set.motions() if all_ else self.motions
        set_(self, "motions", _strings(motions, "motion"))
        if self.subjects is not None:
            set_(self, "subjects", _strings(self.subjects, "subject"))
        set_(self, "costs", _strings(self.costs, "cost"))
        # first the size (a 10^6-case grid is refused at once): each subject pattern matches
        # one file at least, or `subject_files` refuses it
        self.check_size(len(self.subjects) if self.subjects is not None else 1)
        limits = _limits()
        for name, key in (("masses", "mass"), ("mu", "mu"), ("durations", "duration")):
            value = getattr(self, name)
            if value is not None:
                set_(self, name, _numbers(value, key, *limits[key]))
        try:
            set_(self, "nodes", check_nodes(self.nodes))
        except InputError as error:
            raise InputError(f"sweep spec: {error}") from None
        if not (isinstance(self.compile, bool) or self.compile == "auto"):
            raise InputError(
                f"sweep spec: compile must be 'auto', true or false, not {self.compile!r}"
            )
        if self.solver not in ("ipopt", "fatrop"):
            raise InputError(f"sweep spec: solver must be 'ipopt' or 'fatrop', not {self.solver!r}")
        if isinstance(self.fint, (list, tuple)):
            raise InputError(f"sweep spec: fint must be one number [N], got {self.fint!r}")
        if self.fint is not None or self.grip is None:
            set_(self, "fint", _numbers(self.fint, "fint", *limits["fint"])[0])
        if self.grip is not None or self.grip_parameters:
            from ..options import PLANAR

            try:
                PLANAR.resolve(OcpOptions(grip=self.grip, **self.grip_parameters))
            except (InputError, TypeError) as error:
                raise InputError(f"sweep spec: {error}") from None
        if self.system is not None and not isinstance(self.system, (str, Path)):
            raise InputError(f"sweep spec: system must be a file name, got {self.system!r}")
        targets = target_set.targets
        for motion in self.motions:
            parts = motion.split("-")
            if len(parts) != 2 or parts[0] == parts[1] or not set(parts) <= set(targets):
                raise InputError(
                    f"sweep spec: motion {motion!r} is not START-GOAL between targets "
                    f"{', '.join(sorted(targets))} (or 'all')"
                )
        try:
            checked = OcpOptions(viscosity=self.viscosity, arm_weights=self.arm_weights)
        except InputError as error:
            raise InputError(f"sweep spec: {error}") from None
        set_(self, "viscosity", checked.viscosity)
        set_(self, "arm_weights", checked.arm_weights)
        for cost in self.costs:
            try:
                check_cost_options(parse_cost(cost), self.viscosity, self.arm_weights)
            except InputError as error:
                raise InputError(f"sweep spec: cost {cost!r}: {error}") from None

    def axes(self, subjects: int) -> dict[str, int]:
        """The number of values on each axis of the grid (a default counts as one value)."""

        def count(values: Any) -> int:  # also before the numbers are checked
            return len(values) if isinstance(values, (list, tuple)) else 1

        return {
            "subject": subjects,
            "motion": len(self.motions),
            "mass": count(self.masses),
            "mu": count(self.mu),
            "duration": count(self.durations),
            "cost": len(self.costs),
        }

    def check_size(self, subjects: int) -> int:
        """The number of cases with ``subjects`` subjects: computed from the axes' lengths, the
        grid is not expanded; an empty grid or one of more than `MAX_CASES` cases is an
        `InputError` (giving the count)."""
        axes = self.axes(subjects)
        total = math.prod(axes.values())
        if total == 0:
            empty = ", ".join(name for name, n in axes.items() if n == 0)
            raise InputError(f"sweep spec: the grid is empty ({empty} has no value)")
        if total > MAX_CASES:
            plural = {"subject": "subjects", "motion": "motions", "mass": "masses"}
            plural.update(duration="durations", cost="costs")
            listed = " x ".join(f"{n} {plural.get(k, k)}" for k, n in axes.items() if n > 1)
            raise InputError(
                f"sweep spec: the grid has {total:,} cases ({listed}), more than the limit of "
                f"{MAX_CASES:,} cases of one sweep; split it into several sweeps"
            )
        return total

    @classmethod
    def from_toml(cls, path: str | Path) -> SweepSpec:
        """Read a spec file (see the module's docstring for every key)."""
        path = Path(path)
        table = read_toml(path)  # a missing, binary or malformed file: an InputError naming it
        unknown = sorted(set(table) - set(TOP_KEYS))
        if unknown:
            raise InputError(
                f"{path}: unknown key(s) {', '.join(unknown)}; known: {', '.join(TOP_KEYS)}"
            )
        grid = table.get("grid", {})
        if not isinstance(grid, dict):
            raise InputError(f"{path}: [grid] must be a table")
        unknown = sorted(set(grid) - set(GRID_KEYS))
        if unknown:
            raise InputError(
                f"{path}: unknown key(s) in [grid]: {', '.join(unknown)}; "
                f"known: {', '.join(GRID_KEYS)}"
            )
        names = {"subject": "subjects", "motion": "motions", "mass": "masses"}
        names.update({"duration": "durations", "cost": "costs", "mu": "mu"})
        values: dict[str, Any] = {names[k]: v for k, v in grid.items()}
        values.update(
            {k: v for k, v in table.items() if k != "grid" and k not in GRIP_PARAMETER_NAMES}
        )
        values["grip_parameters"] = {k: table[k] for k in GRIP_PARAMETER_NAMES if k in table}
        if "grip" in table and "fint" not in table:
            values["fint"] = None  # the ends at the grip model's least at rest
        return cls(**values, base_dir=str(path.resolve().parent))

    def subject_files(self) -> list[Path]:
        """The subject files, globs expanded (sorted), relative paths from ``base_dir``."""
        files: list[Path] = []
        for pattern in self.subjects or ():
            full = Path(pattern) if Path(pattern).is_absolute() else Path(self.base_dir) / pattern
            if glob.has_magic(str(full)):
                matches = sorted(Path(p) for p in glob.glob(str(full)))
                if not matches:
                    raise InputError(f"sweep spec: subject pattern {pattern!r} matches no file")
                files += matches
            else:
                if not full.is_file():
                    raise InputError(f"sweep spec: subject file {full} not found")
                files.append(full)
        stems = [f.stem for f in files]
        twice = sorted({s for s in stems if stems.count(s) > 1})
        if twice:
            raise InputError(f"sweep spec: two subject files share the name {twice[0]!r}")
        return files

    def target_set(self) -> TargetSet:
        """The spec's target set: its ``targets`` file (from ``base_dir``), else the shipped."""
        if self.targets is None:
            return resolve_targets(None)
        path = Path(self.targets)
        return resolve_targets(path if path.is_absolute() else Path(self.base_dir) / path)

    def system_path(self) -> Path | None:
        if self.system is None:
            return None
        path = Path(self.system)
        return path if path.is_absolute() else Path(self.base_dir) / path

    def cases(self, subjects: list[str], mass: float, mu: float) -> list[Case]:
        """Every case of the grid; ``subjects`` are the labels, ``mass``/``mu`` the defaults.

        Raises:
            InputError: the grid is empty or holds more than `MAX_CASES` cases (counted first).
        """
        self.check_size(len(subjects))
        default = lambda values, value: (value,) if values is None else values  # noqa: E731
        product = itertools.product(
            subjects,
            self.motions,
            default(self.masses, mass),
            default(self.mu, mu),
            default(self.durations, self.target_set().duration_s),
            self.costs,
        )
        return [Case(*values) for values in product]

    def settings(self) -> dict[str, Any]:
        """What every case shares: a resumed sweep must have the same (grid may differ)."""
        settings = {"nodes": self.nodes, "solver": self.solver, "fint": self.fint}
        for name in ("viscosity", "arm_weights"):  # only when given: older sweeps resume
            if getattr(self, name) is not None:
                settings[name] = list(getattr(self, name))
        if self.grip is not None:
            settings["grip"] = self.grip
        if self.targets is not None:  # the poses, not the file's name: a resume compares them
            settings["targets"] = self.target_set().to_json()
        settings.update(self.grip_parameters)
        return settings

    def to_dict(self) -> dict[str, Any]:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}
