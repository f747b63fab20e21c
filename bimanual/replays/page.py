"""The replay player: animation frames of a movement, play/pause and a time slider, as HTML.

A replay is a plotly figure whose ``frames`` hold the moving traces at instants of the solution
(at most `MAX_FRAMES`, the nodes subsampled evenly, first and last kept), with a play/pause menu
(``updatemenus``) and a slider over time (``sliders``). The page is self-contained: plotly's
JavaScript is inlined (``include_plotlyjs=True``), no script, style sheet, font or image is read
from another host, and the plotly logo link is off.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

MAX_FRAMES = 60
"""Most frames of a replay: the nodes are subsampled to at most this many instants."""

PLOT_CONFIG = {"displaylogo": False, "responsive": True}
"""The plotly ``config`` of a replay page (no link to plotly's site)."""


def frame_nodes(nodes: int, max_frames: int = MAX_FRAMES) -> np.ndarray:
    """Node indices of the frames: ``min(nodes + 1, max_frames)`` evenly spread over ``0..nodes``,
    the first and the last node included, none twice."""
    count = min(nodes + 1, max(2, int(max_frames)))
    return np.unique(np.round(np.linspace(0, nodes, count)).astype(int))


def frame_label(t: float, duration: float) -> str:
    """The slider label of a frame: time [s] and normalised time ``t / T``."""
    return f"t = {t:.3f} s (t/T = {t / duration:.2f})"


def player(
    base: list[Any],
    frames: list[list[Any]],
    moving: list[int],
    times: np.ndarray,
    duration: float,
    layout: dict[str, Any],
    redraw: bool = False,
):
    """A plotly figure (a plain dictionary: no validation of each of its thousands of traces,
    which would take seconds) that plays ``frames``.

    Args:
        base: every trace of the figure (the first frame's state of the moving ones).
        frames: per instant, the new versions of the traces ``moving`` (indices into ``base``).
        times: the instants of the frames [s].
        duration: the movement's duration ``T`` [s]; the player runs in real time.
        layout: the figure's layout (axes, title, legend).
        redraw: whether each frame redraws the whole plot (needed by 3-D scenes).
    """
    names = [f"{k}" for k in range(len(frames))]
    step_ms = 1000.0 * duration / max(len(frames) - 1, 1)
    plot_frames = [
        {
            "data": data,
            "traces": moving,
            "name": name,
            "layout": {"title": {"text": _title(layout, t, duration)}},
        }
        for data, name, t in zip(frames, names, times)
    ]
    import plotly.io

    template = plotly.io.templates[layout.get("template", "plotly")].to_plotly_json()
    layout = {
        **layout,
        "template": template,
        "title": {"text": _title(layout, times[0], duration)},
        "updatemenus": [_buttons(step_ms, redraw)],
        "sliders": [_slider(names, times, duration, redraw)],
    }
    return {"data": base, "layout": layout, "frames": plot_frames}


def _title(layout: dict[str, Any], t: float, duration: float) -> str:
    heading = layout.get("meta", {}).get("heading", "")
    return f"{heading}<br><sub>{frame_label(t, duration)}</sub>"


def _animation(duration_ms: float, redraw: bool, **extra: Any) -> dict[str, Any]:
    return {
        "frame": {"duration": duration_ms, "redraw": redraw},
        "transition": {"duration": 0},
        **extra,
    }


def _buttons(step_ms: float, redraw: bool) -> dict[str, Any]:
    return {
        "type": "buttons",
        "direction": "left",
        "showactive": False,
        "x": 0.0,
        "y": 0.0,
        "xanchor": "left",
        "yanchor": "top",
        "pad": {"t": 40, "r": 10},
        "buttons": [
            {
                "label": "Play",
                "method": "animate",
                "args": [None, _animation(step_ms, redraw, fromcurrent=True)],
            },
            {
                "label": "Pause",
                "method": "animate",
                "args": [[None], _animation(0, False, mode="immediate")],
            },
        ],
    }


def _slider(names: list[str], times: np.ndarray, duration: float, redraw: bool) -> dict[str, Any]:
    steps = [
        {
            "label": f"{t:.2f}",
            "method": "animate",
            "args": [[name], _animation(0, redraw, mode="immediate")],
        }
        for name, t in zip(names, times)
    ]
    return {
        "active": 0,
        "x": 0.17,
        "len": 0.83,
        "y": 0.0,
        "yanchor": "top",
        "pad": {"t": 30},
        "currentvalue": {"prefix": "t = ", "suffix": " s", "visible": True, "xanchor": "right"},
        "steps": steps,
    }


def figure_html(figure, full_html: bool = True, include_plotlyjs: bool = True) -> str:
    """The figure as HTML: a whole page, or (``full_html=False``) a ``<div>`` and its script to
    embed in a page; plotly's JavaScript inlined unless ``include_plotlyjs`` is false (a page
    embedding several replays can inline it once)."""
    import plotly.io

    return plotly.io.to_html(
        packed(figure),
        validate=False,
        full_html=full_html,
        include_plotlyjs=bool(include_plotlyjs),
        include_mathjax=False,
        config=PLOT_CONFIG,
        auto_play=False,
    )


def packed(figure: dict[str, Any]) -> dict[str, Any]:
    """A copy of ``figure`` whose NumPy arrays are plotly.js typed arrays (base64, as
    ``go.Figure`` sends them: a quarter of the size of decimal text); unchanged with a plotly
    older than 6, which has no such conversion.

    The copy is plotly's ``convert_to_base64(copy.deepcopy(figure))`` (the tests compare both
    on every kind of replay), made in one pass: the containers are copied, the other values
    shared, and each NumPy array of numbers encoded here (`_typed_array`); plotly passes each
    array through narwhals first, about a millisecond, and a replay holds a thousand of them.
    """
    try:
        from _plotly_utils.basevalidators import is_homogeneous_array
        from _plotly_utils.utils import to_typed_array_spec
    except ImportError:  # plotly < 6: arrays go as lists of numbers
        import copy

        return copy.deepcopy(figure)

    def container(value: Any) -> Any:
        if isinstance(value, dict):
            return {key: entry(key, item) for key, item in value.items()}
        if isinstance(value, (list, tuple)):  # their arrays stay arrays, as in plotly's
            items = [container(item) for item in value]
            return items if isinstance(value, list) else tuple(items)
        return value

    def entry(key: Any, item: Any) -> Any:
        if key in _NOT_TYPED_KEYS:
            return item
        if isinstance(item, np.ndarray):
            return _typed_array(item)
        if isinstance(item, (dict, list, tuple, str, int, float, type(None))):
            return container(item)
        return to_typed_array_spec(item) if is_homogeneous_array(item) else item

    return container(figure)


_NOT_TYPED_KEYS = frozenset({"geojson", "layer", "layers", "range"})
"""Keys whose values plotly never turns into typed arrays (``_plotly_utils.utils.is_skipped_key``)."""


def _typed_array(array: np.ndarray) -> Any:
    """plotly's ``to_typed_array_spec(array)``: ``{"dtype": "f8", "bdata": base64}`` (and
    ``"shape"`` beyond one dimension) for a non-empty array of a plotly.js number type, encoded
    here; any other array (empty, 64-bit integers, not numbers) by plotly itself."""
    import base64

    from _plotly_utils.utils import plotlyjsShortTypes, to_typed_array_spec

    short = plotlyjsShortTypes.get(str(array.dtype))
    if short is None or array.size == 0 or array.dtype.kind not in "fiu":
        return to_typed_array_spec(array)
    spec = {"dtype": short, "bdata": base64.b64encode(np.ascontiguousarray(array)).decode("ascii")}
    if array.ndim > 1:
        spec["shape"] = str(array.shape)[1:-1]
    return spec


def write_html(path: str | Path, text: str) -> Path:
    """Write a replay page atomically (`bimanual.output.write_text`)."""
    from ..output import write_text

    write_text(path, text)
    return Path(path)
