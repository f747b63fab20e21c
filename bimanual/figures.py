"""Figures of any result, and a result saved with its figures: results are data, figures import them.

Every result of the toolkit writes its own data files (``result.save(out_dir)``: CSV, JSON,
``system.json`` with the URDF copies) and knows nothing of matplotlib. This module, above the
results and the figures, puts both together:

- `plot` draws the figures of any result (``{file name: Figure}``), saved into ``out_dir``
  when given;
- `save` writes a result's files and then its figures into ``out_dir``.

Which figures a result has is the table `FIGURES` (result type -> its figure function), looked
up by the result's class and its bases.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .errors import InputError

FIGURES: dict[str, str] = {
    "bimanual.solution.Solution": "bimanual.plots:plot_solution",
    "bimanual.spatial.solution.SpatialSolution": "bimanual.spatial.plots:plot_spatial_solution",
    "bimanual.comparison.Comparison": "bimanual.plots:plot_comparison",
    "bimanual.spatial.compare.SpatialComparison": "bimanual.spatial.plots:plot_comparison",
    "bimanual.fit.TrialFit": "bimanual.fit_figures:plot_fit",
    "bimanual.identification.Identification": "bimanual.fit_figures:plot_identification",
    "bimanual.experiment.analysis.AnalysisResult": "bimanual.experiment.figures:analysis_figures",
    "bimanual.experiment.session_analysis.SessionResult": "bimanual.experiment.figures:plot_session",
}
"""``module.Class`` of a result -> ``module:function(result, out_dir=None, **options)`` that
draws its figures (and saves them into ``out_dir`` when given)."""


def figure_function(result: Any) -> Callable[..., dict[str, Any]]:
    """The figure function of ``result``'s class (or of a base class) in `FIGURES`."""
    for cls in type(result).__mro__:
        entry = FIGURES.get(f"{cls.__module__}.{cls.__qualname__}")
        if entry is not None:
            module, name = entry.split(":")
            return getattr(importlib.import_module(module), name)
    raise InputError(f"no figures for a {type(result).__name__} (results with figures: {_kinds()})")


def plot(result: Any, out_dir: str | Path | None = None, **options: Any) -> dict[str, Any]:
    """The figures of ``result`` as ``{file name: Figure}``, saved into ``out_dir`` if given.

    ``options`` go to the figure function (a session's ``force_subjects``, say).

    Examples:
        >>> import bimanual as bm
        >>> system = bm.BimanualSystem.default()
        >>> solution = bm.solve(system, bm.Task.parse_motion("1-3"), nodes=20, compile=False)
        >>> sorted(bm.plot(solution))
        ['interaction_force.png', 'palm_forces.png', 'path.png', 'torques.png', 'velocity.png']
    """
    return figure_function(result)(result, out_dir, **options)


def save(result: Any, out_dir: str | Path, figures: bool = True, **options: Any) -> Path:
    """Write ``result``'s files into ``out_dir`` (its ``save``), then its figures (`plot`) unless
    ``figures`` is false. The figures are closed once written.

    Examples:
        >>> import bimanual as bm
        >>> system = bm.BimanualSystem.default()
        >>> solution = bm.solve(system, bm.Task.parse_motion("1-3"), nodes=20, compile=False)
        >>> folder = bm.save(solution, "results/1-3")  # solution.csv, summary.json, system.json, figures
        >>> (folder / "path.png").is_file()
        True
    """
    folder = Path(result.save(out_dir) or out_dir)
    if figures:
        close(plot(result, folder, **options))
    return folder


def close(figures: dict[str, Any]) -> None:
    """Free the memory of drawn figures."""
    import matplotlib.pyplot as plt

    for fig in figures.values():
        plt.close(fig)


def _kinds() -> str:
    return ", ".join(name.rsplit(".", 1)[1] for name in FIGURES)
