"""Figures of model against recording: a trial's fit (paper Figs. 13-14) and an identification."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .plots import plot_solution  # noqa: E402

if TYPE_CHECKING:
    from .fit import Profiles, TrialFit
    from .identification import Identification

MODEL, TRIAL, BAND = "tab:red", "black", "0.8"


def _band_across_path(paths: np.ndarray):
    """Mean path and the polygon of +- one SD across it (SD of the offsets along the normal)."""
    mean = paths.mean(axis=0)
    tangent = np.gradient(mean, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-12)
    normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
    offsets = np.einsum("tij,ij->ti", paths - mean, normal)
    sd = offsets.std(axis=0, ddof=1)
    upper, lower = mean + normal * sd[:, None], mean - normal * sd[:, None]
    return mean, np.vstack([upper, lower[::-1]])


def _time_band(ax, group: list[Profiles], values, duration: float) -> None:
    if len(group) < 2:
        return
    stack = np.array([values(g) for g in group])
    time = group[0].normalized_time * duration
    mean, sd = stack.mean(axis=0), stack.std(axis=0, ddof=1)
    ax.fill_between(
        time,
        mean - sd,
        mean + sd,
        color=BAND,
        label=f"± SD of {len(group)} trials (normalised time)",
    )


def fit_figure(fit: TrialFit, out_dir: str | Path | None = None):
    """Path, x and y velocity, interaction force and palm normal forces of model and trial.

    Three rows of two panels, sized for a page's width. The across-trial SD bands are drawn over
    normalised time, stretched to this trial's duration: a trial faster than the group's mean
    has its speed peak above the band.
    """
    model, trial = fit.model, fit.observed
    duration = trial.duration
    time = trial.normalized_time * duration
    fig, grid = plt.subplots(3, 2, figsize=(9, 11))
    axes = np.array([[grid[0, 0], grid[0, 1], grid[1, 0]], [grid[1, 1], grid[2, 0], grid[2, 1]]])
    ax = axes[0, 0]
    if len(fit.group) > 1:
        _, band = _band_across_path(np.array([g.path for g in fit.group]))
        ax.fill(band[:, 0], band[:, 1], color=BAND, label=f"± SD of {len(fit.group)} trials")
    ax.plot(trial.path[:, 0], trial.path[:, 1], color=TRIAL, lw=1.5, label="observed")
    ax.plot(model.path[:, 0], model.path[:, 1], "--", color=MODEL, lw=1.5, label="predicted")
    ax.set(xlabel="x [m]", ylabel="y [m]", title="Path (Fig. 13a)", aspect="equal")
    ax.legend(fontsize=8)
    reference = fit.task.minimum_jerk(time)[1]
    for ax, j, name in ((axes[0, 1], 0, "x"), (axes[0, 2], 1, "y")):
        _time_band(ax, fit.group, lambda g, j=j: g.velocity_profile[:, j], duration)
        ax.plot(time, trial.velocity_profile[:, j], color=TRIAL, label="observed")
        ax.plot(time, model.velocity_profile[:, j], "--", color=MODEL, label="predicted")
        ax.plot(time, reference[:, j], ":", color="tab:green", label="minimum jerk (same ends)")
        ax.set(xlabel="time from onset [s]", ylabel=f"v{name} [m/s]", title=f"v{name} (Fig. 14)")
        ax.legend(fontsize=8)
    ax = axes[1, 0]
    if "fint" in trial.forces:
        _time_band(
            ax, [g for g in fit.group if "fint" in g.forces], lambda g: g.forces["fint"], duration
        )
        ax.plot(time, trial.forces["fint"], color=TRIAL, label="observed")
    ax.plot(time, model.forces["fint"], "--", color=MODEL, label="predicted")
    ax.set(xlabel="time from onset [s]", ylabel="fint [N]", title="Interaction force (Fig. 13b)")
    ax.legend(fontsize=8)
    ax = axes[1, 1]
    for side, colour in (("left", "tab:blue"), ("right", "tab:orange")):
        if f"fn_{side}" in trial.forces:
            ax.plot(time, trial.forces[f"fn_{side}"], color=colour, label=f"{side} observed")
        ax.plot(time, model.forces[f"fn_{side}"], "--", color=colour, label=f"{side} predicted")
    ax.set(xlabel="time from onset [s]", ylabel="fn [N]", title="Palm normal forces")
    ax.legend(fontsize=8)
    ax = axes[1, 2]
    ax.axis("off")
    m = fit.metrics
    lines = [
        f"trial {Path(fit.trial.file).name}",
        f"cost {'+'.join(f'{w:.3g}*{k}' for k, w in fit.cost.items())}",
        f"path RMSE {1000 * m['path_rmse_m']:.2f} mm",
        f"velocity RMSE {1000 * m['velocity_rmse_mps']['overall']:.1f} mm/s",
        f"peak speed error {100 * m['peak_speed_error']:+.1f} %",
        f"peak time error {1000 * m['peak_time_error_s']:+.0f} ms",
    ]
    if "fint_rmse_N" in m:
        corr = m["fint_speed_correlation"]
        lines += [
            f"fint RMSE {m['fint_rmse_N']:.2f} N",
            "fint-speed correlation: "
            + ", ".join(f"{k} {'-' if v is None else format(v, '+.2f')}" for k, v in corr.items()),
        ]
    ax.text(0, 1, "\n".join(lines), va="top", family="monospace", fontsize=9)
    fig.tight_layout()
    if out_dir is not None:
        fig.savefig(Path(out_dir) / "fit.png", dpi=120)
        plt.close(fig)
    return fig


def plot_fit(fit: TrialFit, out_dir: str | Path | None = None) -> dict[str, object]:
    """The prediction's figures (`bimanual.plots.plot_solution`) and ``fit.png``
    (`fit_figure`); saved into ``out_dir`` when given."""
    figures = plot_solution(fit.solution, out_dir)
    figures["fit.png"] = fit_figure(fit, out_dir)
    return figures


def plot_identification(result: Identification, out_dir: str | Path | None = None) -> dict:
    """``{"identify.png": identification_figure}``, saved into ``out_dir`` when given."""
    return {"identify.png": identification_figure(result, out_dir)}


ERROR_LABEL = "fit error (dimensionless)"
ERROR_NOTE = (
    "fit error = velocity RMSE / peak speed + path RMSE / path length"
    " (+ fint RMSE / mean fint with forces); mean over the trials"
)


def identification_figure(
    result: Identification,
    out_dir: str | Path | None = None,
    true_weights: dict[str, float] | None = None,
):
    """Fit error over the weights (two or three terms) and predicted speed against the trials.

    The fit error is `bimanual.fit_metrics`' dimensionless ``fit_error`` (noted under the
    figure), its axis from zero; ``true_weights`` (the weights that generated synthetic trials,
    when known) are drawn beside the identified ones.
    """
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4.4))
    terms = result.terms
    grid, errors = np.array(result.grid_weights), np.array(result.grid_error)
    if len(terms) == 2:
        order = np.argsort(grid[:, 1])
        left.plot(grid[order, 1], errors[order], "o-", color="k")
        left.axvline(result.weights[terms[1]], color=MODEL, label="identified")
        low, high = result.ci95[terms[1]]
        left.axvspan(low, high, color=MODEL, alpha=0.15, label="95 % CI (bootstrap)")
        if true_weights and terms[1] in true_weights:
            left.axvline(true_weights[terms[1]], color="tab:blue", ls="--", label="true weight")
        left.set(xlabel=f"weight of {terms[1]} (1 − weight of {terms[0]})", ylabel=ERROR_LABEL)
        left.set_ylim(bottom=0.0)
        left.legend(fontsize=8)
    elif len(terms) == 3:
        points = left.tricontourf(grid[:, 1], grid[:, 2], errors, levels=12, cmap="viridis")
        fig.colorbar(points, ax=left, label=ERROR_LABEL)
        left.plot(result.weights[terms[1]], result.weights[terms[2]], "r*", ms=12)
        if true_weights and terms[1] in true_weights and terms[2] in true_weights:
            left.plot(true_weights[terms[1]], true_weights[terms[2]], "bx", ms=10, mew=2)
        left.set(xlabel=f"weight of {terms[1]}", ylabel=f"weight of {terms[2]}")
    else:
        left.bar(range(len(terms)), [result.weights[t] for t in terms], tick_label=terms)
        left.set(ylabel="weight")
    left.set_title("Fit error over the weights")
    for k, fit in enumerate(result.fits):
        time = fit.observed.normalized_time
        right.plot(time, fit.observed.speed, color=TRIAL, lw=1, label="trials" if k == 0 else None)
        right.plot(
            time, fit.model.speed, "--", color=MODEL, lw=1, label="predicted" if k == 0 else None
        )
    right.set(
        xlabel="normalised time", ylabel="speed [m/s]", title="Identified mix against the trials"
    )
    right.set_ylim(bottom=0.0)
    right.legend(fontsize=8)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    fig.text(0.5, 0.01, ERROR_NOTE, ha="center", fontsize=8)
    if out_dir is not None:
        fig.savefig(Path(out_dir) / "identify.png", dpi=120)
        plt.close(fig)
    return fig
