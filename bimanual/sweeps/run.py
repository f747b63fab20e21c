"""Many solves at once on Dask: a row per case, written as the cases finish, resumable.

``sweep(template, spec, out=DIR)`` solves every case of a `SweepSpec` on a Dask cluster (a
`LocalCluster` of processes with one thread each unless a ``client`` is given) and returns a
pandas DataFrame with a row per case. ``DIR/results.parquet`` (``results.csv`` without pyarrow)
is rewritten atomically after every finished group of cases, so an interrupted sweep loses at
most the groups in flight; ``DIR/sweep.json`` records the spec.

Statuses: ``solved``, ``failed`` and ``infeasible`` come from the solve (`Solution.status`, or
an end grip that friction cannot hold); ``error`` is a case whose input is bad (an unreachable
target, say); ``lost`` is a case whose worker died (Dask retries a group whose worker dies on
another worker before giving up).

Re-running with the same ``out``: finished cases are skipped (``lost`` ones run again). A spec
whose grid changed adds only its new cases; the table keeps the old rows as well, and the
returned frame holds the current spec's cases. A spec whose shared settings changed (``nodes``,
``solver``, ``fint`` or the template system) is refused: its rows would not be comparable.

Compile policy (``compile = "auto"``): a compiled NLP solves in about 0.3 s instead of about
1.5 s but costs about 30 s of gcc for every distinct NLP (every subject, handle mass, ``mu``,
cost and duration with another number of RK4 substeps). An NLP is therefore compiled only
when at least `COMPILE_BREAK_EVEN` cases of the sweep share it; it is then compiled once on
the client (which solves that NLP's first case) and the library file is sent to every worker
with a worker plugin. All other groups solve without compiling (``compile=False`` on the
workers), so no worker ever waits for gcc.
"""

from __future__ import annotations

import json
import logging
import math
import os
import shutil
from collections import defaultdict
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..system import BimanualSystem
from .spec import CASE_COLUMNS, Case, SweepSpec
from .worker import build_system, case_row, recipe_hash, run_group, system_recipe

logger = logging.getLogger(__name__)

COMPILE_BREAK_EVEN = 25  # cases per NLP: 30 s of gcc / (1.5 s - 0.3 s) saved per solve
MAX_GROUP = 12  # solves per Dask task at most
CONNECT_TIMEOUT_S = 5.0


# -- the results table ---------------------------------------------------------------------------


class ResultsStore:
    """``DIR/results.parquet`` (or ``.csv``) and ``DIR/sweep.json``, rewritten atomically."""

    def __init__(self, out: str | Path | None):
        self.out = Path(out) if out is not None else None
        self.rows: list[dict[str, Any]] = []
        try:
            import pyarrow  # noqa: F401

            self.format = "parquet"
        except ImportError:  # pragma: no cover
            self.format = "csv"
        if self.out is not None:
            self.out.mkdir(parents=True, exist_ok=True)
            self.rows = self._read()

    @property
    def path(self) -> Path | None:
        return None if self.out is None else self.out / f"results.{self.format}"

    def _read(self) -> list[dict[str, Any]]:
        import pandas as pd

        for fmt in ("parquet", "csv"):
            path = self.out / f"results.{fmt}"
            if path.is_file():
                frame = pd.read_parquet(path) if fmt == "parquet" else pd.read_csv(path)
                return frame.to_dict("records")
        return []

    def check_settings(self, meta: dict[str, Any]) -> None:
        """Refuse an ``out`` folder written with other shared settings; else record them."""
        if self.out is None:
            return
        path = self.out / "sweep.json"
        if path.is_file():
            before = json.loads(path.read_text())
            old, new = before["settings"], meta["settings"]
            changed = [k for k in new if old.get(k) != new[k]]
            if changed:
                listed = ", ".join(f"{k} = {old.get(k)!r}, now {new[k]!r}" for k in changed)
                raise InputError(
                    f"--out {self.out}: it holds a sweep with other shared settings ({listed}); "
                    "only the grid may change between runs: use another --out folder"
                )
            meta = {**meta, "grids": before.get("grids", []) + meta["grids"]}
        _write_text(path, json.dumps(meta, indent=2, default=str) + "\n")

    def finished(self) -> set[str]:
        return {r["case_key"] for r in self.rows if r.get("status") != "lost"}

    def add(self, rows: list[dict[str, Any]]) -> None:
        keys = {r["case_key"] for r in rows}
        self.rows = [r for r in self.rows if r["case_key"] not in keys] + rows
        if self.out is not None:
            self._write()

    def frame(self, keys: list[str] | None = None):
        """The rows (of ``keys``, in their order) as a DataFrame; read back from the file
        when there is one, so that a fresh and a resumed sweep return the same frame."""
        import pandas as pd

        first = [*CASE_COLUMNS, "status", "message"]
        if self.out is not None and self.path.is_file() and keys is not None:
            frame = (
                pd.read_parquet(self.path) if self.format == "parquet" else pd.read_csv(self.path)
            )
        else:
            frame = pd.DataFrame(self.rows)
        if frame.empty:
            return pd.DataFrame(columns=first)
        if keys is not None:
            frame = frame.set_index("case_key", drop=False).loc[
                [k for k in keys if k in set(frame["case_key"])]
            ]
            frame = frame.reset_index(drop=True)
        return frame[first + [c for c in frame.columns if c not in first]]

    def _write(self) -> None:
        frame = _arrow_safe(self.frame())
        partial = self.path.with_name(f".{self.path.name}.partial")
        if self.format == "parquet":
            frame.to_parquet(partial, index=False)
        else:  # pragma: no cover
            frame.to_csv(partial, index=False)
        partial.replace(self.path)


