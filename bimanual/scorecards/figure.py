"""The scorecard's figure: models (rows) by findings (columns), a cell per pair coloured by
whether the finding holds (green), fails (red) or could not be computed (grey), with the
model's value written in it."""

from __future__ import annotations

import math
from pathlib import Path

HOLDS, FAILS, MISSING = "#7fc97f", "#f0827d", "#d9d9d9"


def _text(value: float) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    if math.isinf(value):
        return "inf"
    return f"{value:.3g}" if abs(value) >= 1e-3 or value == 0 else f"{value:.1e}"


def plot_scorecard(card, path: str | Path | None = None, findings_as_rows: bool = False):
    """Draw the scorecard; saved to ``path`` when given. Returns the figure.

    Models are rows and findings columns (wide, for a file); ``findings_as_rows`` turns the
    table (tall, for a page's width).
    """
    import matplotlib

    if path is not None:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    from .findings import FINDING_NAMES

    models = [v.name for v in card.variants]
    table = card.table()
    counts = card.holds_count()
    codes, labels = [], []
    for model in models:
        code_row, label_row = [], []
        for name in FINDING_NAMES:
            row = table[(model, name)]
            code_row.append(0 if row["status"] != "ok" else (2 if row["holds"] else 1))
            label_row.append(_text(row["model_value"]) if row["status"] == "ok" else row["status"])
        codes.append(code_row)
        labels.append(label_row)
    row_names = [f"{m} ({counts[m]}/{len(FINDING_NAMES)})" for m in models]
    column_names = list(FINDING_NAMES)
    if findings_as_rows:
        codes, labels = [list(c) for c in zip(*codes)], [list(c) for c in zip(*labels)]
        row_names, column_names = column_names, row_names
    width = 2.6 + 0.85 * len(column_names)
    height = 1.9 + 0.42 * len(row_names)
    figure, axes = plt.subplots(figsize=(width, height))
    axes.imshow(codes, cmap=ListedColormap([MISSING, FAILS, HOLDS]), vmin=0, vmax=2, aspect="auto")
    size = 8 if findings_as_rows else 7
    for i, label_row in enumerate(labels):
        for j, label in enumerate(label_row):
            axes.text(j, i, label, ha="center", va="center", fontsize=size)
    axes.set_xticks(range(len(column_names)))
    axes.set_xticklabels(column_names, rotation=40, ha="right", fontsize=size + 1)
    axes.set_yticks(range(len(row_names)))
    axes.set_yticklabels(row_names, fontsize=size + 1)
    axes.set_xticks([x - 0.5 for x in range(1, len(column_names))], minor=True)
    axes.set_yticks([y - 0.5 for y in range(1, len(row_names))], minor=True)
    axes.grid(which="minor", color="white", linewidth=1.5)
    axes.tick_params(which="minor", length=0)
    axes.set_title(
        f"Scorecard: findings that hold (green), fail (red), not computed (grey); N = {card.nodes}",
        fontsize=9,
    )
    figure.tight_layout()
    if path is not None:
        figure.savefig(path, dpi=150)
    return figure


def close(figure) -> None:
    import matplotlib.pyplot as plt

    plt.close(figure)
