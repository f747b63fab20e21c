"""Replay of a planar solution: a top view of the arms, the handle and the palm forces.

Each frame shows, in the world's horizontal plane (x to the right, y forward [m], equal aspect,
axes fixed over the whole movement):

- both arms as segments through their joint origins and palm, by Pinocchio's forward kinematics
  of the solution's joint angles (`bimanual.arm.Arm.joint_positions`);
- the handle between the two palm contact centres, and its centre's path so far;
- each palm's force on the handle, ``fn`` along the palm's inward normal and ``ft`` along the
  object's y axis (`bimanual.contact.wrench_map`), as an arrow whose tip is the contact centre
  (the palm pushing on the handle; one scale for all, the largest force `ARROW_LENGTH_M` long), coloured
  by the friction margin ``mu fn - sqrt(ft^2 + fz^2)`` [N] (0 at the edge of the exact cone);
- a recorded trial's handle path and its position at the same normalised time, when given.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

from ..contact import PALM_SIGN
from ..system_functions import SIDES
from .page import frame_nodes, player

ARROW_LENGTH_M = 0.10
"""Length of the largest palm force's arrow [m]; every arrow has the same scale [m/N]."""

MARGIN_COLOURS = "RdYlGn"
"""Colour scale of the friction margin: red where the force is at the cone's edge."""

ARM_COLOURS = {"left": "#1f77b4", "right": "#d62728"}


def arm_points(solution, side: str, node: int) -> np.ndarray:
    """World ``(x, y)`` of the joint origins and the palm of arm ``side`` at ``node`` [m]."""
    return solution.system.arms[side].joint_positions(solution.q[side][node])


def palm_force_in_world(solution, side: str) -> np.ndarray:
    """Force of palm ``side`` on the handle by node, world ``(f_x, f_y)`` [N]:
    ``PALM_SIGN fn e_x(phi) + ft e_y(phi)`` (the force part of `bimanual.contact.wrench_map`)."""
    phi = solution.p[:, 2]
    fn = getattr(solution.forces, f"fn_{side}")
    ft = getattr(solution.forces, f"ft_{side}")
    sign = PALM_SIGN[side]
    return np.column_stack(
        [sign * fn * np.cos(phi) - ft * np.sin(phi), sign * fn * np.sin(phi) + ft * np.cos(phi)]
    )


def friction_margins(solution) -> dict[str, np.ndarray]:
    """``mu fn - sqrt(ft^2 + fz^2)`` of each palm by node [N]."""
    forces = solution.forces
    return {"left": forces.friction_margin_left, "right": forces.friction_margin_right}


def planar_replay(solution, trial: Any = None):
    """The replay figure of a planar `bimanual.Solution` (module docstring); ``trial`` a trial
    CSV file, `bimanual.experiment.Trial` or `TrialResult` whose path is drawn beside it."""

    nodes = frame_nodes(solution.nodes)
    duration = float(solution.task.duration)
    times = solution.t[nodes]
    points = {s: [arm_points(solution, s, k) for k in nodes] for s in SIDES}
    palms = {s: np.array([pts[-1] for pts in points[s]]) for s in SIDES}
    forces = {s: palm_force_in_world(solution, s)[nodes] for s in SIDES}
    margins = {s: np.asarray(m)[nodes] for s, m in friction_margins(solution).items()}
    largest = max(float(np.max(np.linalg.norm(f, axis=1))) for f in forces.values())
    scale = ARROW_LENGTH_M / largest if largest > 0 else 0.0
    low = min(0.0, min(float(np.min(m)) for m in margins.values()))
    high = max(float(np.max(m)) for m in margins.values())
    high = high if high > low else low + 1.0
    path = solution.p[:, :2]
    from .trial import trial_path

    recorded = trial_path(trial) if trial is not None else None
    fractions = times / duration
    colours = {s: margin_colours(margins[s], low, high) for s in SIDES}

    def traces(i: int) -> list[Any]:
        k = nodes[i]
        out = []
        for s in SIDES:
            xy = points[s][i]
            out.append(_line(xy, ARM_COLOURS[s], f"{s} arm", width=6, markers=True))
        out.append(
            _line(np.vstack([palms["left"][i], palms["right"][i]]), "#444", "handle", width=10)
        )
        out.append(_line(path[: k + 1], "#2ca02c", "handle path so far", width=2))
        for s in SIDES:
            colour = colours[s][i]
            shaft, head = _arrow(palms[s][i] - scale * forces[s][i], scale * forces[s][i])
            label = f"{s} palm force (1 cm = {0.01 / scale:.2f} N)" if scale else f"{s} palm force"
            out.append(_line(shaft, colour, label, width=4, group=f"force-{s}"))
            out.append(_head(head, colour, group=f"force-{s}"))
        if recorded is not None:
            here = recorded.at(fractions[i : i + 1])
            label = f"trial {recorded.label} at the same t/T"
            out.append(_marker(here, "#9467bd", label, symbol="circle-open", size=16))
        return out

    first = traces(0)
    moving = list(range(len(first)))
    static = [margin_bar(low, high, "friction margin<br>mu fn - |(ft, fz)| [N]")]
    static.append(_marker(path[[0, -1]], "#000", "start and goal", symbol="x"))
    if recorded is not None:
        static.append(_line(recorded.path, "#9467bd", f"trial {recorded.label}", dash="dash"))
    extent = np.vstack(
        [np.vstack(points[s]) for s in SIDES]
        + [palms[s] - scale * forces[s] for s in SIDES]
        + ([recorded.path] if recorded is not None else [])
    )
    layout = _layout(solution, extent)
    frames = [traces(i) for i in range(len(nodes))]
    return player(first + static, frames, moving, times, duration, layout)


