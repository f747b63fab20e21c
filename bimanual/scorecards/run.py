"""The scorecard: every model variant solved over the twelve motions on Dask, held against the
paper's findings (`bimanual.scorecards.findings`).

Per variant the jobs are the twelve motions between the targets (the end interaction force of
the target set, 10 N) and `findings.HEAVY_MOTIONS` with the interaction force free at both ends
for the 0.85 kg and the 1.95 kg handle: 16 solves. They run on a Dask `LocalCluster` of
``workers`` processes (`bimanual.sweeps.cluster`), a few jobs of one variant per task so that a
worker reuses the NLP it built; ``workers=0`` solves in this process (no Dask).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from .findings import FINDINGS, HEAVY_MOTIONS, Trace, evaluate, pearson
from .variants import Variant, parameter_text, run_jobs, variants_from

logger = logging.getLogger(__name__)

DEFAULT_NODES = 50
JOBS_PER_TASK = 4


def all_motions() -> list[str]:
    from ..sweeps.spec import all_motions as motions

    return motions()


def job_groups(jobs: list[tuple[str, str, str, bool]]) -> list[list[tuple[str, str, str, bool]]]:
    """A variant's jobs cut into tasks of about `JOBS_PER_TASK`, the jobs of one motion in one
    task (the given grip, then the free one with each handle) so that the heavy handle's
    free-grip job starts from the light one's (`variants.run_jobs`); the motions in their
    order, independent of the workers."""
    blocks: dict[str, list] = {}
    for job in jobs:
        blocks.setdefault(job[1], []).append(job)
    groups: list[list] = [[]]
    for block in blocks.values():
        if len(groups[-1]) >= JOBS_PER_TASK:
            groups.append([])
        groups[-1] += block
    return [group for group in groups if group]


def jobs_of(motions: list[str]) -> list[tuple[str, str, str, bool]]:
    """``(key, motion, handle, free_fint)`` of a variant: the motions, then the heavy ones."""
    jobs = [(m, m, "light", False) for m in motions]
    for motion in HEAVY_MOTIONS:
        jobs += [(f"{motion}@{h}", motion, h, True) for h in ("light", "heavy")]
    return jobs


@dataclass
class Scorecard:
    """A scorecard's result: the findings table (long form), the per-job metrics, the inputs.

    ``rows``: one per model and finding, columns ``model, finding, paper, model_value, holds,
    status, message, detail`` and the model's parameters. ``metrics``: one per model and job.
    """

    variants: list[Variant]
    rows: list[dict[str, Any]]
    metrics: list[dict[str, Any]]
    nodes: int
    motions: list[str]
    elapsed_s: float = math.nan
    workers: int = 0
    statuses: dict[str, dict[str, str]] = field(default_factory=dict)
    system: Any = None
    compile: bool | str = False
    warm_start: bool = True

    @property
    def parameter_columns(self) -> list[str]:
        columns: list[str] = []
        for variant in self.variants:
            columns += [k for k in variant.parameters if k not in columns]
        return columns

    def holds_count(self) -> dict[str, int]:
        """Findings that hold, by model."""
        return {
            v.name: sum(r["holds"] for r in self.rows if r["model"] == v.name)
            for v in self.variants
        }

    def table(self) -> dict[tuple[str, str], dict[str, Any]]:
        return {(r["model"], r["finding"]): r for r in self.rows}

    def description(self) -> dict[str, Any]:
        """``scorecard.json``: findings with their rules, the variants, nodes, versions."""
        from .findings import GRIP_LOAD_RANGE, RADIUS_WIDENING, RISE_FRACTION, SHEAR_RATIO_LIMIT

        return {
            "findings": [f.to_dict() for f in FINDINGS],
            "thresholds": {
                "radius_widening": RADIUS_WIDENING,
                "rise_fraction": RISE_FRACTION,
                "shear_ratio_limit": SHEAR_RATIO_LIMIT,
                "grip_load_range": list(GRIP_LOAD_RANGE),
            },
            "models": [v.to_dict() for v in self.variants],
            "model_status": self.statuses,
            "holds_count": self.holds_count(),
            "nodes": self.nodes,
            "motions": self.motions,
            "heavy_motions": list(HEAVY_MOTIONS),
            "jobs": [key for key, *_ in jobs_of(self.motions)],
            "workers": self.workers,
            "compile": self.compile,
            "warm_start": self.warm_start,
            "elapsed_s": self.elapsed_s,
            "versions": versions(),
        }

    def save(self, out: str | Path, command: str | None = "scorecard") -> Path:
        from .files import save_scorecard

        return save_scorecard(self, out, command)


def versions() -> dict[str, str]:
    import platform
    from importlib import metadata

    from .. import __version__

    found = {"bimanual": __version__, "python": platform.python_version()}
    for name in ("numpy", "scipy", "casadi", "pin", "distributed", "matplotlib"):
        try:
            found[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            pass
    return found


def scorecard(
    models: Any = None,
    system: Any = None,
    nodes: int = DEFAULT_NODES,
    workers: int = 2,
    client: Any = None,
    motions: list[str] | None = None,
    out: str | Path | None = None,
    paper: bool = True,
    compile: bool | str = False,
    warm_start: bool = True,
) -> Scorecard:
    """Solve every model variant over the motions and hold it against the paper's findings.

    Args:
        models: a spec file (TOML, `bimanual.scorecards.variants`), ``{name: options}``, a
            list of `Variant`, or ``None`` for the shipped ``models/scorecard.toml``. The
            paper's model comes first (added when missing).
        system: the planar system every variant starts from (default the shipped one).
        nodes: shooting intervals of every solve.
        workers: processes of the local Dask cluster; ``0`` solves in this process.
        client: a ``distributed.Client`` to use instead of a local cluster.
        motions: a subset of the twelve motions (findings that need others are ``missing``).
        out: write the files there as well (`Scorecard.save`).
        paper: add the paper's model first when ``models`` leaves it out.
        compile: the solves' ``compile`` option where a variant does not give it. Default
            ``False``: a variant's 16 solves take about as long uncompiled as its library's
            compile and the 16 compiled solves together (10.1 s against 10.4 s for the default
            arms and cost at N = 50; gcc takes seconds per grip model and cost, longer for a
            cost read at the midpoint state); ``"auto"`` pays off when the same variants are
            scored again (`bimanual.scorecards.fit`).
        warm_start: start a job from the variant's solve of the same motion and grip ends
            before it (the heavy handle's free-grip jobs from the light one's; `job_groups`);
            ``False``: every job from the model's own guess. The row of ``metrics`` says where each
            started (``warm_start_from``).

    A variant that is refused or whose solves fail stays in the table (``holds`` false,
    ``model_value`` NaN, its ``status`` and ``message``); nothing a variant does ends the run.

    Examples:
        >>> import bimanual as bm
        >>> card = bm.scorecard({"paper": {}}, motions=["1-3", "2-3"], nodes=20,
        ...                     workers=0)  # doctest: +SKIP
    """
    from ..handle import Handle
    from ..options import check_nodes
    from ..system import BimanualSystem
    from .variants import read_spec

    started = time.perf_counter()
    nodes = check_nodes(nodes)
    if not isinstance(warm_start, bool):
        raise InputError(f"warm_start must be True or False, got {warm_start!r}")
    if out is not None:
        from ..output import check_output_dir

        check_output_dir(out, "--out", command="scorecard")
    if models is None or isinstance(models, (str, Path)):
        variants = read_spec(models)
    else:
        variants = variants_from(models, paper=paper)
    every = all_motions()
    motions = list(every if motions is None else motions)
    bad = sorted(set(motions) - set(every))
    if bad or not motions:
        raise InputError(
            f"motions must be among {', '.join(every)}; got {', '.join(bad) or 'none'}"
        )
    base = system if system is not None else BimanualSystem.default()
    heavy_handle = Handle.named("heavy")
    statuses: dict[str, dict[str, str]] = {}
    groups = []
    for variant in variants:
        try:
            variant.check()
            light, heavy = variant.systems(base, heavy_handle)
        except Exception as error:  # noqa: BLE001 - a refused variant is its rows, not the end
            text = (
                str(error) if isinstance(error, InputError) else f"{type(error).__name__}: {error}"
            )
            statuses[variant.name] = {"status": "refused", "message": text}
            continue
        statuses[variant.name] = {"status": "pending", "message": ""}
        for jobs in job_groups(jobs_of(motions)):
            groups.append(
                {
                    "variant": variant,
                    "systems": {"light": light, "heavy": heavy},
                    "jobs": jobs,
                    "nodes": nodes,
                    "compile": compile,
                    "warm_start": warm_start,
                }
            )
    order = {key: k for k, (key, *_) in enumerate(jobs_of(motions))}
    results = sorted(_run(groups, workers, client), key=lambda row: order[row["job"]])
    result = _assemble(variants, results, statuses, nodes, motions)
    result.system = base
    result.compile = compile
    result.warm_start = warm_start
    result.elapsed_s = time.perf_counter() - started
    result.workers = workers if client is None else -1
    if out is not None:
        result.save(out)
    return result


def _run(groups: list[dict], workers: int, client: Any) -> list[dict[str, Any]]:
    if not groups:
        return []
    if client is None and workers == 0:
        return [row for group in groups for row in run_jobs(group)]
    from ..interrupts import watch_sigint
    from ..sweeps.cluster import close, local_client, wait_polling

    own_client = own_cluster = None
    interrupted = False
    with watch_sigint(defer=True) as stop:  # raised at a poll, between Dask's calls
        try:
            if client is None:
                own_client, own_cluster = local_client(workers)
                client = own_client
            futures = [client.submit(run_jobs, group, pure=False) for group in groups]
            rows = []
            for group, future in zip(groups, futures):
                wait_polling(future, stop)
                try:
                    rows += future.result()
                except Exception as error:  # noqa: BLE001 - a lost task is its jobs' rows
                    rows += _lost_rows(group, error)
        except KeyboardInterrupt:
            interrupted = True
            raise
        finally:
            close(own_client, own_cluster, interrupted)
    if stop():
        raise KeyboardInterrupt
    return rows


def _lost_rows(group: dict, error: Exception) -> list[dict[str, Any]]:
    """One error row for each job of a group whose task failed."""
    return [
        {
            "model": group["variant"].name,
            "job": key,
            "motion": motion,
            "handle": handle,
            "fint_ends": "free" if free else "given",
            "status": "error",
            "message": f"{type(error).__name__}: {error}",
        }
        for key, motion, handle, free in group["jobs"]
    ]


def job_metrics(trace: Trace) -> dict[str, float]:
    """The per-motion numbers of ``scorecard_metrics.csv``."""
    from ..path_metrics import max_perpendicular_deviation, signed_radius_of_curvature

    radius = signed_radius_of_curvature(trace.xy)
    s = (trace.t - trace.t[0]) / (trace.t[-1] - trace.t[0])
    dominance = trace.fn_left - trace.fn_right
    return {
        "radius_m": math.inf if radius is None else radius,
        "path_deviation_m": max_perpendicular_deviation(trace.xy),
        "peak_speed_mps": float(np.max(trace.speed)),
        "fint_start_N": float(trace.fint[0]),
        "fint_mean_N": float(np.mean(trace.fint)),
        "fint_min_N": float(np.min(trace.fint)),
        "fint_max_N": float(np.max(trace.fint)),
        "fint_end_N": float(trace.fint[-1]),
        "fint_peak_time": float(s[int(np.argmax(trace.fint))]),
        "speed_fint_correlation": pearson(trace.speed, trace.fint),
        "shear_ratio_max": float(
            np.max(np.abs(trace.ft_left - trace.ft_right) / np.maximum(trace.fint, 1e-9))
        ),
        "peak_resultant_N": float(np.max(trace.resultant)),
        "grip_load_ratio": float(np.max(trace.fint) / np.max(trace.resultant)),
        "left_dominance_first_half_N": float(np.mean(dominance[s < 0.5])),
        "left_dominance_second_half_N": float(np.mean(dominance[s > 0.5])),
    }


def _assemble(variants, results, statuses, nodes, motions) -> Scorecard:
    by_model: dict[str, list[dict]] = {}
    for row in results:
        by_model.setdefault(row["model"], []).append(row)
    findings_rows: list[dict[str, Any]] = []
    metrics: list[dict[str, Any]] = []
    for variant in variants:
        parameters = {k: parameter_text(v) for k, v in variant.parameters.items()}
        state = statuses[variant.name]
        traces = {}
        for row in by_model.get(variant.name, []):
            entry = {k: v for k, v in row.items() if k != "trace"}
            if row.get("status") == "solved" and "trace" in row:
                arrays = {
                    k: (np.asarray(v) if isinstance(v, list) else v)
                    for k, v in row["trace"].items()
                }
                trace = Trace(**arrays)
                traces[row["job"]] = trace
                entry.update(job_metrics(trace))
            metrics.append(entry)
        if state["status"] == "refused":
            outcomes = [(f, None, "refused", state["message"]) for f in FINDINGS]
        else:
            jobs = by_model.get(variant.name, [])
            unsolved = [r["job"] for r in jobs if r.get("status") != "solved"]
            state["status"] = "solved" if not unsolved else "partial" if traces else "failed"
            state["message"] = (
                ""
                if not unsolved
                else f"{len(unsolved)} of {len(jobs)} solves not solved: "
                + "; ".join(
                    f"{r['job']}: {r.get('status')} {r.get('message', '')}".strip()
                    for r in jobs
                    if r.get("status") != "solved"
                )[:400]
            )
            outcomes = evaluate(traces)
        for finding, outcome, status, message in outcomes:
            findings_rows.append(
                {
                    "model": variant.name,
                    "finding": finding.name,
                    "paper": finding.paper,
                    "model_value": math.nan if outcome is None else outcome.model_value,
                    "holds": False if outcome is None else bool(outcome.holds),
                    "status": status,
                    "message": message,
                    "detail": "" if outcome is None else outcome.detail,
                    **parameters,
                }
            )
    return Scorecard(variants, findings_rows, metrics, nodes, motions, statuses=statuses)
