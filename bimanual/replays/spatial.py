"""Replay of a 3-D solution: the links' hulls, the handle and the palm forces in a 3-D scene.

Each frame places every link hull (`bimanual.replays.meshes`) by Pinocchio's forward kinematics
of the arm's model at the solution's joint angles (``pin.forwardKinematics``, ``data.oMi``),
draws the handle as a box between the two palm contact frames (length ``w`` between the
contact centres, ``2 a`` along the palms' y axis, ``2 b`` along their z axis) and each palm's
force on the handle, the force part ``[f_x, f_y, f_z]`` of its wrench in palm axes turned into
the world by the palm frame's rotation, as an arrow whose tip is the contact centre. Arrows are
coloured by the force's Coulomb margin ``mu fn - sqrt(f_y^2 + f_z^2)`` [N] (the palm moments,
which the exact wrench cone of the rectangle also limits, are in the hover text, not the
colour). The handle centre's path so far is drawn too, and a recorded trial's path in the
handle plane when given.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from .meshes import LinkHull, system_hulls
from .page import frame_nodes, player
from .planar import ARM_COLOURS, margin_bar, margin_colours

ARROW_LENGTH_M = 0.15
"""Length of the largest palm force's arrow [m]; one scale for all."""

WORLD_COLOUR = "#b0b0b0"
SIDES = ("left", "right")


def joint_placements(arm, q: np.ndarray) -> dict[str, pin.SE3]:
    """World placement of every joint of ``arm``'s model at ``q``, by name, and the palm frame's
    under ``"palm"`` (``pin.framesForwardKinematics``)."""
    data = arm.model.createData()
    pin.framesForwardKinematics(arm.model, data, np.asarray(q, dtype=float))
    out = {arm.model.names[j]: pin.SE3(data.oMi[j]) for j in range(arm.model.njoints)}
    out["palm"] = pin.SE3(data.oMf[arm.palm_id])
    return out


def placed_vertices(hulls: list[LinkHull], placements: dict[str, pin.SE3]) -> np.ndarray:
    """The hulls' vertices in the world [m], stacked in the order of ``hulls``."""
    parts = []
    for link in hulls:
        m = placements[link.joint]
        parts.append(link.vertices @ m.rotation.T + m.translation)
    return np.vstack(parts)


def stacked_triangles(hulls: list[LinkHull]) -> np.ndarray:
    """The hulls' triangles as indices into `placed_vertices`."""
    offsets = np.cumsum([0] + [len(link.vertices) for link in hulls[:-1]])
    return np.vstack([link.triangles + o for link, o in zip(hulls, offsets)])


