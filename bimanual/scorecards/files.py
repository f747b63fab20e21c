"""A scorecard's folder: the findings table, the per-motion metrics, the inputs, the figure.

- ``scorecard.csv``: long form, a row per model and finding, columns `COLUMNS` then the
  models' parameters (empty where a model leaves one at its default);
- ``scorecard_metrics.csv``: a row per model and solve (`bimanual.scorecards.run.job_metrics`);
- ``scorecard.json``: the findings with their rules, the models, nodes, motions, versions;
- ``scorecard.png``: models by findings, each cell coloured by whether it holds, its value;
- ``system.json`` and the URDF copies of the system every model starts from.

The folder is written as every result is (`bimanual.output.replace_dir`: checked, atomic,
replaced only when the toolkit wrote it, the marker naming the command).
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Any

from ..json_text import json_text
from ..output import replace_dir

COLUMNS = ("model", "finding", "paper", "model_value", "holds", "status", "message", "detail")
METRIC_FIRST = ("model", "job", "motion", "handle", "fint_ends", "status", "message")


def _csv(rows: list[dict[str, Any]], columns: list[str]) -> str:
    stream = io.StringIO()
    writer = csv.DictWriter(stream, fieldnames=columns, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: _cell(row.get(k, "")) for k in columns})
    return stream.getvalue()


def _cell(value: Any) -> Any:
    if isinstance(value, float) and math.isnan(value):
        return "nan"
    if isinstance(value, bool):
        return "true" if value else "false"
    return value


def findings_csv(card) -> str:
    return _csv(card.rows, [*COLUMNS, *card.parameter_columns])


def metrics_csv(card) -> str:
    columns = list(METRIC_FIRST)
    for row in card.metrics:
        columns += [k for k in row if k not in columns]
    return _csv(card.metrics, columns)


def write_scorecard(card, folder: str | Path) -> None:
    """Write the scorecard's files into an existing ``folder`` (no checks, not atomic)."""
    folder = Path(folder)
    (folder / "scorecard.csv").write_text(findings_csv(card))
    (folder / "scorecard_metrics.csv").write_text(metrics_csv(card))
    (folder / "scorecard.json").write_text(json_text(card.description()))
    if card.system is not None:
        card.system.save(folder)
    from .figure import close, plot_scorecard

    close(plot_scorecard(card, folder / "scorecard.png"))


def save_scorecard(card, out: str | Path, command: str | None = "scorecard") -> Path:
    """Write the scorecard's files into ``out`` (replaced whole, atomically)."""
    with replace_dir(out, command=command) as folder:
        write_scorecard(card, folder)
    return Path(out)
