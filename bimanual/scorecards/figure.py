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


def plot_scorecard(card, path: str | Path | None = None):
    """Draw the scorecard; saved to ``path`` when given. Returns the figure."""
    import matplotlib

    if path is not None:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    from .findings import FINDING_NAMES

    models = [v.name for v in card.variants]
    table = card.table()
    codes, labels = [], []
    for model in models:
        code_row, label_row = [], []
        for name in FINDING_NAMES:
            row = table[(model, name)]
            code = 0 if row["status"] != "ok" else (2 if row["holds"] else 1)
            code_row.append(code)
            label_row.append(_text(row["model_value"]) if row["status"] == "ok" else row["status"])
        codes.append(code_row)
        labels.append(label_row)
    counts = card.holds_count()
    width = 2.0 + 0.9 * len(FINDING_NAMES)
    height = 1.8 + 0.45 * len(models)
    figure, axes = plt.subplots(figsize=(width, height))
    axes.imshow(codes, cmap=ListedColormap([MISSING, FAILS, HOLDS]), vmin=0, vmax=2, aspect="auto")
    for i, label_row in enumerate(labels):
        for j, label in enumerate(label_row):
            axes.text(j, i, label, ha="center", va="center", fontsize=7)
    axes.set_xticks(range(len(FINDING_NAMES)))
    axes.set_xticklabels(FINDING_NAMES, rotation=40, ha="right", fontsize=7)
    axes.set_yticks(range(len(models)))
    axes.set_yticklabels([f"{m} ({counts[m]}/{len(FINDING_NAMES)})" for m in models], fontsize=8)
    axes.set_xticks([x - 0.5 for x in range(1, len(FINDING_NAMES))], minor=True)
    axes.set_yticks([y - 0.5 for y in range(1, len(models))], minor=True)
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
