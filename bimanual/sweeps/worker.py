"""What a sweep runs on a worker: systems rebuilt from recipes, groups of solves, rows.

A *recipe* is a system's ``system.json`` dictionary together with the text of its URDF files,
so that a worker on any machine rebuilds the same system. The URDF files are written to
``<tmp>/bimanual-sweep/<hash>/``, one folder per recipe. A compiled NLP's cache key hashes the
arm structure, not the numbers or the paths, so the library compiled on the client for one
subject is found on the workers for every subject of that structure.
"""

from __future__ import annotations

import hashlib
import json
import tempfile
import time
from collections import OrderedDict
from pathlib import Path
from typing import Any

from ..errors import InfeasibleProblemError, InputError, ProblemError
from ..grip_models import PARAMETER_NAMES as GRIP_PARAMETER_NAMES
from ..output import write_text
from ..system import SIDES, BimanualSystem
from ..warm_starts import fewest_differences, warm_or_cold
from .spec import Case

MAX_SYSTEMS = 64  # systems kept per worker process (built problems are keyed by structure);
# a task's cases are one motion over subjects, masses and mu (`bimanual.sweeps.run`): its
# systems recur from task to task, and each takes about 0.2 s to build
_SYSTEMS: OrderedDict[tuple, BimanualSystem] = OrderedDict()


def system_recipe(system: BimanualSystem) -> dict[str, Any]:
    """The description and URDF text of ``system``: all a worker needs to rebuild it."""
    names = {side: f"{side}_arm.urdf" for side in SIDES}
    return {
        "description": system.describe(names),
        "urdf": {side: system.arms[side].urdf_text for side in SIDES},  # the file may be gone
    }


def recipe_hash(recipe: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(recipe, sort_keys=True).encode()).hexdigest()[:16]


def build_system(recipe: dict[str, Any], mass: float, mu: float) -> BimanualSystem:
    """The recipe's system with handle mass ``mass`` [kg] and friction ``mu`` (cached)."""
    digest = recipe_hash(recipe)
    key = (digest, mass, mu)
    if key in _SYSTEMS:
        _SYSTEMS.move_to_end(key)
        return _SYSTEMS[key]
    folder = Path(tempfile.gettempdir()) / "bimanual-sweep" / digest
    for side in SIDES:
        path = folder / f"{side}_arm.urdf"
        if not path.is_file() or path.read_text() != recipe["urdf"][side]:
            folder.mkdir(parents=True, exist_ok=True)
            write_text(path, recipe["urdf"][side])  # a temporary file of a unique name
    base = BimanualSystem.from_description(recipe["description"], folder)
    system = base.replace(handle=base.handle.with_mass(mass), mu=mu)
    _SYSTEMS[key] = system
    while len(_SYSTEMS) > MAX_SYSTEMS:
        _SYSTEMS.popitem(last=False)
    return system


