"""Figures of 3-D solutions (``bimanual solve --robot``, tutorial 8), written as PNG files.

Every function returns the matplotlib figure; `plot_spatial_solution` draws (and saves) a solve's set.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib.pyplot as plt  # the backend is the user's; the command line picks Agg
import numpy as np

from ..plots import draw_deviation, draw_targets, save_tight_png
from ..targets import resolve_targets
from .contact import cone_certificates
from .solution import SpatialSolution
from .system import SIDES

STYLES = {"left": "-", "right": "--"}


def path_figure(solution: SpatialSolution, targets=None):
    """The handle's path in the plane with the targets (of ``targets``, a
    `bimanual.targets.TargetSet` or a target file; default the shipped set) and the straight
    line, and its signed deviation from the chord [mm] against the normalised distance along
    it."""
    fig, (ax, ax_dev) = plt.subplots(1, 2, figsize=(10, 4.2))
    task = solution.task
    ax.plot(*np.array([task.start[:2], task.goal[:2]]).T, ":", color="gray", label="straight line")
    ax.plot(solution.p[:, 0], solution.p[:, 1], color="tab:green", lw=2, label="path of P")
    draw_targets(ax, resolve_targets(targets).targets)
    ax.set(xlabel="x [m] (to the right)", ylabel="y [m] (forward)", title=f"Motion {task.name}")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    draw_deviation(ax_dev, solution.p[:, :2])
    fig.tight_layout()
    return fig


def joints_figure(solution: SpatialSolution, near: float = 0.01):
    """Each joint as the fraction of its range between the URDF's limits (0 and 1, drawn in red);
    a joint that comes within ``near`` of its range of a limit is named where it comes closest."""
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.8), sharey=True)
    for ax, side in zip(axes, SIDES):
        arm = solution.system.arms[side]
        fraction = (solution.q[side] - arm.lower) / (arm.upper - arm.lower)
        for j, name in enumerate(arm.joint_names):
            (line,) = ax.plot(solution.t, fraction[:, j], label=name.removeprefix(f"{side}_"))
            gap = np.minimum(fraction[:, j], 1 - fraction[:, j])
            k = int(np.argmin(gap))
            if gap[k] < near:
                ax.annotate(
                    f"{name.removeprefix(f'{side}_')} at its limit",
                    (solution.t[k], fraction[k, j]),
                    xytext=(0, 10 if fraction[k, j] < 0.5 else -14),
                    textcoords="offset points",
                    ha=("left", "center", "right")[min(2, int(3 * k / len(solution.t)))],
                    fontsize=8,
                    color=line.get_color(),
                )
        for bound in (0, 1):
            ax.axhline(bound, color="tab:red", lw=1.2)
        ax.set_title(f"{side} arm"), ax.set_xlabel("t [s]")
        ax.set_ylim(-0.08, 1.08)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("fraction of the joint's range\n(0, 1: the URDF's limits)")
    axes[1].legend(fontsize=8, loc="center left", bbox_to_anchor=(1, 0.5))
    fig.tight_layout()
    return fig


def wrench_figure(solutions: dict[str, SpatialSolution]):
    """Each palm's wrench against its cone, for one or several labelled solutions: the friction
    used ``|(f_y, f_z)| / (mu fn)`` (1: the Coulomb cone; dotted: ``cos(pi / k)``, the least
    every direction keeps in the default k-gon pyramids), the centres of pressure
    ``m_z / (a fn)`` and ``m_y / (b fn)`` (±1: the palm's edges), and the exact cone's margin of
    the corner-force certificate [N] (`contact.cone_certificates`; below 0 is outside)."""
    fig, axes = plt.subplots(1, 3, figsize=(10, 3.3 + 0.25 * len(solutions)))
    facets = None
    for index, (name, s) in enumerate(solutions.items()):
        system = s.system
        a, b = system.handle.palm_half_width, system.palm_half_height
        if s.options.get("contact", "rays") in ("rays", "polyhedral"):
            facets = s.options.get("friction_facets", 8)
        for side in SIDES:
            w = s.wrench[side]
            fn = w[:, 0]
            several = len(solutions) > 1  # a colour per solution, else one per palm
            label = f"{name} {side}" if several else side
            style = {
                "linestyle": STYLES[side],
                "color": f"C{index if several else SIDES.index(side)}",
            }
            used = np.hypot(w[:, 1], w[:, 2]) / (system.mu * fn)
            axes[0].plot(s.t, used, label=label, **style)
            axes[1].plot(s.t, w[:, 5] / (a * fn), **style)
            axes[1].plot(s.t, w[:, 4] / (b * fn), alpha=0.5, **style)
            margins, _ = cone_certificates(w, system.mu, a, b)
            axes[2].plot(s.t, margins, **style)
    axes[0].axhline(1, color="k", lw=0.8)
    if facets:
        axes[0].axhline(math.cos(math.pi / facets), color="k", lw=0.8, ls=":")
    axes[0].set_ylim(0, 1.05), axes[0].set_title("friction used")
    axes[1].axhline(1, color="k", lw=0.8), axes[1].axhline(-1, color="k", lw=0.8)
    axes[1].set_ylim(-1.05, 1.05), axes[1].set_title("CoP / half-side (mz: dark, my: light)")
    axes[2].axhline(0, color="k", lw=0.8), axes[2].set_title("exact cone margin [N]")
    for ax in axes:
        ax.set_xlabel("t [s]")
        ax.grid(alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    rows = math.ceil(len(labels) / 3)
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8.5, frameon=False)
    fig.tight_layout(rect=(0, 0.07 * rows, 1, 1))  # the legend below the panels, clear of them
    return fig


def handle_pose_figure(solution: SpatialSolution, reference: SpatialSolution | None = None):
    """The free handle's lift [mm] and tilts [deg], and each palm's vertical force against
    half the weight (dotted), with a ``reference`` solution's forces dashed (the level handle's,
    say)."""
    fig, axes = plt.subplots(1, 3, figsize=(10, 3.2))
    axes[0].plot(solution.t, 1000 * solution.p[:, 3])
    axes[0].set_title("lift z [mm]")
    axes[1].plot(solution.t, np.degrees(solution.p[:, 4]), label="pitch")
    axes[1].plot(solution.t, np.degrees(solution.p[:, 5]), label="roll")
    axes[1].set_title("tilt [deg]"), axes[1].legend(fontsize=7)
    drawn = {"free": solution, "level": reference} if reference else {"": solution}
    for label, s in drawn.items():
        for side, colour in zip(SIDES, ("C0", "C1")):
            style = "--" if label == "level" else "-"
            name = f"{label} {side}".strip()
            axes[2].plot(s.t, s.wrench_world[side][:, 2], style, color=colour, label=name)
    axes[2].axhline(solution.system.weight / 2, color="0.3", lw=0.8, ls=":")
    axes[2].set_title("palm vertical force f_z [N]"), axes[2].legend(fontsize=7)
    for ax in axes:
        ax.axhline(0, color="k", lw=0.6), ax.set_xlabel("t [s]")
    fig.tight_layout()
    return fig


def solution_figures(solution: SpatialSolution, targets=None) -> dict[str, object]:
    """``{file name: figure}`` of a 3-D solution (the handle pose figure when it is free);
    ``targets``: the set the path figure draws (`path_figure`)."""
    figures = {
        "path.png": path_figure(solution, targets),
        "joints.png": joints_figure(solution),
        "wrenches.png": wrench_figure({"": solution}),
    }
    if solution.system.motion.name == "se3":
        figures["handle_pose.png"] = handle_pose_figure(solution)
    return figures


def plot_spatial_solution(
    solution: SpatialSolution, out_dir: str | Path | None = None, targets=None
) -> dict:
    """`solution_figures`, each saved into ``out_dir`` when given."""
    figures = solution_figures(solution, targets)
    if out_dir is not None:
        for name, fig in figures.items():
            save_tight_png(fig, Path(out_dir) / name)
    return figures


def plot_comparison(comparison, out_dir: str | Path | None = None) -> dict:
    """``{"compare.png": comparison_figure}``, saved into ``out_dir`` when given."""
    figures = {"compare.png": comparison_figure(comparison)}
    if out_dir is not None:
        save_tight_png(figures["compare.png"], Path(out_dir) / "compare.png")
    return figures


def comparison_figure(comparison):
    """Global (optimal control) against local (per-instant QPs): the interaction force, and
    ``|tau|^2`` per instant over both arms' joints (both axes from zero)."""
    sol, local = comparison.global_solution, comparison.local
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4))
    axes[0].plot(sol.t, sol.fint, label="global (optimal control)")
    axes[0].plot(local.t, local.fint, "--", label="local (per-instant QP)")
    axes[0].set(title="interaction force fint [N]", xlabel="t [s]", ylim=(0, None))
    torque = sum(np.sum(sol.tau[side] ** 2, axis=1) for side in SIDES)
    axes[1].plot(sol.t, torque, label="global")
    axes[1].plot(local.t, local.torque_squared(), "--", label="local")
    axes[1].set(title="|tau|^2, both arms [N^2 m^2]", xlabel="t [s]", ylim=(0, None))
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    return fig
