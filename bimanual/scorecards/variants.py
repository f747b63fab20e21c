"""Model variants of a scorecard, their spec file, and the solves a worker runs for them.

A *variant* is a name and keyword options (``bimanual.solve``'s ``cost`` and the fields of
`bimanual.OcpOptions`: ``grip``, ``safety_margin``, ``viscosity``, ...) together with changes of
the system: handle fields (``object_damping``, ``mass``, any field of `bimanual.Handle`, set
with `dataclasses.replace`; ``mass`` with `Handle.with_mass`, inertias scaled), ``mu``, and
``subject`` (a subject TOML file: the arms of other anthropometrics). The options go to
`bimanual.solve` as they are: what the solve does not know is refused there, by name.

A spec file is TOML, one table per variant, in order; ``paper`` (the paper's model, no keys)
is always first, added when the file leaves it out::

    [models.paper]
    [models.margin]
    grip = "margin"
    safety_margin = 0.3
    [models.damped]
    object_damping = 5.0       # N s/m on the handle

A variant that is refused (an unknown key, a value out of range, a handle field this build
does not have) or whose solves fail stays in the scorecard with its status and message.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..readers import read_toml

PAPER = "paper"
"""The reserved name of the paper's model (minimum torque change, the default options)."""
SYSTEM_KEYS = ("mu", "subject")
"""Keys of a variant that change the system rather than the handle or the solve."""
HANDLE_KEYS = ("object_damping", "mass")
"""Handle keys the scorecard names (any other field of `bimanual.Handle` is taken too)."""
SCORECARD_KEYS = ("nodes",)
"""Options that are the scorecard's, the same for every variant (``--nodes``)."""


@dataclass(frozen=True)
class Variant:
    """A model variant: ``name``, the solve's keyword ``options``, the ``system`` changes."""

    name: str
    options: dict[str, Any] = field(default_factory=dict)
    system: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def from_table(cls, name: str, table: dict[str, Any]) -> Variant:
        """Split a spec table into options and system changes (no check: see `prepare`)."""
        import bimanual

        handle_fields = {f.name for f in dataclasses.fields(bimanual.Handle)}
        system = {
            k: v
            for k, v in table.items()
            if k in SYSTEM_KEYS or k in HANDLE_KEYS or k in handle_fields
        }
        options = {k: _plain(v) for k, v in table.items() if k not in system}
        return cls(str(name), options, system)

    @property
    def parameters(self) -> dict[str, Any]:
        """Every key of the variant, as the scorecard's columns show them."""
        return {**self.options, **self.system}

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "options": self.options, "system": self.system}

    def handle_of(self, handle):
        """``handle`` with this variant's handle changes (an `InputError` naming a field the
        handle does not have)."""
        changes = {k: v for k, v in self.system.items() if k not in SYSTEM_KEYS}
        if "mass" in changes:
            handle = handle.with_mass(changes.pop("mass"))
        known = {f.name for f in dataclasses.fields(handle)}
        unknown = sorted(set(changes) - known)
        if unknown:
            raise InputError(
                f"{', '.join(unknown)}: not a field of the handle on this build "
                f"(its fields: {', '.join(sorted(known))})"
            )
        try:
            return dataclasses.replace(handle, **changes)
        except (TypeError, ValueError) as error:
            raise InputError(f"handle: {error}") from None

    def systems(self, base, heavy_handle) -> tuple[Any, Any]:
        """The variant's system, and the same with ``heavy_handle`` (with the variant's handle
        changes but its own mass)."""
        if "subject" in self.system:
            from ..system import BimanualSystem

            base = BimanualSystem.from_subject(
                self.system["subject"], handle=base.handle, mu=base.mu
            )
        changes = {"mu": self.system["mu"]} if "mu" in self.system else {}
        light = base.replace(handle=self.handle_of(base.handle), **changes)
        heavy_variant = dataclasses.replace(
            self, system={k: v for k, v in self.system.items() if k != "mass"}
        )
        heavy = base.replace(handle=heavy_variant.handle_of(heavy_handle), **changes)
        return light, heavy

    def check(self) -> None:
        """Refuse, before any solve, what is known to be wrong: a scorecard option, an unknown
        option, a bad value, an unknown cost (`InputError`s naming the key)."""
        from ..costs import parse_cost
        from ..options import PLANAR, gather_options

        for key in SCORECARD_KEYS:
            if key in self.options:
                raise InputError(f"{key} is the scorecard's (--nodes), not a variant's")
        options = dict(self.options)
        cost = options.pop("cost", "torque_change")
        parse_cost(cost)
        PLANAR.resolve(gather_options(None, **options))


def _plain(value: Any) -> Any:
    return tuple(value) if isinstance(value, list) else value


