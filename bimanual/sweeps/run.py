"""Many solves at once on Dask: a row per case, written as the cases finish, resumable.

``sweep(template, spec, out=DIR)`` solves every case of a `SweepSpec` on a Dask cluster (a
`LocalCluster` of processes with one thread each unless a ``client`` is given) and returns a
pandas DataFrame with a row per case. ``DIR/results.parquet`` (``results.csv`` without pyarrow)
is rewritten atomically after every finished group of cases, so an interrupted sweep loses at
most the groups in flight; ``DIR/sweep.json`` records the spec.

Statuses: ``solved``, ``failed`` and ``infeasible`` come from the solve (`Solution.status`, or
an end grip that friction cannot hold); ``error`` is a case whose input is bad (an unreachable
target, say) or whose task raised anything else (the message names it); ``lost`` is a case
whose worker died: Dask retries a group whose worker dies on other workers; when it gives up,
each of the group's cases gets a second chance alone, one at a time after the other groups (a
case that kills its worker cannot take the cases queued beside it down with it), and a case
whose second chance fails too is ``lost``.

One sweep at a time writes into ``out``: it is checked before any work and locked while the
sweep runs (`bimanual.sweeps.folder`); a second sweep into it is refused at once. A Ctrl-C is
recorded and raised at the client's next poll, between Dask's calls (`bimanual.interrupts`); the
cluster made for the sweep is closed without Dask's log records, and the workers, which keep
SIGINT blocked, print nothing (`bimanual.sweeps.cluster`).

Re-running with the same ``out``: finished cases are skipped (``lost`` ones run again). A spec
whose grid changed adds only its new cases; the table keeps the old rows as well, and the
returned frame holds the current spec's cases. A spec whose shared settings changed (``nodes``,
``solver``, ``fint`` or the template system) is refused: its rows would not be comparable.

Warm starts (``warm_start=True``, the default; ``bimanual sweep --no-warm-start`` turns them
off). The workers share no memory, so the warm starts stay within a task: a task holds the
cases of one motion and cost (`_chunks`: in grid order: subjects, then masses, ``mu``
and durations), and each case starts from the task's earlier solved case whose subject, mass,
``mu`` and duration differ from its own in the fewest places (of equal counts the latest;
`worker.nearest_solved`), with IPOPT's multipliers when the NLP is the same; a warm solve that
does not end ``solved`` is solved again cold. The tasks depend on the spec alone, not on the
workers, so a sweep on one worker and on two writes the same rows (but for the times); a row's
``warm_start_from`` is the key of the case it started from (empty: a cold start).

Compile policy (``compile = "auto"``): a compiled NLP solves in about 0.2 s instead of about
0.9 s but costs seconds of gcc (5 s for the default arms and cost, 17 s with ``min_jerk``, on
the 2-core machine) for every distinct library: one per arm structure, cost and constraint
options (subjects, handle masses, ``mu``, durations and RK4 substeps share it; see
`bimanual.ocp.ShootingProblem.cache_key`). The sweep counts its cases by arm structure, cost
and substeps (`_library_of`: finer than the library, so it errs towards not compiling) and
makes a compiled NLP only when at least `COMPILE_BREAK_EVEN` cases of such a group share it,
compiled once on the client, in a thread that solves one of its cases with ``compile=True``,
while the workers solve the other cases without it (``compile=False``). The library file and
its checksum are then sent to every worker with a worker plugin, and each worker's next cases
of that NLP solve compiled (see `run_group`): no worker ever waits for gcc.
The row's ``compiled`` says how its case was solved.
"""

from __future__ import annotations

import logging
import os
import queue
import shutil
import threading
import time
from collections import defaultdict
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import InputError
from ..interrupts import watch_sigint
from ..system import BimanualSystem
from . import cluster
from .cluster import CONNECT_TIMEOUT_S, check_scheduler, close, connect, local_client  # noqa: F401
from .spec import Case, SweepSpec
from .table import ResultsStore
from .worker import build_system, case_row, recipe_hash, run_group, system_recipe

if TYPE_CHECKING:
    import pandas as pd

logger = logging.getLogger(__name__)

COMPILE_BREAK_EVEN = 25  # cases per NLP: 17 s of gcc (min_jerk) / (0.9 s - 0.2 s) saved per solve
MAX_GROUP = 24  # solves per Dask task at most (a chunk of one motion: `_chunks`)
MIN_GROUP = 4  # and at least, where a motion has as many
TASKS = 8  # tasks a sweep is cut into where the bounds allow (not by its workers: `_chunks`)


