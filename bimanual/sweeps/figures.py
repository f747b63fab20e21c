"""Figures of a sweep's table: any summary column against any swept parameter."""

from __future__ import annotations

from typing import Any

from ..errors import InputError

LABELS = {  # the swept parameters and the summary columns a reader plots most
    "mu": "friction coefficient mu",
    "mass": "handle mass [kg]",
    "duration": "movement time [s]",
    "fint": "interaction force at the ends [N]",
    "objective": "objective (in the cost's units)",
    "radius_of_curvature_m": "signed radius of curvature [m]",
    "path_deviation_max_m": "largest deviation from the straight line [m]",
    "normalized_peak_velocity": "normalised peak velocity",
    "fint_N.max": "largest interaction force [N]",
    "fint_N.min": "least interaction force [N]",
    "min_friction_margin_N": "least friction margin [N]",
    "peak_torque_Nm": "largest joint torque [N m]",
    "solve_time_s": "solve time [s]",
}
UNITS = {"_m": "m", "_N": "N", "_Nm": "N m", "_s": "s", "_mps": "m/s", "_kg": "kg"}


def column_label(name: str) -> str:
    """An axis label for a sweep column: `LABELS`, else the name with the unit its suffix
    states (``_m``, ``_N``, ``_Nm``, ``_s``, ``_mps``, ``_kg``; ``parent.child`` columns by the
    parent's suffix)."""
    if name in LABELS:
        return LABELS[name]
    parent, _, child = name.partition(".")
    for suffix, unit in sorted(UNITS.items(), key=lambda item: -len(item[0])):
        if parent.endswith(suffix):
            words = parent[: -len(suffix)].replace("_", " ")
            return f"{words}{' ' + child if child else ''} [{unit}]"
    return name.replace("_", " ")


def plot_sweep(
    table,
    y: str = "radius_of_curvature_m",
    x: str = "mu",
    group: str | None = "motion",
    solved_only: bool = True,
    ax: Any = None,
) -> Any:
    """Plot column ``y`` against the swept parameter ``x``, one line per value of ``group``.

    Cases that share ``x`` and ``group`` but differ in another parameter are averaged (the
    line shows their mean). With ``solved_only`` the rows whose status is not ``solved`` are
    left out; where a group has no solved case at some ``x`` its line has a gap there, and an
    ``x`` at which no case solved is marked in the axes. Axis labels carry the units
    (`column_label`).

    Returns:
        figure: the matplotlib ``Figure``.

    Raises:
        InputError: ``x``, ``y`` or ``group`` is not a column of ``table``.

    Examples:
        >>> import pandas as pd
        >>> import bimanual as bm
        >>> table = pd.DataFrame({"motion": ["1-3", "1-3", "2-3", "2-3"], "mu": [0.8, 1.0, 0.8, 1.0],
        ...                       "status": ["solved"] * 4, "radius_of_curvature_m": [2.1, 2.3, -1.0, -1.2]})
        >>> figure = bm.plot_sweep(table)  # a table of bm.sweep
        >>> [line.get_label() for line in figure.axes[0].get_lines()]
        ['motion 1-3', 'motion 2-3']
    """
    import matplotlib.pyplot as plt
    import numpy as np

    for name in (x, y) + ((group,) if group else ()):
        if name not in table.columns:
            raise InputError(
                f"plot_sweep: no column {name!r}; columns: {', '.join(map(str, table.columns))}"
            )
    rows = table[table["status"] == "solved"] if solved_only else table
    if ax is None:
        fig, ax = plt.subplots(figsize=(6, 4))
    else:
        fig = ax.figure
    xs = np.array(sorted(table[x].unique()))
    groups = sorted(table[group].unique(), key=str) if group else [None]
    for value in groups:
        subset = rows if value is None else rows[rows[group] == value]
        means = subset.groupby(x)[y].mean() if len(subset) else None
        ys = [float(means[v]) if means is not None and v in means.index else np.nan for v in xs]
        ax.plot(xs, ys, marker="o", label=None if value is None else f"{group} {value}")
    unsolved = [v for v in xs if not (rows[x] == v).any()]
    for v in unsolved:  # an x at which no case solved: say so where its points would be
        ax.text(
            v,
            0.5,
            "no case solved",
            rotation=90,
            ha="center",
            va="center",
            color="0.4",
            transform=ax.get_xaxis_transform(),
        )
    if len(xs) > 1:
        pad = 0.05 * float(xs.max() - xs.min())
        ax.set_xlim(float(xs.min()) - pad, float(xs.max()) + pad)
    ax.set_xlabel(column_label(x))
    ax.set_ylabel(column_label(y))
    if group:
        ax.legend(fontsize="small")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig
