"""Paper-style figures of solutions (Fig. 8, 12, 13, 14 of the paper), written as PNG files.

Every function returns the matplotlib figure; `save_solution_figures` writes them all.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib.pyplot as plt  # the backend is the user's; the command line picks Agg
import numpy as np

from .path_metrics import minimum_jerk
from .task import target_set

if TYPE_CHECKING:
    from .solution import Solution

LEFT, RIGHT = "tab:blue", "tab:red"


def _minimum_jerk_velocity(s: np.ndarray) -> np.ndarray:
    return minimum_jerk(s)[1]


def draw_arms(ax, solution: Solution, index: int, style: str = "-", alpha: float = 1.0) -> None:
    """Both arms and the handle at node ``index``."""
    for side, q, colour in (("left", solution.q_left, LEFT), ("right", solution.q_right, RIGHT)):
        points = solution.system.arms[side].joint_positions(q[index])
        ax.plot(
            points[:, 0], points[:, 1], style, color=colour, alpha=alpha, lw=2, marker="o", ms=3
        )
    p, w = solution.p[index], solution.system.handle.width
    ends = p[:2] + np.outer([-w / 2, w / 2], [np.cos(p[2]), np.sin(p[2])])
    ax.plot(ends[:, 0], ends[:, 1], "k-", lw=4, alpha=alpha, solid_capstyle="butt")


def path_figure(solution: Solution, label: str = "model"):
    """The handle path in the plane, the targets, and the arms at start and goal."""
    fig, ax = plt.subplots(figsize=(5.5, 5))
    draw_arms(ax, solution, 0, alpha=0.35)
    draw_arms(ax, solution, -1, alpha=0.9)
    ax.plot(solution.p[:, 0], solution.p[:, 1], "k-", lw=1.5, label=f"path ({label})")
    ax.plot(
        *np.array([solution.task.start[:2], solution.task.goal[:2]]).T,
        "k:",
        lw=1,
        label="straight line",
    )
    for name, pose in target_set()["targets"].items():
        ax.plot(pose[0], pose[1], "s", color="tab:orange", ms=7)
        ax.annotate(name, pose[:2], textcoords="offset points", xytext=(6, 4))
    ax.set(
        xlabel="x [m] (to the right)",
        ylabel="y [m] (forward)",
        title=f"Motion {solution.task.name}",
    )
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    return fig


def velocity_figure(solution: Solution):
    """Normalised velocity profiles (paper eq. 5) against normalised time, with minimum jerk."""
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    s = solution.t / solution.task.duration
    for name, profile in solution.normalized_velocities().items():
        ax.plot(s, profile, lw=1.8, label=f"d{name}/dtau")
    ax.plot(s, _minimum_jerk_velocity(s), "k--", lw=1, label="minimum jerk")
    ax.set(xlabel="normalised time", ylabel="normalised velocity", title="Velocity profiles")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def interaction_force_figure(solution: Solution):
    """Interaction force ``fint = fn_left + fn_right`` over time (paper Fig. 8a, 13b)."""
    fig, ax = plt.subplots(figsize=(5.5, 3.5))
    ax.plot(solution.t, solution.forces.fint, "k-", lw=1.8)
    ax.set(xlabel="t [s]", ylabel="fint [N]", title="Interaction force")
    ax.grid(alpha=0.3)
    return fig


def palm_forces_figure(solution: Solution):
    """Left and right palm normal forces over time (paper Fig. 8b, 12b)."""
    fig, ax = plt.subplots(figsize=(5.5, 3.5))
    ax.plot(solution.t, solution.forces.fn_left, color=LEFT, lw=1.8, label="fn left")
    ax.plot(solution.t, solution.forces.fn_right, color=RIGHT, lw=1.8, label="fn right")
    minimum = solution.forces.fz_left / solution.system.mu if solution.system.mu > 0 else None
    if minimum is not None:
        ax.plot(solution.t, minimum, ":", color="gray", lw=1, label="fz / mu (slip without shear)")
    ax.set(xlabel="t [s]", ylabel="normal force [N]", title="Palm normal forces")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def torque_figure(solution: Solution):
    """Joint torques of both arms."""
    fig, axes = plt.subplots(1, 2, figsize=(8, 3.5), sharey=True)
    joints = ("shoulder", "elbow", "wrist")
    for k, (ax, side) in enumerate(zip(axes, ("left", "right"))):
        for j in range(3):
            ax.plot(solution.t, solution.tau[:, 3 * k + j], lw=1.5, label=joints[j])
        ax.set(xlabel="t [s]", title=f"{side} arm")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("torque [N m]")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    return fig


SOLUTION_FIGURES = {
    "path.png": path_figure,
    "velocity.png": velocity_figure,
    "interaction_force.png": interaction_force_figure,
    "palm_forces.png": palm_forces_figure,
    "torques.png": torque_figure,
}


def save_solution_figures(solution: Solution, out_dir: str | Path) -> list[Path]:
    """Write every figure of `SOLUTION_FIGURES` into ``out_dir``."""
    figures = plot_solution(solution, out_dir)
    for fig in figures.values():
        plt.close(fig)
    return [Path(out_dir) / name for name in figures]


def draw_figures(makers: dict, subject, out_dir: str | Path | None = None) -> dict[str, object]:
    """``{file name: maker(subject)}``; each figure saved as ``out_dir/<file name>`` when given."""
    figures = {name: make(subject) for name, make in makers.items()}
    if out_dir is not None:
        Path(out_dir).mkdir(parents=True, exist_ok=True)
        for name, fig in figures.items():
            fig.savefig(Path(out_dir) / name, dpi=110, bbox_inches="tight")
    return figures


def plot_solution(solution: Solution, out_dir: str | Path | None = None) -> dict[str, object]:
    """All figures of a solution; saved into ``out_dir`` when given."""
    return draw_figures(SOLUTION_FIGURES, solution, out_dir)


def comparison_figure(comparison):
    """Global (optimal control) against local (per-instant QP) forces, as paper Fig. 8b."""
    sol, local = comparison.global_solution, comparison.local
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6))
    axes[0].plot(sol.t, sol.forces.fint, "k-", lw=1.8, label="global (OCP)")
    axes[0].plot(local.t, local.forces.fint, "k--", lw=1.5, label=f"local ({local.objective})")
    axes[0].set(xlabel="t [s]", ylabel="fint [N]", title="Interaction force")
    for name, colour in (("fn_left", LEFT), ("fn_right", RIGHT)):
        axes[1].plot(
            sol.t, getattr(sol.forces, name), "-", color=colour, lw=1.8, label=f"{name} global"
        )
        axes[1].plot(
            local.t, getattr(local.forces, name), "--", color=colour, lw=1.5, label=f"{name} local"
        )
    axes[1].set(xlabel="t [s]", ylabel="normal force [N]", title="Palm normal forces")
    bad = local.status_per_instant != "solved"
    if bad.any():
        axes[0].plot(local.t[bad], local.forces.fint[bad], "rx", label="infeasible instants")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"Motion {sol.task.name}: global versus local force distribution")
    fig.tight_layout()
    return fig


def save_comparison_figure(comparison, path: str | Path) -> Path:
    fig = comparison_figure(comparison)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return Path(path)


def figure_html(fig, dpi: int = 90) -> str:
    """A figure as an inline ``<img>`` (base64 PNG), for notebooks and the documentation."""
    import base64
    import io

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return f'<img alt="figure" src="data:image/png;base64,{base64.b64encode(buffer.getvalue()).decode()}"/>'