# -- cases and groups ----------------------------------------------------------------------------


def _template(system_template: BimanualSystem | None, spec: SweepSpec) -> BimanualSystem:
    if spec.system_path() is not None:
        return BimanualSystem.from_json(spec.system_path())
    return system_template if system_template is not None else BimanualSystem.default()


def _subject_systems(template: BimanualSystem, spec: SweepSpec) -> dict[str, BimanualSystem]:
    """Subject label -> system with the subject's arms and the template's handle and mu."""
    if spec.subjects is None:
        label = template.subject.name if template.subject is not None else "template"
        return {label: template}
    from ..anthropometry import Subject

    systems = {}
    for path in spec.subject_files():
        subject = Subject.from_toml(path)
        systems[path.stem] = BimanualSystem.from_subject(
            subject,
            handle=template.handle,
            mu=template.mu,
            gravity=template.gravity,
            weight_share=template.weight_share,
        )
    return systems


def _task_of(case: Case) -> tuple:
    """Cases with equal keys go to the same tasks: one motion and cost (one NLP), whatever the
    subject, handle mass, ``mu`` and duration: neighbours that warm-start each other."""
    return (case.motion, case.cost)


def _library_of(case: Case, structures: dict[str, str], nodes: int) -> tuple:
    """Cases with equal keys share one compiled NLP: arm structure, cost, RK4 substeps."""
    from ..options import default_substeps

    return (structures[case.subject], case.cost, default_substeps(case.duration, nodes))


