"""Fit a model's parameters to the paper's findings: a small grid on Dask, then a local search.

For each model of a fit spec (``models/scorecard_fit.toml``: a base variant and a grid of
values per parameter) every grid point is a variant of one scorecard run (`scorecard`, all on
one Dask cluster). A point is better when more findings hold and, among those that hold as
many, when its radii match Table 1 better (`radius_error`):

    score = -(findings that hold) + radius_error / RADIUS_ERROR_SCALE

with ``radius_error`` the mean over the four motions of Table 1 of ``|r - r_S|`` [m], ``r``
the model's signed radius clipped to +-`RADIUS_CLIP_M` (a straight path counts as the clip)
and ``r_S`` the mean of S1-S4. ``RADIUS_ERROR_SCALE`` keeps the radius a tie-breaker (a
difference of one finding outweighs any radius error). The best grid point then starts a
Nelder-Mead search (SciPy) over the model's continuous parameters, each evaluation a
scorecard of one variant, at most ``evaluations`` of them, inside the parameters' ranges.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..readers import read_toml
from .findings import TABLE1_M
from .variants import Variant

RADIUS_CLIP_M = 10.0
"""A radius beyond 10 m (or a straight path) counts as 10 m in `radius_error`."""
RADIUS_ERROR_SCALE = 100.0
"""Radius errors [m] are divided by this in the score: below one finding's weight."""
BOUNDS = {
    "safety_margin": (0.0, 2.0),
    "reaction_time": (0.01, 2.0),
    "slip_probability": (1e-4, 0.49),
    "noise_cv": (0.0, 0.4),
    "timing_error": (0.0, 0.5),
    "grip_offset": (0.0, 50.0),
    "grip_gain": (0.0, 5.0),
    "object_damping": (0.0, 100.0),
    "fn_min": (0.0, 20.0),
}
"""The ranges the local search keeps each scalar parameter in (inside the options' ranges)."""


def radius_error(rows: list[dict[str, Any]], model: str) -> float:
    """``radius_error`` of ``model`` (module docstring) from a scorecard's rows [m]."""
    errors = []
    for motion, subjects in TABLE1_M.items():
        row = next(
            r for r in rows if r["model"] == model and r["finding"] == f"table1_{motion}_radius_m"
        )
        value = row["model_value"]
        if value is None or not np.isfinite(value):
            value = RADIUS_CLIP_M if value is None or math.isnan(value) else value
        errors.append(abs(float(np.clip(value, -RADIUS_CLIP_M, RADIUS_CLIP_M)) - np.mean(subjects)))
    return float(np.mean(errors))


@dataclass
class Point:
    """One evaluated parameter set: its values, findings that hold, radius error and score."""

    parameters: dict[str, Any]
    holds: int
    radius_error_m: float
    status: str
    holding: list[str] = field(default_factory=list)  # the findings that hold

    @property
    def score(self) -> float:
        if self.status == "refused":
            return math.inf
        return -self.holds + self.radius_error_m / RADIUS_ERROR_SCALE


@dataclass
class ModelFit:
    """The fit of one model: every grid point, the best of them, and the local search's."""

    model: str
    base: dict[str, Any]
    grid: list[Point]
    searched: list[Point] = field(default_factory=list)

    @property
    def best(self) -> Point:
        return min(self.grid + self.searched, key=lambda p: p.score)

    def to_dict(self) -> dict[str, Any]:
        point = lambda p: {**vars(p), "score": p.score}  # noqa: E731
        return {
            "model": self.model,
            "base": self.base,
            "grid": [point(p) for p in self.grid],
            "searched": [point(p) for p in self.searched],
            "best": point(self.best),
        }


def read_fit_spec(path: str | Path | None = None) -> dict[str, tuple[dict, dict[str, list]]]:
    """``{model: (base options, {parameter: grid values})}`` of a fit spec (TOML): in each
    ``[fit.NAME]`` table a list is a grid axis, a single value a fixed option."""
    from ..resources import model_path

    path = Path(path) if path is not None else model_path("scorecard_fit.toml")
    tables = read_toml(path, "scorecard fit spec").get("fit")
    if not isinstance(tables, dict) or not tables:
        raise InputError(f"{path}: no [fit.NAME] table")
    spec = {}
    for name, table in tables.items():
        base = {k: v for k, v in table.items() if not isinstance(v, list) or _is_pair(k, v)}
        grid = {k: v for k, v in table.items() if k not in base}
        if not grid:
            raise InputError(f"{path}: [fit.{name}] has no grid (a list of values)")
        spec[name] = (base, grid)
    return spec


def _is_pair(key: str, value: list) -> bool:
    """A per-arm pair such as ``viscosity = [0.5, 0.5]`` is one value, a list of pairs a grid."""
    return key in ("viscosity", "arm_weights") and not any(isinstance(v, list) for v in value)


def _name(model: str, parameters: dict[str, Any]) -> str:
    text = ",".join(f"{k}={_text(v)}" for k, v in parameters.items())
    return f"{model}[{text}]"