def _missing(value: Any) -> bool:
    return value is None or (isinstance(value, float) and math.isnan(value))


def _arrow_safe(frame):
    """Columns of mixed Python types as text (Parquet wants one type per column)."""
    for column in [c for c in frame.columns if frame[c].dtype.kind == "O"]:
        kinds = {type(v) for v in frame[column] if not _missing(v)}
        if len(kinds) > 1 and not kinds <= {int, float, bool}:
            frame[column] = [None if _missing(v) else str(v) for v in frame[column]]
    return frame


def _write_text(path: Path, text: str) -> None:
    partial = path.with_name(f".{path.name}.partial")
    partial.write_text(text)
    partial.replace(path)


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


def _nlp_of(case: Case) -> tuple:
    """Cases with equal keys share one NLP (the motion enters only as bounds)."""
    return (case.subject, case.mass, case.mu, case.duration, case.cost)


def _groups(cases: list[Case], workers: int) -> dict[tuple, list[list[Case]]]:
    """Cases by NLP, each NLP's cases cut into chunks of at most `MAX_GROUP`.

    Chunks are small enough that every worker gets several tasks (load balance) and large
    enough that a worker reuses each NLP it builds.
    """
    by_nlp: dict[tuple, list[Case]] = defaultdict(list)
    for case in cases:
        by_nlp[_nlp_of(case)].append(case)
    size = max(1, min(MAX_GROUP, math.ceil(len(cases) / (3 * max(workers, 1)))))
    return {
        nlp: [members[i : i + size] for i in range(0, len(members), size)]
        for nlp, members in by_nlp.items()
    }


# -- the cluster ---------------------------------------------------------------------------------


def connect(address: str, timeout: float = CONNECT_TIMEOUT_S):
    """A Dask client of the scheduler at ``address``; one that does not answer is an InputError."""
    from distributed import Client

    try:
        return Client(address, timeout=f"{timeout}s", set_as_default=False)
    except (OSError, TimeoutError, ValueError) as error:
        raise InputError(
            f"--scheduler {address}: no Dask scheduler answers within {timeout:g} s ({error})"
        ) from None


def local_client(workers: int):
    """A `LocalCluster` of ``workers`` processes with one thread each, and its client."""
    from distributed import Client, LocalCluster

    if not (isinstance(workers, int) and workers >= 1):
        raise InputError(f"--workers must be a positive integer, got {workers!r}")
    cluster = LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        scheduler_kwargs={"dashboard_address": ":0"},  # its HTTP server on any free port
        silence_logs=logging.ERROR,
    )
    return Client(cluster, set_as_default=False), cluster


def _compile_and_ship(client, group: dict[str, Any]) -> list[dict[str, Any]]:
    """Solve a group's first case on the client with compile=True; send the library."""
    from .. import ocp
    from .plugin import LibraryPlugin

    first = {
        **group,
        "cases": group["cases"][:1],
        "settings": {**group["settings"], "compile": True},
    }
    rows = run_group(first)
    system = build_system(group["recipe"], group["mass"], group["mu"])  # cached: the same object
    problem = next(reversed(ocp._PROBLEMS.values()), None)  # the most recently used NLP
    if problem is not None and problem.system is system:  # else the case failed before building
        from ..nlp_cache import cache_dir

        library = cache_dir() / f"nlp_{problem.cache_key()}.so"
        if problem.options.compile and library.is_file():
            client.register_plugin(
                LibraryPlugin({library.name: library.read_bytes()}), name=f"bimanual-{library.name}"
            )
            return rows
    group["settings"]["compile"] = False  # no library: the workers solve without compiling
    return rows