def _chunks(cases: list[Case], finished: set[str]) -> list[list[Case]]:
    """The spec's ``cases`` by `_task_of`, in grid order, each one's cases cut into chunks of
    ``len(cases) / TASKS`` cases, at least `MIN_GROUP` and at most `MAX_GROUP`; then the
    ``finished`` cases (keys) left out, and the chunks left empty.

    The chunks depend on the spec only, never on the number of workers nor on what an earlier
    run finished: the warm starts within a chunk (`worker.run_group`), and so the results, are
    those of any cluster (a resumed run's cases lose only the finished ones as starts). They
    are small enough that the workers of a small cluster get several tasks each (load
    balance) and large enough that a worker reuses each NLP it builds and most cases start
    from a neighbour.
    """
    by_task: dict[tuple, list[Case]] = defaultdict(list)
    for case in cases:
        by_task[_task_of(case)].append(case)
    size = min(MAX_GROUP, max(MIN_GROUP, -(-len(cases) // TASKS)))
    cut = [
        members[i : i + size] for members in by_task.values() for i in range(0, len(members), size)
    ]
    left = [[case for case in chunk if case.key not in finished] for chunk in cut]
    return [chunk for chunk in left if chunk]


# -- the cluster ---------------------------------------------------------------------------------


def _nlp_id(library: tuple) -> str:
    """A compiled NLP's identity (`_library_of`) as text: the key of `plugin.SHIPPED`."""
    return "|".join(map(str, library))


def _compile_and_ship(client, group: dict[str, Any]) -> list[dict[str, Any]]:
    """Solve a group's (one) case on the client with compile=True; send the library.

    Runs in a thread of the client while the workers solve without the library. The library
    and its checksum go to every worker with a `LibraryPlugin`, which also enters the group's
    NLP id in the workers' `plugin.SHIPPED`: their next cases of that NLP solve compiled.
    Without a library (the compiler failed, say) nothing is sent and the workers go on
    without it.
    """
    from .. import ocp
    from ..nlp_cache import cache_dir, checksum_path, verified
    from .plugin import LibraryPlugin

    rows = run_group(group)
    case = group["cases"][0]
    system = build_system(group["recipes"][case.subject], case.mass, case.mu)  # cached
    problem = next(reversed(ocp._PROBLEMS.values()), None)  # the most recently used NLP
    if problem is not None and problem.system.structure_key == system.structure_key:
        library = cache_dir() / f"nlp_{problem.cache_key()}.so"
        if problem.compiled and verified(library):
            files = {path.name: path.read_bytes() for path in (library, checksum_path(library))}
            client.register_plugin(
                LibraryPlugin(files, {group["libraries"][case.key]: library.name}),
                name=f"bimanual-{library.name}",
            )
    return rows


# -- the sweep -----------------------------------------------------------------------------------


def sweep(
    system_template: BimanualSystem | None,
    spec: SweepSpec,
    out: str | Path | None = None,
    client: Any = None,
    workers: int = 2,
    save_cases: bool = False,
    progress: bool = False,
    warm_start: bool = True,
    _runner=None,
) -> pd.DataFrame:
    """Solve every case of ``spec`` on Dask and return a row per case (a pandas DataFrame).

    Args:
        system_template: the system whose handle, ``mu``, gravity and weight share every case
            starts from (subjects replace its arms); ``None``: the shipped default system.
        spec: the grid and shared settings (see `SweepSpec`).
        out: results folder (``results.parquet``, ``sweep.json``, ``cases/``); ``None`` keeps
            the rows in memory only.
        client: a ``distributed.Client`` or a scheduler address ``tcp://HOST:PORT``;
            ``None`` starts a `LocalCluster` of ``workers`` processes for this sweep.
        workers: processes of the local cluster.
        save_cases: write each solved case's result folder to ``out/cases/<case>/`` (the
            workers must see ``out``).
        progress: show a progress bar (cases done, failed, rate, time left) on stderr.
        warm_start: start each case from the nearest solved case of its task (see the module);
            ``False``: every case from the model's own guess.

    Returns:
        A DataFrame with columns ``subject, motion, mass, mu, duration, cost, status, message``
        and every field of `Solution.summary` (nested ones flattened as ``parent.child``), a
        row per case of ``spec`` in grid order.

    Raises:
        InputError: a bad spec, subject file or template, an empty grid, a scheduler that
            does not answer (within `CONNECT_TIMEOUT_S`) or is not one, an ``out`` that
            cannot be written (`bimanual.sweeps.folder.check_sweep_dir`), is in use by
            another sweep, or holds a sweep with other shared settings.
        KeyboardInterrupt: Ctrl-C; the finished cases are in ``out`` (a re-run resumes),
            the cluster made for the sweep is closed without Dask's log records.

    Examples:
        >>> import bimanual as bm
        >>> spec = bm.SweepSpec(motions=("1-3", "2-3"), mu=(0.8, 1.0), nodes=20, compile=False)
        >>> table = bm.sweep(None, spec, workers=1)  # doctest: +SKIP
        >>> list(table["status"])  # mu = 0.8 cannot hold the weight at the 10 N end grip  # doctest: +SKIP
        ['infeasible', 'solved', 'infeasible', 'solved']
    """
    if not isinstance(warm_start, bool):
        raise InputError(f"warm_start must be True or False, got {warm_start!r}")
    store = ResultsStore(out)  # ``out`` checked before any work, and a scheduler's address
    if isinstance(client, str):
        check_scheduler(client)
    template = _template(system_template, spec)
    systems = _subject_systems(template, spec)
    cases = spec.cases(list(systems), template.handle.mass, template.mu)
    recipes = {label: system_recipe(system) for label, system in systems.items()}
    structures = {label: system.structure_key for label, system in systems.items()}
    with store.open():  # a second sweep into ``out`` is refused until this one ends
        store.check_settings(
            {
                "settings": {**spec.settings(), "template": recipe_hash(system_recipe(template))},
                "grids": [spec.to_dict()],
                "warm_start": warm_start,  # of the latest run: each row says how it started
            }
        )
        finished = store.finished()
        todo = _chunks(cases, finished)
        if todo:
            own_client = own_cluster = None
            interrupted = False
            # a Ctrl-C is only recorded (in Dask's calls it would print tracebacks): `_run`
            # raises it at its next poll, or it is raised after the close
            with watch_sigint(defer=True) as signalled:
                try:
                    if client is None:
                        own_client, own_cluster = local_client(workers)
                        client = own_client
                    elif isinstance(client, str):
                        client = own_client = connect(client)
                    work = (todo, recipes, structures, spec, store, save_cases, progress)
                    _run(client, *work, _runner, warm_start, signalled)
                except KeyboardInterrupt:
                    interrupted = True
                    raise
                finally:
                    close(own_client, own_cluster, interrupted)
            if signalled():
                raise KeyboardInterrupt
        return store.frame([case.key for case in cases])


def _run(
    client, chunks, recipes, structures, spec, store, save_cases, progress, runner, warm_start, stop
) -> None:
    """Submit every chunk of ``chunks`` (`_chunks`) to the workers and record their rows as they
    come; `KeyboardInterrupt` at the first poll where ``stop()`` is true (a Ctrl-C seen).

    Each compiled NLP is compiled on the client, in a thread, by solving one of its cases
    there with ``compile=True`` (`_compile_and_ship`, one NLP after the other). Meanwhile the
    workers solve the other cases without the library; once it is shipped, their remaining
    cases of that NLP solve compiled.
    """
    from distributed import KilledWorker

    todo = [case for chunk in chunks for case in chunk]
    has_compiler = shutil.which(os.environ.get("CC", "gcc")) or shutil.which("cc")
    library_of = {case.key: _library_of(case, structures, spec.nodes) for case in todo}
    counts: dict[tuple, int] = defaultdict(int)
    for library in library_of.values():
        counts[library] += 1
    to_compile = {
        library
        for library, count in counts.items()
        if has_compiler
        and (spec.compile is True or (spec.compile == "auto" and count >= COMPILE_BREAK_EVEN))
    }
    settings = {**spec.settings(), "compile": False}  # the workers never compile
    tasks: list[dict[str, Any]] = []
    for chunk in chunks:
        tasks.append(
            {
                "recipes": {case.subject: recipes[case.subject] for case in chunk},
                "cases": chunk,
                "settings": settings,
                "case_dir": str(Path(store.out) / "cases") if save_cases and store.out else None,
                "libraries": {
                    case.key: _nlp_id(library_of[case.key])
                    if library_of[case.key] in to_compile
                    else None
                    for case in chunk
                },
                "warm_start": warm_start,
            }
        )
    on_client = []  # one case per compiled NLP, solved (and compiled) on the client
    for library in sorted(to_compile, key=str):
        task = next(t for t in tasks if any(library_of[c.key] == library for c in t["cases"]))
        case = next(c for c in task["cases"] if library_of[c.key] == library)
        on_client.append({**task, "cases": [case], "settings": {**settings, "compile": True}})
        task["cases"] = [c for c in task["cases"] if c != case]
    bar = _progress_bar(len(todo), progress)
    failed = 0

    def record(rows: list[dict[str, Any]]) -> None:
        nonlocal failed
        store.add(rows)
        failed += sum(r["status"] != "solved" for r in rows)
        bar.update(len(rows))
        bar.set_postfix(failed=failed)

    second_chance: list[dict[str, Any]] = []  # the cases of lost groups, one task each

    def collect(future) -> None:
        task = futures.pop(future)
        try:
            rows = future.result()
        except KilledWorker as error:  # the worker died (Dask gave up retrying the group)
            if not task.get("alone"):
                second_chance.extend(
                    {**task, "cases": [case], "alone": True} for case in task["cases"]
                )
                return
            message = f"worker lost: {type(error).__name__}: {error}"
            rows = [case_row(case, "lost", message) for case in task["cases"]]
        except Exception as error:  # noqa: BLE001 - any other failure is the group's row
            message = f"{type(error).__name__}: {error}"
            rows = [case_row(case, "error", message) for case in task["cases"]]
        record(rows)

    compiled_rows: queue.Queue = queue.Queue()

    def compile_all() -> None:
        for group in on_client:
            try:
                rows = _compile_and_ship(client, group)
            except Exception as error:  # noqa: BLE001 - the case's row, the sweep goes on
                message = f"compile on the client: {type(error).__name__}: {error}"
                rows = [case_row(case, "error", message) for case in group["cases"]]
            compiled_rows.put(rows)

    futures = {
        client.submit(run_group, task, runner, pure=False): task for task in tasks if task["cases"]
    }
    # a daemon: Ctrl-C ends the sweep at once, not after gcc
    compiler = threading.Thread(target=compile_all, name="bimanual-compile", daemon=True)
    compiler.start()
    waiting = len(on_client)
    try:
        while futures or waiting or second_chance:
            if stop():
                raise KeyboardInterrupt
            if second_chance and not futures:  # one at a time, after every other group
                task = second_chance.pop(0)
                futures[client.submit(run_group, task, runner, pure=False)] = task
            done = [future for future in futures if future.done()]
            for future in done:
                collect(future)
            while not compiled_rows.empty():
                record(compiled_rows.get())
                waiting -= 1
            if not done:
                time.sleep(cluster.POLL_S)
    finally:
        for future in futures:
            future.cancel()
        bar.close()


def _progress_bar(total: int, enabled: bool):
    from tqdm.auto import tqdm

    return tqdm(total=total, desc="sweep", unit="case", disable=not enabled, dynamic_ncols=True)