def handle_box(left: pin.SE3, right: pin.SE3, half_width: float, half_height: float) -> np.ndarray:
    """The 8 corners of the handle box between the two palm contact frames [m]: its x axis from
    the left contact centre to the right one, y and z the left palm's."""
    centre = 0.5 * (left.translation + right.translation)
    x = right.translation - left.translation
    length = float(np.linalg.norm(x))
    x = x / length if length > 0 else left.rotation[:, 0]
    z = left.rotation[:, 2] - np.dot(left.rotation[:, 2], x) * x
    z /= np.linalg.norm(z)
    y = np.cross(z, x)
    signs = [(sx, sy, sz) for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
    return np.array(
        [
            centre + sx * length / 2 * x + sy * half_width * y + sz * half_height * z
            for sx, sy, sz in signs
        ]
    )


BOX_TRIANGLES = np.array(
    [
        [0, 1, 3],
        [0, 3, 2],
        [4, 6, 7],
        [4, 7, 5],
        [0, 4, 5],
        [0, 5, 1],
        [2, 3, 7],
        [2, 7, 6],
        [0, 2, 6],
        [0, 6, 4],
        [1, 5, 7],
        [1, 7, 3],
    ]
)


def palm_forces_in_world(solution, side: str, rotations: list[np.ndarray], nodes) -> np.ndarray:
    """Force of palm ``side`` on the handle in world axes at ``nodes`` [N]: ``R_palm f``."""
    forces = solution.wrench[side][nodes, :3]
    return np.array([r @ f for r, f in zip(rotations, forces)])


def spatial_replay(solution, trial: Any = None):
    """The replay figure of a `bimanual.spatial.SpatialSolution` (module docstring)."""

    system = solution.system
    nodes = frame_nodes(solution.nodes)
    duration = float(solution.task.duration)
    times = solution.t[nodes]
    hulls = system_hulls(system)
    placements = {
        s: [joint_placements(system.arms[s], solution.q[s][k]) for k in nodes] for s in SIDES
    }
    rotations = {s: [m["palm"].rotation for m in placements[s]] for s in SIDES}
    forces = {s: palm_forces_in_world(solution, s, rotations[s], nodes) for s in SIDES}
    margins = {s: _margin(solution, s)[nodes] for s in SIDES}
    largest = max(float(np.max(np.linalg.norm(f, axis=1))) for f in forces.values())
    scale = ARROW_LENGTH_M / largest if largest > 0 else 0.0
    low = min(0.0, min(float(np.min(m)) for m in margins.values()))
    high = max(float(np.max(m)) for m in margins.values())
    high = high if high > low else low + 1.0
    centre_path = np.array(
        [
            0.5
            * (
                placements["left"][i]["palm"].translation
                + placements["right"][i]["palm"].translation
            )
            for i in range(len(nodes))
        ]
    )
    from .trial import trial_path

    recorded = trial_path(trial) if trial is not None else None
    half_width = system.handle.palm_half_width
    half_height = system.palm_half_height

    colours = {s: margin_colours(margins[s], low, high) for s in SIDES}

    def traces(i: int) -> list[Any]:
        out = []
        for s in SIDES:
            if hulls[s]:
                v = placed_vertices(hulls[s], placements[s][i])
                out.append(_mesh(v, stacked_triangles(hulls[s]), ARM_COLOURS[s], f"{s} arm"))
            else:
                out.append(_sticks(placements[s][i], system.arms[s], ARM_COLOURS[s], f"{s} arm"))
        box = handle_box(
            placements["left"][i]["palm"], placements["right"][i]["palm"], half_width, half_height
        )
        out.append(_mesh(box, BOX_TRIANGLES, "#444", "handle", opacity=1.0))
        out.append(_path(centre_path[: i + 1], "#2ca02c", "handle path so far"))
        for s in SIDES:
            tip = placements[s][i]["palm"].translation
            vector = scale * forces[s][i]
            colour = colours[s][i]
            hover = _hover(solution, s, nodes[i])
            label = f"{s} palm force (1 cm = {0.01 / scale:.2f} N)" if scale else f"{s} palm force"
            out.append(_path(np.vstack([tip - vector, tip]), colour, label, width=8, hover=hover))
            out.append(_cone(tip, vector, colour))
        if recorded is not None:
            here = recorded.at(times[i : i + 1] / duration)
            z = centre_path[i, 2]
            out.append(
                _points(
                    np.column_stack([here, [z]]),
                    "#9467bd",
                    f"trial {recorded.label} at the same t/T",
                )
            )
        return out

    first = traces(0)
    moving = list(range(len(first)))
    static = [margin_bar(low, high, MARGIN_TITLE, x=1.0, three_d=True)]
    for link in hulls["world"]:
        static.append(
            _mesh(
                link.vertices,
                link.triangles,
                WORLD_COLOUR,
                "fixed links",
                legend=link is hulls["world"][0],
            )
        )
    if recorded is not None:
        static.append(
            _path(
                np.column_stack([recorded.path, np.full(len(recorded.path), centre_path[0, 2])]),
                "#9467bd",
                f"trial {recorded.label}",
                dash="dash",
            )
        )
    moving_points = [
        placed_vertices(hulls[s], placements[s][i])
        for s in SIDES
        if hulls[s]
        for i in range(len(nodes))
    ]
    moving_points += [
        np.vstack([m[n].translation for n in m]) for s in SIDES for m in placements[s]
    ]
    extent = np.vstack(moving_points + [centre_path])
    fixed = [link.vertices for link in hulls["world"]]
    if fixed:  # the fixed links down to 0.3 m below the moving ones (not a whole body)
        fixed = np.vstack(fixed)
        fixed = fixed[fixed[:, 2] > extent[:, 2].min() - 0.3]
        extent = np.vstack([extent, fixed])
    frames = [traces(i) for i in range(len(nodes))]
    layout = _layout(solution, extent)
    return player(first + static, frames, moving, times, duration, layout, redraw=True)


def _margin(solution, side: str) -> np.ndarray:
    w = solution.wrench[side]
    return solution.system.mu * w[:, 0] - np.hypot(w[:, 1], w[:, 2])


def _hover(solution, side: str, k: int) -> str:
    w = solution.wrench[side][k]
    return (
        f"{side} palm: fn {w[0]:.2f} N, f_y {w[1]:.2f} N, f_z {w[2]:.2f} N, "
        f"torsion {w[3]:.3f} N m, tilt {w[4]:.3f} N m, m_z {w[5]:.3f} N m"
    )


def _mesh(vertices, triangles, colour, name, opacity=1.0, legend=True):
    v = np.asarray(vertices, dtype=np.float32)
    t = np.asarray(triangles, dtype=np.int32)
    return dict(
        type="mesh3d",
        x=v[:, 0],
        y=v[:, 1],
        z=v[:, 2],
        i=t[:, 0],
        j=t[:, 1],
        k=t[:, 2],
        color=colour,
        opacity=opacity,
        name=name,
        showlegend=legend,
        legendgroup=name,
        flatshading=True,
        hoverinfo="name",
    )


def _path(xyz, colour, name, width=4, dash=None, hover=None):
    xyz = np.asarray(xyz, dtype=float).reshape(-1, 3)
    return dict(
        type="scatter3d",
        x=xyz[:, 0],
        y=xyz[:, 1],
        z=xyz[:, 2],
        mode="lines",
        name=name,
        legendgroup=name,
        line={"color": colour, "width": width, "dash": dash},
        hovertext=hover,
        hoverinfo="text" if hover else "name",
    )


def _points(xyz, colour, name):
    xyz = np.asarray(xyz, dtype=float).reshape(-1, 3)
    return dict(
        type="scatter3d",
        x=xyz[:, 0],
        y=xyz[:, 1],
        z=xyz[:, 2],
        mode="markers",
        name=name,
        marker={"size": 5, "color": colour},
    )


def _sticks(placements, arm, colour, name):
    names = [arm.model.names[j] for j in range(1, arm.model.njoints)] + ["palm"]
    xyz = np.array([placements[n].translation for n in names])
    trace = _path(xyz, colour, name, width=10)
    trace["mode"] = "lines+markers"
    return trace


def _cone(tip, vector, colour):
    size = float(np.linalg.norm(vector))
    return dict(
        type="cone",
        x=[tip[0]],
        y=[tip[1]],
        z=[tip[2]],
        u=[vector[0]],
        v=[vector[1]],
        w=[vector[2]],
        anchor="tip",
        sizemode="absolute",
        sizeref=max(0.3 * size, 1e-6) if size > 0 else 1e-6,
        colorscale=[[0, colour], [1, colour]],
        showscale=False,
        hoverinfo="skip",
        showlegend=False,
    )


MARGIN_TITLE = "force's friction margin<br>mu fn - |(f_y, f_z)| [N]"


def _layout(solution, extent: np.ndarray) -> dict[str, Any]:
    low, high = extent.min(axis=0) - 0.05, extent.max(axis=0) + 0.05
    span = high - low
    ratio = span / span.max()

    def axis(k: int, label: str) -> dict[str, Any]:
        return {"title": {"text": label}, "range": [low[k], high[k]], "autorange": False}

    robots = (solution.system.source or {}).get("robots")
    who = (
        " / ".join(dict.fromkeys(robots[s]["robot"] for s in SIDES))
        if robots
        else "planar arms in 3-D"
    )
    return {
        "meta": {"heading": f"{solution.task.name}: predicted movement ({who})"},
        "scene": {
            "xaxis": axis(0, "x (right) [m]"),
            "yaxis": axis(1, "y (forward) [m]"),
            "zaxis": axis(2, "z (up) [m]"),
            "aspectmode": "manual",
            "aspectratio": {"x": ratio[0], "y": ratio[1], "z": ratio[2]},
            "camera": {"eye": {"x": 0.3, "y": -0.9, "z": 1.8}},  # above, behind: left on the left
        },
        "legend": {"x": 0.0, "y": 1.0},
        "margin": {"l": 0, "r": 0, "t": 70, "b": 110},
        "height": 720,
        "uirevision": "replay",
    }
