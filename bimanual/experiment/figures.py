"""Figures of an analysed batch: paths with the mean, velocity profiles and forces with SD bands.

A session gets the same figures laid out per motion, one curve (or band) per subject, as the
paper's: trials and mean paths (Figs. 4-7), normalised velocity profiles with SD bands (Fig. 11),
interaction force and palm normal forces of chosen subjects, one line style per subject
(Figs. 8-10, 12); ``figures/index.md`` says which file is which.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt  # the backend is the user's; the command line picks Agg
import numpy as np

from ..path_metrics import minimum_jerk_normalized_velocity
from ..plots import draw_figures
from .session_analysis import FIGURES_FOLDER, SESSION_FIGURE_KINDS


def paths_figure(result):
    """Every trial's path (thin) and the mean path with its SD (thick), in the plane."""
    fig, ax = plt.subplots(figsize=(5, 4.5))
    for trial in result.trials:
        ax.plot(trial.normalized_path[:, 0], trial.normalized_path[:, 1], color="0.7", lw=0.7)
    mean, sd = result.mean_path, result.sd_path
    ax.plot(mean[:, 0], mean[:, 1], "k-", lw=2, label=f"mean of {len(result.trials)} trials")
    chord = mean[-1] - mean[0]
    if sd is None:  # one trial: no band
        pass
    elif abs(chord[0]) >= abs(chord[1]):  # band across the direction of travel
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


def _band(ax, x, mean, sd, label, colour, style="-"):
    ax.plot(x, mean, color=colour, lw=1.8, ls=style, label=label)
    if sd is not None:  # no band for a single trial
        ax.fill_between(x, mean - sd, mean + sd, color=colour, alpha=0.2)


def _minimum_jerk_reference(ax, tau, threshold: float, style: str, lw: float) -> None:
    """Minimum jerk normalised like the trials: cut where its speed crosses ``threshold``."""
    ax.plot(
        tau,
        minimum_jerk_normalized_velocity(tau, threshold),
        style,
        lw=lw,
        label=f"minimum jerk, cut at {100 * threshold:g} % like the trials",
    )


def velocity_figure(result):
    """Normalised velocity profiles (eq. 5), mean ± SD, against minimum jerk.

    Trials are normalised between onset and offset (``threshold`` of the peak speed), so the
    minimum-jerk reference is cut at the same threshold and normalised over that interval.
    """
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    tau = result.normalized_time
    for (name, (mean, sd)), colour in zip(
        result.normalized_velocity.items(), ("tab:blue", "tab:red", "tab:green")
    ):
        _band(ax, tau, mean, sd, f"d{name}/dtau", colour)
    _minimum_jerk_reference(ax, tau, result.options.threshold, "k--", lw=1)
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
        ax.set_ylim(bottom=0.0)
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


# -- sessions: per motion, one colour or line style per subject --------------------------------

SUBJECT_STYLES = ("-", "--", ":", "-.")
SESSION_DPI = 90
COMPONENT_COLOURS = {"x": "tab:blue", "y": "tab:red", "phi": "tab:green"}
COMPONENT_STYLES = {"x": "-", "y": "--", "phi": ":"}


def _subject_colours(subjects):
    cycle = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    return {s: cycle[k % len(cycle)] for k, s in enumerate(subjects)}


def _arrow(motion: str) -> str:
    return motion.replace("-", "→")


def session_paths_figure(session_result, motion: str):
    """(a) every trial's path, a colour per subject; (b) each subject's mean path with its SD
    band across the direction of travel (paper Figs. 4-7)."""
    fig, (ax_trials, ax_mean) = plt.subplots(1, 2, figsize=(9, 4.2))
    colours = _subject_colours(session_result.subjects)
    for subject in session_result.subjects:
        group = session_result.groups.get((subject, motion))
        if group is None:
            continue
        colour = colours[subject]
        for k, trial in enumerate(group.trials):
            path = trial.normalized_path
            label = f"{subject} ({len(group.trials)})" if k == 0 else None
            ax_trials.plot(path[:, 0], path[:, 1], color=colour, lw=0.6, alpha=0.7, label=label)
        mean, sd = group.mean_path, group.sd_path
        ax_mean.plot(mean[:, 0], mean[:, 1], color=colour, lw=2, label=subject)
        if sd is not None:
            chord = mean[-1] - mean[0]
            normal = np.array([-chord[1], chord[0]]) / np.linalg.norm(chord)
            spread = np.abs(sd @ normal)  # SD across the direction of travel
            upper, lower = mean + spread[:, None] * normal, mean - spread[:, None] * normal
            outline = np.vstack([upper, lower[::-1]])
            ax_mean.fill(outline[:, 0], outline[:, 1], color=colour, alpha=0.25, lw=0)
    ax_trials.set(xlabel="x [m]", ylabel="y [m]", title=f"(a) observed paths {_arrow(motion)}")
    ax_mean.set(xlabel="x [m]", title=f"(b) mean path ± SD {_arrow(motion)}")
    for ax in (ax_trials, ax_mean):
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    fig.subplots_adjust(
        left=0.08, right=0.98, bottom=0.14, top=0.9, wspace=0.25
    )  # fixed: no tight_layout pass
    return fig


