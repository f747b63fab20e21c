"""Paper-style figures of solutions (Fig. 8, 12, 13, 14 of the paper), written as PNG files.

Every function returns the matplotlib figure; `plot_solution` draws (and saves) them all.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib.pyplot as plt  # the backend is the user's; the command line picks Agg
import numpy as np

from .errors import InputError
from .figure_data import SolutionFigureData, figure_data
from .path_metrics import minimum_jerk

if TYPE_CHECKING:
    from .solution import Solution
    from .targets import TargetSet

LEFT, RIGHT = "tab:blue", "tab:red"
_FIT = object()  # draw_deviation's radius: fitted to the path there


def _minimum_jerk_velocity(s: np.ndarray) -> np.ndarray:
    return minimum_jerk(s)[1]


def draw_arms(
    ax, solution: Solution | SolutionFigureData, index: int, style: str = "-", alpha: float = 1.0
) -> None:
    """Both arms and the handle at node ``index``: 0 (the first node) or -1 (the last), the
    nodes whose arms `SolutionFigureData` holds."""
    if index not in (0, -1):
        raise InputError(f"draw_arms: index must be 0 (the start) or -1 (the goal), got {index}")
    data = figure_data(solution)
    for side, colour in (("left", LEFT), ("right", RIGHT)):
        points = data.joint_points[side][{0: 0, -1: 1}[index]]
        ax.plot(
            points[:, 0], points[:, 1], style, color=colour, alpha=alpha, lw=2, marker="o", ms=3
        )
    p, w = data.p[index], data.handle_width
    ends = p[:2] + np.outer([-w / 2, w / 2], [np.cos(p[2]), np.sin(p[2])])
    ax.plot(ends[:, 0], ends[:, 1], "k-", lw=4, alpha=alpha, solid_capstyle="butt")


def path_figure(solution: Solution | SolutionFigureData, label: str = "model"):
    """The handle path in the plane with the arms, and its deviation from the straight line.

    Left: targets, both arms at start (faint) and goal, the handle, the path and its chord.
    Right: the signed deviation from the chord [mm] (left of the direction of travel positive)
    against the normalised distance along it, so that a curvature of millimetres is visible.
    """
    solution = figure_data(solution)
    fig, (ax, ax_dev) = plt.subplots(
        1, 2, figsize=(10, 4.6), gridspec_kw={"width_ratios": [1.15, 1]}
    )
    draw_arms(ax, solution, 0, alpha=0.3)
    draw_arms(ax, solution, -1, alpha=0.6)
    ax.plot(
        *np.array([solution.start[:2], solution.goal[:2]]).T,
        ":",
        color="gray",
        lw=1,
        label="straight line",
        zorder=4,
    )
    ax.plot(
        solution.p[:, 0],
        solution.p[:, 1],
        "-",
        color="tab:green",
        lw=2,
        zorder=5,
        label=f"path of P ({label})",
    )
    draw_targets(ax, solution.targets, zorder=6)
    ax.set(
        xlabel="x [m] (to the right)",
        ylabel="y [m] (forward)",
        title=f"Motion {solution.name}",
    )
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    draw_deviation(ax_dev, solution.p[:, :2], label=label, radius=solution.radius)
    fig.tight_layout()
    return fig


def draw_targets(ax, targets: dict[str, Any], **style: Any) -> None:
    """Each target of ``targets`` (pose ``[x, y, phi]`` by id) as a square named by its id."""
    for name, pose in targets.items():
        ax.plot(pose[0], pose[1], "s", color="tab:orange", ms=6, **style)
        ax.annotate(name, pose[:2], textcoords="offset points", xytext=(6, 4))


def draw_deviation(
    ax, path: np.ndarray, label: str = "model", radius: Any = _FIT, **style: Any
) -> None:
    """Signed deviation of ``path`` from its chord [mm] against normalised distance along it;
    the title gives the path's signed radius of curvature [m] (``radius``, when known already;
    else its least-squares fit, `bimanual.path_metrics.fit_circle`)."""
    from .path_metrics import deviation_from_chord, signed_radius_of_curvature

    if np.linalg.norm(path[-1] - path[0]) == 0:
        ax.text(0.5, 0.5, "start = goal: no straight line", ha="center", transform=ax.transAxes)
        return
    along, left = deviation_from_chord(path)
    radius = signed_radius_of_curvature(path) if radius is _FIT else radius
    drawn_before = bool(ax.get_lines())  # another path on these axes: keep its range too
    ax.plot(along, 1000 * left, label=label, **{"color": "tab:green", "lw": 2, **style})
    ax.axhline(0.0, color="gray", ls=":", lw=1)
    extent = max(1.0, 1.3 * 1000 * float(np.max(np.abs(left))))
    if drawn_before:
        extent = max(extent, abs(ax.get_ylim()[1]))
    ax.set_ylim(-extent, extent)
    radius_text = "straight" if radius is None else f"signed radius {radius:+.2f} m"
    ax.set(
        xlabel="normalised distance along the straight line",
        ylabel="deviation [mm], + left of travel",
        title=f"Deviation from the straight line ({radius_text})",
    )
    ax.grid(alpha=0.3)


def velocity_figure(solution: Solution | SolutionFigureData):
    """Normalised velocity profiles (paper eq. 5) against normalised time, with minimum jerk.

    The model's movement lasts exactly the task's duration, so both are normalised over
    ``[0, T]``: ``tau = t / T``, ``dx_hat/dtau = xdot T / (x(T) - x(0))``.
    """
    solution = figure_data(solution)
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    s = solution.t / solution.duration
    for name, profile in solution.normalized_velocities().items():
        ax.plot(s, profile, lw=1.8, label=f"d{name}/dtau")
    ax.plot(s, _minimum_jerk_velocity(s), "k--", lw=1, label="minimum jerk (peak 1.875)")
    ax.set(xlabel="normalised time", ylabel="normalised velocity", title="Velocity profiles")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def interaction_force_figure(solution: Solution | SolutionFigureData):
    """Interaction force ``fint = fn_left + fn_right`` over time (paper Fig. 8a, 13b).

    The axis starts at zero so that tenths of a newton look as small as they are; the dotted
    line is the least interaction force that friction allows with the model's own shear and
    weight share, ``sqrt(ft_l^2 + fz_l^2)/mu + sqrt(ft_r^2 + fz_r^2)/mu``.
    """
    solution = figure_data(solution)
    f = solution.forces
    fig, ax = plt.subplots(figsize=(5.5, 3.5))
    ax.plot(solution.t, f.fint, "k-", lw=1.8, label="fint")
    ax.plot(
        solution.t,
        f.slip_limit_left + f.slip_limit_right,
        ":",
        color="gray",
        lw=1.2,
        label="slip limit of both palms",
    )
    ax.set_ylim(0.0, 1.15 * float(np.max(f.fint)))
    ax.set(
        xlabel="t [s]",
        ylabel="fint [N]",
        title=f"Interaction force ({np.min(f.fint):.2f} to {np.max(f.fint):.2f} N)",
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower center")
    return fig


def palm_forces_figure(solution: Solution | SolutionFigureData):
    """Left and right palm normal forces over time (paper Fig. 8b, 12b), with each palm's
    slip limit ``sqrt(ft^2 + fz^2) / mu``: the normal force below which that palm slips."""
    solution = figure_data(solution)
    f = solution.forces
    fig, ax = plt.subplots(figsize=(5.5, 3.5))
    ax.plot(solution.t, f.fn_left, color=LEFT, lw=1.8, label="fn left")
    ax.plot(solution.t, f.fn_right, color=RIGHT, lw=1.8, label="fn right")
    if solution.mu > 0:
        ax.plot(solution.t, f.slip_limit_left, ":", color=LEFT, lw=1.2, label="slip limit left")
        ax.plot(solution.t, f.slip_limit_right, ":", color=RIGHT, lw=1.2, label="slip limit right")
    ax.set_ylim(0.0, 1.15 * float(max(np.max(f.fn_left), np.max(f.fn_right))))
    ax.set(
        xlabel="t [s]",
        ylabel="normal force [N]",
        title=f"Palm normal forces (least friction margin {f.min_friction_margin:.3f} N)",
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower center", ncol=2)
    return fig


def torque_figure(solution: Solution | SolutionFigureData):
    """Joint torques of both arms."""
    solution = figure_data(solution)
    fig, axes = plt.subplots(1, 2, figsize=(8, 3.5), sharey=True)
    joints = ("shoulder", "elbow", "wrist")
    for ax, side in zip(axes, ("left", "right")):
        for j in range(3):
            ax.plot(solution.t, solution.tau[side][:, j], lw=1.5, label=joints[j])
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


FIGURE_DPI = 110  # dots per inch of the PNG files


def save_tight_png(fig, path: str | Path, dpi: int = FIGURE_DPI) -> Path:
    """``fig.savefig(path, dpi=dpi, bbox_inches="tight")``, drawing the figure once, not twice.

    With ``bbox_inches="tight"`` matplotlib first draws the whole figure with drawing turned
    off, only to measure it, then draws it again into the file. The same box (the figure's
    tight bounding box, padded by ``savefig.pad_inches``) measured with the renderer of that dpi
    without the dry run is given to ``savefig`` instead: the file is the same, byte for byte
    (the tests compare both ways on every figure of a solution). Other canvases than plain Agg
    (interactive backends) and other formats take matplotlib's own way.

    A figure laid out by ``fig.tight_layout()`` keeps a placeholder layout engine, which does
    nothing but makes ``savefig`` draw the figure once more, dry, before the file: that engine
    is set aside while the file is written (`_without_idle_layout_engine`).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    path = Path(path)
    if type(fig.canvas) is not FigureCanvasAgg or path.suffix.lower() != ".png":
        fig.savefig(path, dpi=dpi, bbox_inches="tight")
        return path
    screen_dpi = fig.dpi
    fig.dpi = dpi
    try:
        box = fig.get_tightbbox(fig.canvas.get_renderer())
    finally:
        fig.dpi = screen_dpi
    with _without_idle_layout_engine(fig):
        fig.savefig(path, dpi=dpi, bbox_inches=box.padded(plt.rcParams["savefig.pad_inches"]))
    return path


