"""Figures of an analysed batch: paths with the mean, velocity profiles and forces with SD bands."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt  # the backend is the user's; the command line picks Agg

from ..plots import draw_figures


def paths_figure(result):
    """Every trial's path (thin) and the mean path with its SD (thick), in the plane."""
    fig, ax = plt.subplots(figsize=(5, 4.5))
    for trial in result.trials:
        ax.plot(trial.normalized_path[:, 0], trial.normalized_path[:, 1], color="0.7", lw=0.7)
    mean, sd = result.mean_path, result.sd_path
    ax.plot(mean[:, 0], mean[:, 1], "k-", lw=2, label=f"mean of {len(result.trials)} trials")
    chord = mean[-1] - mean[0]
    if abs(chord[0]) >= abs(chord[1]):  # band across the direction of travel
        ax.fill_between(
            mean[:, 0],
            mean[:, 1] - sd[:, 1],
            mean[:, 1] + sd[:, 1],
            color="tab:blue",
            alpha=0.25,
            label="± SD (y)",
        )
    else:
        ax.fill_betweenx(
            mean[:, 1],
            mean[:, 0] - sd[:, 0],
            mean[:, 0] + sd[:, 0],
            color="tab:blue",
            alpha=0.25,
            label="± SD (x)",
        )
    ax.set(xlabel="x [m]", ylabel="y [m]", title=f"Paths {result.motion or ''}".strip())
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def _band(ax, x, mean, sd, label, colour):
    ax.plot(x, mean, color=colour, lw=1.8, label=label)
    ax.fill_between(x, mean - sd, mean + sd, color=colour, alpha=0.2)


def velocity_figure(result):
    """Normalised velocity profiles (eq. 5), mean ± SD, against minimum jerk."""
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    tau = result.normalized_time
    for (name, (mean, sd)), colour in zip(
        result.normalized_velocity.items(), ("tab:blue", "tab:red", "tab:green")
    ):
        _band(ax, tau, mean, sd, f"d{name}/dtau", colour)
    ax.plot(tau, 30 * tau**2 - 60 * tau**3 + 30 * tau**4, "k--", lw=1, label="minimum jerk")
    ax.set(
        xlabel="normalised time",
        ylabel="normalised velocity",
        title="Velocity profiles (mean ± SD)",
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def forces_figure(result):
    """Interaction force and palm normal forces over normalised time, mean ± SD."""
    profiles = result.force_profiles()
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.5))
    tau = result.normalized_time
    if "fint" in profiles:
        _band(axes[0], tau, *profiles["fint"], "fint", "k")
        _band(axes[1], tau, *profiles["fn_left"], "fn left", "tab:blue")
        _band(axes[1], tau, *profiles["fn_right"], "fn right", "tab:red")
    else:
        for ax in axes:
            ax.text(0.5, 0.5, "no force data", ha="center", transform=ax.transAxes)
    axes[0].set(xlabel="normalised time", ylabel="fint [N]", title="Interaction force")
    axes[1].set(xlabel="normalised time", ylabel="normal force [N]", title="Palm normal forces")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


ANALYSIS_FIGURES = {
    "paths.png": paths_figure,
    "velocity.png": velocity_figure,
    "forces.png": forces_figure,
}


def analysis_figures(result, out_dir: str | Path | None = None) -> dict[str, object]:
    """All figures of an analysed batch; saved into ``out_dir`` when given."""
    return draw_figures(ANALYSIS_FIGURES, result, out_dir)


def save_analysis_figures(result, out_dir: str | Path) -> None:
    for fig in analysis_figures(result, out_dir).values():
        plt.close(fig)


__all__ = ["ANALYSIS_FIGURES", "analysis_figures", "save_analysis_figures"]