def session_velocity_figure(session_result, motion: str):
    """Normalised velocity of each significant component (eq. 5), mean ± SD per subject (a
    colour per subject, as in the paths figure; a line style per component), against minimum
    jerk (paper Fig. 11b). The legend sits below the axes, clear of the peak."""
    fig, ax = plt.subplots(figsize=(6, 4.6))
    colours = _subject_colours(session_result.subjects)
    for subject in session_result.subjects:
        group = session_result.groups.get((subject, motion))
        if group is None:
            continue
        tau = group.normalized_time
        for name, (mean, sd) in group.normalized_velocity.items():
            style = COMPONENT_STYLES.get(name, "-")
            _band(ax, tau, mean, sd, f"{subject} d{name}/dτ", colours[subject], style)
    tau = np.linspace(0, 1, 101)
    _minimum_jerk_reference(ax, tau, session_result.options.threshold, "k", lw=0.8)
    ax.set(
        xlabel="normalised time",
        ylabel="normalised velocity",
        title=f"Velocity profiles {_arrow(motion)} (mean ± SD)",
    )
    ax.set_ylim(bottom=0.0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2)
    fig.subplots_adjust(left=0.12, right=0.97, top=0.92, bottom=0.38)
    return fig


def session_forces_figure(session_result, motion: str, subjects: list[str] | None = None):
    """(a) interaction force, (b) left and right palm normal forces of ``subjects`` (default
    all), mean ± SD per subject and line style, not averaged across subjects (paper Figs. 8-10,
    12)."""
    fig, (ax_fint, ax_fn) = plt.subplots(1, 2, figsize=(9, 3.5))
    drawn = 0
    for subject, style in zip(subjects or session_result.subjects, SUBJECT_STYLES * 8):
        group = session_result.groups.get((subject, motion))
        profiles = group.force_profiles() if group else {}
        if "fint" not in profiles:
            continue
        tau = group.normalized_time
        _band(ax_fint, tau, *profiles["fint"], f"{subject}", "k", style)
        _band(ax_fn, tau, *profiles["fn_left"], f"{subject} left", "tab:blue", style)
        _band(ax_fn, tau, *profiles["fn_right"], f"{subject} right", "tab:red", style)
        drawn += 1
    if not drawn:
        for ax in (ax_fint, ax_fn):
            ax.text(0.5, 0.5, "no force data", ha="center", transform=ax.transAxes)
    ax_fint.set(
        xlabel="normalised time", ylabel="fint [N]", title=f"(a) interaction force {_arrow(motion)}"
    )
    ax_fn.set(xlabel="normalised time", ylabel="fn [N]", title="(b) palm normal forces")
    for ax in (ax_fint, ax_fn):
        ax.grid(alpha=0.3)
        ax.set_ylim(bottom=0.0)  # forces from zero: tenths of a newton look as small as they are
        if drawn:
            ax.legend(fontsize=8, loc="lower right")
    fig.subplots_adjust(
        left=0.08, right=0.98, bottom=0.14, top=0.9, wspace=0.25
    )  # fixed: no tight_layout pass
    return fig


SESSION_FIGURES = {
    kind: (maker, *SESSION_FIGURE_KINDS[kind])
    for kind, maker in (
        ("paths", session_paths_figure),
        ("velocity", session_velocity_figure),
        ("forces", session_forces_figure),
    )
}


def _session_figure_makers(session_result, force_subjects=None):
    """``(file name, kind, motion, make)`` for every figure of a session, drawn on demand."""
    for motion in session_result.motions:
        for kind, (maker, _, _) in SESSION_FIGURES.items():
            extra = (force_subjects,) if kind == "forces" else ()
            yield (
                f"{kind}-{motion}.png",
                kind,
                motion,
                lambda maker=maker, motion=motion, extra=extra: maker(
                    session_result, motion, *extra
                ),
            )


def session_figures(session_result, out_dir=None, force_subjects=None) -> dict[str, object]:
    """Every figure of a session, ``{"paths-2-3.png": Figure, ...}``; saved if ``out_dir``."""
    figures = {
        name: make() for name, _, _, make in _session_figure_makers(session_result, force_subjects)
    }
    if out_dir is not None:
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        for name, fig in figures.items():
            fig.savefig(out_dir / name, dpi=SESSION_DPI)
    return figures


def save_session_figures(session_result, out_dir, force_subjects=None) -> list[dict[str, str]]:
    """Save every figure and ``index.md``; returns the figure list (file, motion, shows, paper)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    index = []
    for name, kind, motion, make in _session_figure_makers(session_result, force_subjects):
        fig = make()  # one figure open at a time
        fig.savefig(out_dir / name, dpi=SESSION_DPI)
        plt.close(fig)
        _, shows, paper = SESSION_FIGURES[kind]
        index.append(
            {"file": f"{out_dir.name}/{name}", "motion": motion, "shows": shows, "paper": paper}
        )
    lines = [
        "# Figures",
        "",
        "| file | motion | shows | as the paper's |",
        "| --- | --- | --- | --- |",
    ]
    lines += [
        f"| [{Path(item['file']).name}]({Path(item['file']).name}) | {_arrow(item['motion'])} "
        f"| {item['shows']} | {item['paper']} |"
        for item in index
    ]
    subjects = ", ".join(session_result.subjects)
    lines += ["", f"Subjects: {subjects}. Line styles or colours follow that order."]
    (out_dir / "index.md").write_text("\n".join(lines) + "\n")
    return index


def plot_session(
    session_result, out_dir: str | Path | None = None, force_subjects: list[str] | None = None
) -> dict[str, object]:
    """The figures of a session per motion (``{file name: Figure}``); with ``out_dir`` each is
    saved (and closed, one open at a time) into ``out_dir/figures/`` with ``index.md``."""
    if out_dir is None:
        return session_figures(session_result, None, force_subjects)
    if not session_result:
        return {}
    folder = Path(out_dir) / FIGURES_FOLDER
    save_session_figures(session_result, folder, force_subjects)
    return {}


__all__ = [
    "ANALYSIS_FIGURES",
    "SESSION_FIGURES",
    "analysis_figures",
    "plot_session",
    "save_session_figures",
    "session_figures",
]
