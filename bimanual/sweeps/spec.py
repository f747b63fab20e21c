"""What a sweep runs: the grid of cases (subjects x motions x masses x mu x durations x costs).

A spec file is TOML; every key may be left out for its default, an unknown key is an error::

    nodes = 100                 # shooting intervals N of every solve
    solver = "ipopt"            # or "fatrop"
    compile = "auto"            # "auto", true or false: see bimanual.sweep (compile policy)
    fint = 10.0                 # interaction force at both ends [N]
    system = "system.json"      # template system (default: the shipped one)
    [grid]
    subject = ["models/subjects/default.toml", "tall.toml"]  # subject TOML files or globs
    motion = ["1-3", "2-3"]     # or ["all"]: the twelve motions between targets 1-4
    mass = [0.85, 1.95]         # handle mass [kg]
    mu = [1.0]                  # friction coefficient
    duration = [1.0]            # movement time [s]
    cost = ["torque_change", "min_jerk"]

Paths in the file are relative to the file. Defaults: no subject (the template system's own
arms), motion ``["1-3"]``, the template's handle mass and ``mu``, the target set's duration
(1.0 s), the cost ``"torque_change"``.
"""

from __future__ import annotations

import glob
import itertools
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from ..costs import parse_cost
from ..errors import InputError
from ..options import check_nodes
from ..readers import read_toml
from ..task import target_set

TOP_KEYS = ("nodes", "solver", "compile", "fint", "system", "grid")
GRID_KEYS = ("subject", "motion", "mass", "mu", "duration", "cost")
CASE_COLUMNS = ("subject", "motion", "mass", "mu", "duration", "cost")


def all_motions() -> list[str]:
    """The twelve ordered motions between the shipped targets: ``1-2, 1-3, ..., 4-3``."""
    targets = sorted(target_set()["targets"])
    return [f"{a}-{b}" for a, b in itertools.permutations(targets, 2)]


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


def _numbers(values: Any, name: str, positive: bool = True) -> tuple[float, ...]:
    values = values if isinstance(values, (list, tuple)) else [values]
    out = []
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise InputError(f"sweep spec: {name} must hold finite numbers, got {v!r}")
        if (positive and v <= 0) or v < 0:
            raise InputError(f"sweep spec: {name} must hold numbers > 0 (mu >= 0), got {v!r}")
        out.append(float(v))
    return tuple(out)


def _strings(values: Any, name: str) -> tuple[str, ...]:
    values = [values] if isinstance(values, (str, Path)) else list(values)
    if not all(isinstance(v, (str, Path)) for v in values):
        raise InputError(f"sweep spec: {name} must hold strings, got {values!r}")
    return tuple(str(v) for v in values)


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
        fint: interaction force at both ends [N].
        system: a ``system.json`` template (``None``: the template passed to `sweep`).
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
    fint: float = 10.0
    system: str | None = None
    base_dir: str = field(default=".")

    def __post_init__(self) -> None:
        motions = self.motions
        if isinstance(motions, str) or list(motions) == ["all"]:
            if motions not in ("all", ["all"], ("all",)):
                motions = [motions]
            else:
                motions = all_motions()
        set_ = object.__setattr__
        set_(self, "motions", _strings(motions, "motion"))
        if self.subjects is not None:
            set_(self, "subjects", _strings(self.subjects, "subject"))
        set_(self, "costs", _strings(self.costs, "cost"))
        for name in ("masses", "mu", "durations"):
            value = getattr(self, name)
            if value is not None:
                set_(self, name, _numbers(value, name, positive=name != "mu"))
        try:
            set_(self, "nodes", check_nodes(self.nodes))
        except InputError as error:
            raise InputError(f"sweep spec: {error}") from None
        if self.compile not in ("auto", True, False):
            raise InputError(
                f"sweep spec: compile must be 'auto', true or false, not {self.compile!r}"
            )
        if self.solver not in ("ipopt", "fatrop"):
            raise InputError(f"sweep spec: solver must be 'ipopt' or 'fatrop', not {self.solver!r}")
        _numbers(self.fint, "fint")
        for motion in self.motions:
            parts = motion.split("-")
            targets = target_set()["targets"]
            if len(parts) != 2 or parts[0] == parts[1] or not set(parts) <= set(targets):
                raise InputError(
                    f"sweep spec: motion {motion!r} is not START-GOAL between targets "
                    f"{', '.join(sorted(targets))} (or 'all')"
                )
        for cost in self.costs:
            parse_cost(cost)  # raises InputError naming the cost

    @classmethod
    def from_toml(cls, path: str | Path) -> SweepSpec:
        """Read a spec file (see the module's docstring for every key)."""
        path = Path(path)
        table = read_toml(path)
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
        values.update({k: v for k, v in table.items() if k != "grid"})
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

    def system_path(self) -> Path | None:
        if self.system is None:
            return None
        path = Path(self.system)
        return path if path.is_absolute() else Path(self.base_dir) / path

    def cases(self, subjects: list[str], mass: float, mu: float) -> list[Case]:
        """Every case of the grid; ``subjects`` are the labels, ``mass``/``mu`` the defaults."""
        default = lambda values, value: (value,) if values is None else values  # noqa: E731
        product = itertools.product(
            subjects,
            self.motions,
            default(self.masses, mass),
            default(self.mu, mu),
            default(self.durations, target_set()["duration_s"]),
            self.costs,
        )
        cases = [Case(*values) for values in product]
        if not cases:
            empty = [k for k in ("subjects", "motions", "masses", "mu", "durations", "costs")]
            empty = [k for k in empty if getattr(self, k) is not None and not getattr(self, k)]
            raise InputError(f"sweep spec: the grid is empty ({', '.join(empty)} has no value)")
        return cases

    def settings(self) -> dict[str, Any]:
        """What every case shares: a resumed sweep must have the same (grid may differ)."""
        return {"nodes": self.nodes, "solver": self.solver, "fint": self.fint}

    def to_dict(self) -> dict[str, Any]:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}