def flatten(values: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested dictionaries to ``parent.child`` keys; lists become JSON text."""
    flat: dict[str, Any] = {}
    for key, value in values.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(flatten(value, f"{name}."))
        elif isinstance(value, (list, tuple)):
            flat[name] = json.dumps(value, default=float)
        else:
            flat[name] = value
    return flat


def case_row(case: Case, status: str, message: str, summary: dict | None = None) -> dict:
    """A results row: the summary's fields flattened, then the case, status and message."""
    row = flatten(summary) if summary else {}
    row.update(
        {column: getattr(case, column) for column in Case.__dataclass_fields__},
        status=status,
        message=message,
        case_key=case.key,
    )
    return row


def solve_case(system: BimanualSystem, case: Case, settings: dict[str, Any]):
    """Solve one case with the system's model (`bimanual.models`); returns its solution (raises
    the toolkit's errors). ``settings["warm_start"]``, when there, is the solution to start
    from."""
    from ..models import model_of
    from ..task import Task

    given = {} if settings["fint"] is None else {"fint": settings["fint"]}
    targets = settings.get("targets")  # a TargetSet's data, or None: the shipped set
    task = Task.parse_motion(case.motion, duration=case.duration, targets=targets, **given)
    grip = {k: v for k, v in settings.items() if k == "grip" or k in GRIP_PARAMETER_NAMES}
    warm = {"warm_start": settings["warm_start"]} if settings.get("warm_start") else {}
    return model_of(system).call(
        "solve",
        system,
        task,
        cost=case.cost,
        nodes=settings["nodes"],
        solver=settings["solver"],
        compile=settings["compile"],
        **{k: tuple(settings[k]) for k in ("viscosity", "arm_weights") if k in settings},
        **grip,
        **warm,
    )


WARM_VALUES = ("subject", "mass", "mu", "duration")  # what `nearest_solved` compares


def nearest_solved(case: Case, solved: list[tuple[Case, Any]]) -> tuple[Case, Any] | None:
    """The case of ``solved`` (earlier cases of the task that ended ``solved``, with their
    solutions) whose `WARM_VALUES` differ from ``case``'s in the fewest places; of equal
    counts the latest."""
    values = lambda c: [getattr(c, name) for name in WARM_VALUES]  # noqa: E731
    k = fewest_differences(values(case), [values(c) for c, _ in solved])
    return None if k is None else solved[k]


def run_group(group: dict[str, Any], runner=None) -> list[dict[str, Any]]:
    """Solve the cases of one task (one motion and cost: one NLP), a row each, in order.

    ``group``: ``recipes`` (subject label -> `system_recipe`), ``cases``, ``settings``,
    ``libraries`` (case key -> the NLP id of its compiled library, or ``None``),
    ``warm_start`` (bool) and ``case_dir``. Each case solves compiled when
    ``settings["compile"]`` is true or when its library has been shipped to this process
    (`plugin.SHIPPED`), checked case by case: cases that start while the client compiles solve
    without the library, the ones after it arrives with it. The row's ``compiled`` says which
    (the solution's own ``options["compiled"]`` when it got that far).

    With ``warm_start``, a case starts from the solution of the task's earlier solved case
    nearest to it (`nearest_solved`), and again from the cold guess when that does not end
    ``solved`` (`bimanual.warm_starts.warm_or_cold`); the row's ``warm_start_from`` is that
    case's key (empty: a cold start). The order of a task's cases is the grid's, so the starts
    depend on nothing but the spec (not on the workers).

    Every error of a case becomes its row's status (``infeasible``, ``failed`` or ``error``)
    and message; nothing a case does ends the group.
    """
    runner = runner or solve_case
    rows, solved = [], []
    for case in group["cases"]:
        started = time.perf_counter()
        source = nearest_solved(case, solved) if group.get("warm_start", True) else None
        row, solution, kept = _run_case(group, case, runner, source)
        if solution is not None and solution.status == "solved":
            solved.append((case, solution))
        row["warm_start_from"] = source[0].key if kept else ""
        row["wall_time_s"] = time.perf_counter() - started
        rows.append(row)
    return rows


def _run_case(group: dict[str, Any], case: Case, runner, source):
    """``(row, solution or None, whether the warm start from source was kept)`` of one case."""
    from .plugin import SHIPPED

    library = group.get("libraries", {}).get(case.key)
    shipped = library is not None and library in SHIPPED
    settings = {**group["settings"], "compile": bool(group["settings"]["compile"] or shipped)}
    compiled, solution, kept = settings["compile"], None, False
    try:
        system = build_system(group["recipes"][case.subject], case.mass, case.mu)
        solution, kept = warm_or_cold(
            lambda warm: runner(system, case, {**settings, "warm_start": warm}),
            None if source is None else source[1],
        )
    except InfeasibleProblemError as error:
        row = case_row(case, "infeasible", str(error))
    except ProblemError as error:
        row = case_row(case, "failed", str(error))
    except InputError as error:
        row = case_row(case, "error", str(error))
    except Exception as error:  # noqa: BLE001 - a case's crash is its row, not the sweep's end
        row = case_row(case, "error", f"{type(error).__name__}: {error}")
    else:
        row = case_row(case, solution.status, solution.message, solution.summary())
        compiled = solution.options.get("compiled", compiled)
        if group.get("case_dir"):
            solution.save(Path(group["case_dir"]) / case_slug(case))
    row["compiled"] = bool(compiled)
    return row, solution, kept


def case_slug(case: Case) -> str:
    """A folder name for a case."""
    cost = "".join(ch if ch.isalnum() or ch in "._" else "_" for ch in case.cost)
    return f"{case.subject}_{case.motion}_m{case.mass:g}_mu{case.mu:g}_T{case.duration:g}_{cost}"