# -- the sweep -----------------------------------------------------------------------------------


def sweep(
    system_template: BimanualSystem | None,
    spec: SweepSpec,
    out: str | Path | None = None,
    client=None,
    workers: int = 2,
    save_cases: bool = False,
    progress: bool = False,
    _runner=None,
):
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

    Returns:
        Columns ``subject, motion, mass, mu, duration, cost, status, message`` and every field
        of `Solution.summary` (nested ones flattened as ``parent.child``), a row per case of
        ``spec`` in grid order.

    Raises:
        InputError: a bad spec, subject file or template, an empty grid, a scheduler that
            does not answer, or an ``out`` folder written with other shared settings.
    """
    template = _template(system_template, spec)
    systems = _subject_systems(template, spec)
    cases = spec.cases(list(systems), template.handle.mass, template.mu)
    recipes = {label: system_recipe(system) for label, system in systems.items()}
    store = ResultsStore(out)
    settings = spec.settings()
    store.check_settings(
        {
            "settings": {**settings, "template": recipe_hash(system_recipe(template))},
            "grids": [spec.to_dict()],
        }
    )
    finished = store.finished()
    todo = [case for case in cases if case.key not in finished]
    if todo:
        own_client = own_cluster = None
        if client is None:
            own_client, own_cluster = local_client(workers)
            client = own_client
        elif isinstance(client, str):
            client = own_client = connect(client)
        try:
            _run(client, todo, recipes, spec, store, save_cases, progress, _runner)
        finally:
            if own_client is not None:
                own_client.close()
            if own_cluster is not None:
                own_cluster.close()
    return store.frame([case.key for case in cases])


def _run(client, todo, recipes, spec, store, save_cases, progress, runner) -> None:
    from distributed import as_completed

    workers = max(1, len(client.scheduler_info().get("workers", {})))
    has_compiler = shutil.which(os.environ.get("CC", "gcc")) or shutil.which("cc")
    tasks: list[dict[str, Any]] = []
    for nlp, chunks in _groups(todo, workers).items():
        subject, mass, mu, _, _ = nlp
        count = sum(len(chunk) for chunk in chunks)
        compile_ = bool(
            has_compiler
            and (spec.compile is True or (spec.compile == "auto" and count >= COMPILE_BREAK_EVEN))
        )
        settings = {**spec.settings(), "compile": compile_}  # one dict per NLP
        for chunk in chunks:
            tasks.append(
                {
                    "recipe": recipes[subject],
                    "mass": mass,
                    "mu": mu,
                    "cases": chunk,
                    "settings": settings,
                    "case_dir": str(Path(store.out) / "cases")
                    if save_cases and store.out
                    else None,
                    "nlp": nlp,
                }
            )
    bar = _progress_bar(sum(len(t["cases"]) for t in tasks), progress)
    failed = 0

    def record(rows: list[dict[str, Any]]) -> None:
        nonlocal failed
        store.add(rows)
        failed += sum(r["status"] != "solved" for r in rows)
        bar.update(len(rows))
        bar.set_postfix(failed=failed)

    def collect(future) -> None:
        task = futures.pop(future)
        try:
            rows = future.result()
        except Exception as error:  # noqa: BLE001 - a dead worker (KilledWorker) and the like
            message = f"worker lost: {type(error).__name__}: {error}"
            rows = [case_row(case, "lost", message) for case in task["cases"]]
        record(rows)

    compiled: set[tuple] = set()
    futures = {}
    tasks.sort(key=lambda task: task["settings"]["compile"])  # workers busy while gcc runs
    try:
        for task in tasks:
            if task["settings"]["compile"] and task["nlp"] not in compiled:
                compiled.add(task["nlp"])
                for future in [f for f in futures if f.done()]:
                    collect(future)  # rows finished meanwhile reach the table before gcc runs
                record(_compile_and_ship(client, task))
                task["cases"] = task["cases"][1:]
                if not task["cases"]:
                    continue
            future = client.submit(run_group, task, runner, pure=False)
            futures[future] = task
        for future in as_completed(list(futures), loop=client.loop):
            collect(future)
    finally:
        for future in futures:
            future.cancel()
        bar.close()


def _progress_bar(total: int, enabled: bool):
    from tqdm.auto import tqdm

    return tqdm(total=total, desc="sweep", unit="case", disable=not enabled, dynamic_ncols=True)