def _text(value: Any) -> str:
    if isinstance(value, (list, tuple)):
        return "/".join(f"{v:g}" for v in value)
    return f"{value:g}" if isinstance(value, float) else str(value)


def _variant(model: str, base: dict, parameters: dict) -> Variant:
    return Variant.from_table(_name(model, parameters), {**base, **parameters})


def _points(card, variants: list[Variant], values: list[dict]) -> list[Point]:
    counts = card.holds_count()
    points = []
    for variant, parameters in zip(variants, values):
        status = card.statuses[variant.name]["status"]
        error = radius_error(card.rows, variant.name) if status != "refused" else math.inf
        holding = [r["finding"] for r in card.rows if r["model"] == variant.name and r.get("holds")]
        points.append(Point(parameters, counts[variant.name], error, status, holding))
    return points


def fit_scorecard(
    spec: str | Path | dict | None = None,
    nodes: int = 30,
    workers: int = 2,
    evaluations: int = 6,
    models: list[str] | None = None,
    compile: bool | str = "auto",
    warm_start: bool = True,
) -> dict[str, ModelFit]:
    """Fit each model of ``spec`` (a fit spec file, or ``{model: (base, grid)}``; default the
    shipped one) to the findings: the grid in one scorecard run, then at most ``evaluations``
    scorecards of the local search over its scalar parameters (module docstring).

    ``models``: a subset of the spec's models; ``compile``: the solves' (default ``"auto"``:
    the libraries compiled during the grid serve the search); ``warm_start``: each scorecard's
    (`bimanual.scorecards.run.scorecard`). Returns ``{model: ModelFit}``.

    Examples:
        >>> import bimanual as bm
        >>> fits = bm.fit_scorecard(models=["margin"], nodes=20, evaluations=2)  # doctest: +SKIP
    """
    from ..sweeps.cluster import close, local_client
    from .run import scorecard

    spec = read_fit_spec(spec) if spec is None or isinstance(spec, (str, Path)) else spec
    chosen = list(spec) if models is None else list(models)
    unknown = sorted(set(chosen) - set(spec))
    if unknown:
        raise InputError(
            f"fit: unknown model(s) {', '.join(unknown)}; the spec has {', '.join(spec)}"
        )
    client = cluster = None
    interrupted = False
    try:
        if workers:
            client, cluster = local_client(workers)
        variants, values, owner = [], [], []
        for model in chosen:
            base, grid = spec[model]
            for combination in itertools.product(*grid.values()):
                parameters = dict(zip(grid, (_plain(v) for v in combination)))
                variants.append(_variant(model, base, parameters))
                values.append(parameters)
                owner.append(model)
        solves = dict(
            nodes=nodes, workers=workers, client=client, compile=compile, warm_start=warm_start
        )
        card = scorecard(variants, **solves)
        points = _points(card, variants, values)
        fits = {
            model: ModelFit(model, spec[model][0], [p for p, o in zip(points, owner) if o == model])
            for model in chosen
        }
        for model, fit in fits.items():
            _search(fit, spec[model][0], evaluations, solves)
        return fits
    except KeyboardInterrupt:
        interrupted = True
        raise
    finally:
        close(client, cluster, interrupted)


def _plain(value: Any) -> Any:
    return tuple(value) if isinstance(value, list) else value


def _search(fit: ModelFit, base: dict, evaluations: int, solves: dict[str, Any]) -> None:
    """Nelder-Mead from the best grid point over its scalar parameters within `BOUNDS`, each
    evaluation a scorecard run with ``solves`` (its nodes, workers, client, compile, warm start)."""
    from scipy.optimize import minimize

    from .run import scorecard

    start = fit.best
    names = [k for k, v in start.parameters.items() if isinstance(v, (int, float)) and k in BOUNDS]
    if not names or evaluations < 1 or start.status == "refused":
        return
    low = np.array([BOUNDS[k][0] for k in names])
    high = np.array([BOUNDS[k][1] for k in names])
    x0 = np.array([float(start.parameters[k]) for k in names])
    seen: dict[tuple, float] = {tuple(np.round(np.clip(x0, low, high), 6)): start.score}

    def objective(z: np.ndarray) -> float:
        values = np.clip(z, low, high)
        key = tuple(np.round(values, 6))
        if key in seen:
            return seen[key]
        if len(fit.searched) >= evaluations:
            return math.inf
        parameters = {**start.parameters, **{k: float(v) for k, v in zip(names, values)}}
        variant = _variant(fit.model, base, parameters)
        card = scorecard([variant], paper=False, **solves)
        point = _points(card, [variant], [parameters])[0]
        fit.searched.append(point)
        seen[key] = point.score
        return point.score

    step = np.maximum(0.25 * np.abs(x0), 0.05 * (high - low))
    simplex = np.vstack([x0] + [x0 + step[i] * np.eye(len(names))[i] for i in range(len(names))])
    minimize(
        objective,
        x0,
        method="Nelder-Mead",
        options={"initial_simplex": np.clip(simplex, low, high), "maxfev": evaluations},
    )