def _line(xy, colour, name, width=2, markers=False, dash=None, group=None):
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    return dict(
        type="scatter",
        x=xy[:, 0],
        y=xy[:, 1],
        mode="lines+markers" if markers else "lines",
        line={"color": colour, "width": width, "dash": dash},
        marker={"size": 8, "color": colour},
        name=name,
        legendgroup=group or name,
        hoverinfo="name",
    )


def _head(polygon, colour, group):
    return dict(
        type="scatter",
        x=polygon[:, 0],
        y=polygon[:, 1],
        mode="lines",
        fill="toself",
        fillcolor=colour,
        line={"color": colour, "width": 1},
        legendgroup=group,
        showlegend=False,
        hoverinfo="skip",
    )


def _marker(xy, colour, name, symbol="circle", size=11):
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    return dict(
        type="scatter",
        x=xy[:, 0],
        y=xy[:, 1],
        mode="markers",
        marker={"size": size, "color": colour, "symbol": symbol, "line": {"width": 3}},
        name=name,
    )


def _arrow(start: np.ndarray, vector: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Shaft (2 points) and closed head triangle of an arrow from ``start`` along ``vector``."""
    length = float(np.linalg.norm(vector))
    tip = start + vector
    if length < 1e-9:
        return np.vstack([start, start]), np.vstack([start] * 4)
    along = vector / length
    across = np.array([-along[1], along[0]])
    size = min(0.02, 0.4 * length)
    base = tip - size * along
    head = np.vstack([tip, base + 0.5 * size * across, base - 0.5 * size * across, tip])
    return np.vstack([start, base]), head


def margin_colours(values: np.ndarray, low: float, high: float) -> list[str]:
    """The `MARGIN_COLOURS` colour of each value on the scale from ``low`` to ``high``."""
    from plotly.colors import sample_colorscale

    fractions = [float(np.clip((value - low) / (high - low), 0, 1)) for value in values]
    return sample_colorscale(_margin_scale(), fractions)


@functools.lru_cache(maxsize=1)
def _margin_scale() -> list[list[Any]]:
    """`MARGIN_COLOURS` as plotly's ``[[fraction, colour], ...]``, looked up once: plotly finds
    a named scale by listing every module of scales, some ten milliseconds a call."""
    from plotly.colors import get_colorscale

    return get_colorscale(MARGIN_COLOURS)


def margin_bar(low: float, high: float, title: str, x: float = 1.02, three_d: bool = False):
    """An invisible trace that carries the colour bar of the friction margin [N] from ``low``
    to ``high`` (a ``scatter``, or a ``scatter3d`` for a 3-D scene), titled ``title``."""
    from plotly.colors import get_colorscale

    axes = {"x": [None], "y": [None], **({"z": [None]} if three_d else {})}
    return dict(
        type="scatter3d" if three_d else "scatter",
        **axes,
        mode="markers",
        marker={
            "color": [low, high],
            "cmin": low,
            "cmax": high,
            "colorscale": get_colorscale(MARGIN_COLOURS),
            "showscale": True,
            "colorbar": {"title": {"text": title, "side": "right"}, "x": x},
        },
        showlegend=False,
        hoverinfo="skip",
    )


def _layout(solution, extent: np.ndarray) -> dict[str, Any]:
    low, high = extent.min(axis=0), extent.max(axis=0)
    centre, half = (low + high) / 2, (high - low).max() / 2 + 0.05
    return {
        "meta": {"heading": f"{solution.task.name}: predicted movement, top view"},
        "xaxis": {
            "title": {"text": "x (right) [m]"},
            "range": [centre[0] - half, centre[0] + half],
            "autorange": False,
            "zeroline": False,
        },
        "yaxis": {
            "title": {"text": "y (forward) [m]"},
            "range": [centre[1] - half, centre[1] + half],
            "autorange": False,
            "scaleanchor": "x",
            "scaleratio": 1,
            "zeroline": False,
        },
        "legend": {"x": 1.18, "y": 1.0},
        "margin": {"l": 60, "r": 20, "t": 70, "b": 110},
        "template": "plotly_white",
        "height": 720,
    }