@contextlib.contextmanager
def _without_idle_layout_engine(fig) -> Iterator[None]:
    """``fig`` without its layout engine while inside, if that engine lays nothing out (the
    placeholder that ``fig.tight_layout()`` leaves); the engine is put back on exit."""
    from matplotlib.layout_engine import PlaceHolderLayoutEngine

    engine = fig.get_layout_engine()
    automatic = plt.rcParams["figure.autolayout"] or plt.rcParams["figure.constrained_layout.use"]
    if not isinstance(engine, PlaceHolderLayoutEngine) or automatic:  # None would pick one
        yield
        return
    fig.set_layout_engine(None)
    try:
        yield
    finally:
        fig.set_layout_engine(engine)


def draw_figures(makers: dict, subject, out_dir: str | Path | None = None) -> dict[str, object]:
    """``{file name: maker(subject)}``; each figure saved as ``out_dir/<file name>`` when given."""
    figures = {name: make(subject) for name, make in makers.items()}
    if out_dir is not None:
        Path(out_dir).mkdir(parents=True, exist_ok=True)
        for name, fig in figures.items():
            save_tight_png(fig, Path(out_dir) / name)
    return figures


def plot_solution(
    solution: Solution | SolutionFigureData,
    out_dir: str | Path | None = None,
    targets: TargetSet | str | Path | None = None,
) -> dict[str, object]:
    """All figures of a solution; saved into ``out_dir`` when given. ``targets``: the set the
    path figure draws (default the shipped one: `figure_data`)."""
    return draw_figures(SOLUTION_FIGURES, figure_data(solution, targets), out_dir)


