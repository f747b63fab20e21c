"""Movement replays: a self-contained HTML page that plays a predicted movement.

`replay_html` returns the page's text (or a ``<div>`` to embed in a docs page), `write_replay`
writes it; ``solution.animate(path, trial=None)`` does the same from a solution. A planar
solution is drawn from above (`bimanual.replays.planar`), a 3-D one with its links' meshes
(`bimanual.replays.spatial`); the player itself is `bimanual.replays.page`.

Example (``bimanual animate RESULT_DIR --out FILE.html`` does the same from a result folder):

```python
import bimanual as bm

solution = bm.solve(bm.BimanualSystem.default(), bm.Task.between_targets(1, 3))
solution.animate("motion.html")  # a page that plays in any browser, offline
solution.animate("with-trial.html", trial="trials/trial_001.csv")  # a recorded path beside
```

In a docs page, a ``markdown-exec`` block prints the replay into the page:

````markdown
```python exec="on" html="1"
import bimanual as bm

solution = bm.solve(bm.BimanualSystem.default(), bm.Task.between_targets(1, 3), nodes=30)
print(bm.replay_html(solution, full_html=False))
```
````

Each page inlines plotly's JavaScript (about 4.8 MB); a page with several replays can pass
``include_plotlyjs=False`` to all but the first.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .page import MAX_FRAMES, figure_html, frame_nodes, write_html

__all__ = ["MAX_FRAMES", "frame_nodes", "replay_figure", "replay_html", "write_replay"]


def replay_figure(solution: Any, trial: Any = None):
    """The plotly figure (with its frames) of a planar or 3-D solution; ``trial`` (a trial CSV,
    `bimanual.experiment.Trial` or `TrialResult`) is drawn beside a planar one."""
    if getattr(solution.system, "model", "planar") == "spatial":
        from .spatial import spatial_replay

        return spatial_replay(solution, trial)
    from .planar import planar_replay

    return planar_replay(solution, trial)


def replay_html(
    solution: Any, trial: Any = None, full_html: bool = True, include_plotlyjs: bool = True
) -> str:
    """The replay of ``solution`` as HTML text: a whole page, or with ``full_html=False`` a
    ``<div>`` and its script for a docs page (``markdown-exec``: ``print(replay_html(...,
    full_html=False))`` in a ``python exec="on" html="1"`` block).

    Examples:
        >>> import bimanual as bm
        >>> html = bm.replay_html(bm.load_solution("results/1-3"), full_html=False)
        >>> html.startswith("<div"), len(html) > 4_000_000  # plotly.js inlined: no network needed
        (True, True)
    """
    return figure_html(replay_figure(solution, trial), full_html, include_plotlyjs)


def write_replay(solution: Any, path: str | Path, trial: Any = None) -> Path:
    """Write the replay page of ``solution`` to ``path`` (atomically) and return the path.

    Examples:
        >>> import bimanual as bm
        >>> bm.write_replay(bm.load_solution("results/1-3"), "motion.html").name
        'motion.html'
    """
    return write_html(path, replay_html(solution, trial))