def read_spec(path: str | Path | None) -> list[Variant]:
    """The variants of a spec file (default: the shipped ``models/scorecard.toml``).

    Raises:
        InputError: the file cannot be read, has no ``[models]`` table, a variant is not a
            table, two share a name, or ``paper`` has keys.
    """
    from ..resources import model_path

    path = Path(path) if path is not None else model_path("scorecard.toml")
    data = read_toml(path, "scorecard spec")
    unknown = sorted(set(data) - {"models"})
    if unknown:
        raise InputError(f"{path}: unknown key(s) {', '.join(unknown)}; a spec holds [models.NAME]")
    models = data.get("models")
    if not isinstance(models, dict) or not models:
        raise InputError(f"{path}: no [models.NAME] table")
    return variants_from(models, str(path))


def variants_from(
    models: dict[str, Any] | list[Variant], label: str = "models", paper: bool = True
) -> list[Variant]:
    """Variants from ``{name: table}`` or a list of `Variant`; ``paper`` first (added unless
    ``paper`` is false)."""
    add_paper = paper
    if isinstance(models, dict):
        variants = []
        for name, table in models.items():
            if not isinstance(table, dict):
                raise InputError(f"{label}: model {name!r} must be a table of options")
            variants.append(Variant.from_table(name, table))
    else:
        variants = list(models)
    names = [v.name for v in variants]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise InputError(f"{label}: model name(s) given twice: {', '.join(repeated)}")
    paper = [v for v in variants if v.name == PAPER]
    if paper and paper[0].parameters:
        raise InputError(f"{label}: {PAPER!r} is the paper's model and takes no options")
    rest = [v for v in variants if v.name != PAPER]
    return [Variant(PAPER), *rest] if add_paper or paper else rest


# -- what a worker runs ---------------------------------------------------------------------


def trace_arrays(trace) -> dict[str, Any]:
    """A `findings.Trace` as plain data (it pickles either way; this keeps the rows small)."""
    return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in vars(trace).items()}


def run_jobs(group: dict[str, Any]) -> list[dict[str, Any]]:
    """Solve one variant's jobs (a row each: status, message, trace, solve numbers).

    ``group``: ``variant`` (a `Variant`), ``systems`` (``{"light": ..., "heavy": ...}``),
    ``jobs`` (``[(key, motion, handle, free_fint)]``), ``nodes``, ``warm_start`` (default
    true: a job starts from the latest solved job of the same motion and grip ends (given or
    free) before it in the group: the heavy handle's free-grip job from the light one's (from
    the given-grip solve, a free-grip job took more iterations than cold: 14 against 12 at
    N = 20), and from the cold guess again when that does not end solved; the row's
    ``warm_start_from`` names that job, empty for a cold start). Nothing a job does ends the
    group: every error becomes its row's status (``infeasible``, ``failed``, ``error``).
    """
    rows, solved = [], {}
    for job in group["jobs"]:
        key, motion, _, free = job
        source = solved.get((motion, free)) if group.get("warm_start", True) else None
        row, solution, kept = _run_job(group, job, source)
        if solution is not None and solution.status == "solved":
            solved[motion, free] = (key, solution)
        row["warm_start_from"] = source[0] if kept else ""
        rows.append(row)
    return rows


def _run_job(group: dict[str, Any], job: tuple, source: tuple | None):
    """``(row, solution or None, whether the warm start from source was kept)`` of one job."""
    import time

    from .. import api
    from ..errors import InfeasibleProblemError, ProblemError
    from ..task import Task
    from ..warm_starts import warm_or_cold
    from .findings import Trace

    variant: Variant = group["variant"]
    options = {"compile": group.get("compile", False), **variant.options}
    cost = options.pop("cost", "torque_change")
    key, motion, handle, free = job
    started = time.perf_counter()
    row = {
        "model": variant.name,
        "job": key,
        "motion": motion,
        "handle": handle,
        "fint_ends": "free" if free else "given",
    }
    solution, kept = None, False
    try:
        task = Task.parse_motion(motion, **({"fint": (None, None)} if free else {}))
        solution, kept = warm_or_cold(
            lambda warm: api.solve(
                group["systems"][handle],
                task,
                cost=cost,
                nodes=group["nodes"],
                warm_start=warm,
                **options,
            ),
            None if source is None else source[1],
        )
    except InfeasibleProblemError as error:
        row.update(status="infeasible", message=str(error))
    except ProblemError as error:
        row.update(status="failed", message=str(error))
    except InputError as error:
        row.update(status="refused", message=str(error))
    except Exception as error:  # noqa: BLE001 - a job's crash is its row
        row.update(status="error", message=f"{type(error).__name__}: {error}")
    else:
        row.update(
            status=solution.status,
            message=solution.message,
            objective=solution.objective,
            iterations=solution.iterations,
            solve_time_s=solution.solve_time,
            trace=trace_arrays(Trace.from_solution(solution)),
        )
    row["wall_time_s"] = time.perf_counter() - started
    return row, solution, kept


def parameter_text(value: Any) -> Any:
    """A parameter as a table cell: numbers and text as they are, tuples as JSON."""
    if isinstance(value, (list, tuple)):
        return json.dumps(list(value))
    return value