def comparison_figure(comparison):
    """Global (optimal control) against local (per-instant QP) forces, as paper Fig. 8b.

    Both axes start at zero; dotted lines are the local solution's slip limits (the normal force
    ``sqrt(ft^2 + fz^2) / mu`` below which a palm slips, and their sum for ``fint``), so that a
    local solution riding on friction's edge shows as such.
    """
    sol, local = comparison.global_solution, comparison.local
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6))
    axes[0].plot(sol.t, sol.forces.fint, "k-", lw=1.8, label="global (OCP)")
    axes[0].plot(local.t, local.forces.fint, "k--", lw=1.5, label=f"local ({local.objective})")
    axes[0].plot(
        local.t,
        local.forces.slip_limit_left + local.forces.slip_limit_right,
        ":",
        color="gray",
        lw=1.2,
        label="slip limit (local)",
    )
    axes[0].set(xlabel="t [s]", ylabel="fint [N]", title="Interaction force")
    for name, colour in (("left", LEFT), ("right", RIGHT)):
        axes[1].plot(
            sol.t,
            getattr(sol.forces, f"fn_{name}"),
            "-",
            color=colour,
            lw=1.8,
            label=f"fn {name} global",
        )
        axes[1].plot(
            local.t,
            getattr(local.forces, f"fn_{name}"),
            "--",
            color=colour,
            lw=1.5,
            label=f"fn {name} local",
        )
        axes[1].plot(
            local.t,
            getattr(local.forces, f"slip_limit_{name}"),
            ":",
            color=colour,
            lw=1,
            label=f"slip limit {name}",
        )
    axes[1].set(xlabel="t [s]", ylabel="normal force [N]", title="Palm normal forces")
    bad = local.status_per_instant != "solved"
    if bad.any():
        axes[0].plot(local.t[bad], local.forces.fint[bad], "rx", label="infeasible instants")
    for ax in axes:
        top = max(
            line.get_ydata().max() for line in ax.get_lines() if np.isfinite(line.get_ydata()).all()
        )
        ax.set_ylim(0.0, 1.3 * top)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8.5, loc="lower center", ncol=2)
    fig.suptitle(f"Motion {sol.task.name}: global versus local force distribution")
    fig.tight_layout()
    return fig


def plot_comparison(
    comparison, out_dir: str | Path | None = None, targets: TargetSet | str | Path | None = None
) -> dict[str, object]:
    """``compare.png`` (`comparison_figure`) and the global solution's figures
    (``global/*.png``, `plot_solution`, whose path figure draws ``targets``: default the shipped
    set); saved into ``out_dir`` when given."""
    figures = {"compare.png": comparison_figure(comparison)}
    if out_dir is not None:
        save_tight_png(figures["compare.png"], Path(out_dir) / "compare.png")
    solution_figures = plot_solution(
        comparison.global_solution,
        None if out_dir is None else Path(out_dir) / "global",
        targets=targets,
    )
    figures.update({f"global/{name}": fig for name, fig in solution_figures.items()})
    return figures


def figure_html(fig, dpi: int = 90) -> str:
    """A figure as an inline ``<img>`` (base64 PNG), for notebooks and the documentation."""
    import base64
    import io

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return f'<img alt="figure" src="data:image/png;base64,{base64.b64encode(buffer.getvalue()).decode()}"/>'
