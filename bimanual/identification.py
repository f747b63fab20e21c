"""Identify the cost: the weights of a mix of cost terms that best predict recorded trials.

Each trial is predicted from its own boundary state (`bimanual.predict_trial`). The terms are made
comparable by scaling each by its value at its own single-term optimum, per trial:

    J_i(w) = sum_k w_k J_k / J_k*(i),    w_k >= 0,  sum_k w_k = 1,

where ``J_k*(i)`` is term ``k`` at the optimum of term ``k`` alone for trial ``i`` (the corners of
the weight simplex). Every term keeps at least the weight ``MINIMUM_WEIGHT`` = 0.001 in the inner
problems (at a corner, the other terms' raw weight), so that each of them fixes the internal forces
and stays well conditioned; the reported weights are those of the grid.

The identified weights minimise the mean over trials of the per-trial ``fit_error``
(`bimanual.fit`): the error is evaluated on a grid over the simplex (``resolution`` steps per
weight, each trial's inner solve warm-started from its neighbour on the grid), and the minimum is
refined by a quadratic fit around the best grid point. Because every trial's error curve is kept,
leave-one-out cross-validation (weights from the other trials, error of the one left out) and the
bootstrap over trials (weights from trials drawn with replacement; 2.5 and 97.5 percentiles) need
no further solve.

Identifiability: the relative rise of the fit error across the simplex, its curvature at the
optimum, and for each pair of terms the difference between their single-term predictions in the
units of ``fit_error``. When that difference is below a quarter of the best fit error (the misfit
that no weight explains), the data cannot tell the two terms apart, and the report says so.
"""

from __future__ import annotations

import itertools
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from .costs import parse_cost
from .errors import InputError
from .experiment.analysis import TrialResult
from .fit import (
    TrialFit,
    check_boundary_grip,
    check_recording,
    compare_trial,
    substeps_for,
    trial_profiles,
)
from .ocp import NX, solve
from .solution import Solution, _jsonable
from .system import BimanualSystem
from .task import Task

DEFAULT_RESOLUTION = {2: 8, 3: 4}
MINIMUM_WEIGHT = 1e-3  # every term keeps this weight: each inner problem stays well posed
INDISTINGUISHABLE = 0.25  # prediction difference below this fraction of the best fit error
FLAT = 0.05  # fit error rising by less than this fraction across the simplex


def simplex_grid(terms: int, resolution: int) -> np.ndarray:
    """Weights ``k / resolution`` summing to 1, ordered so that neighbours follow each other."""
    points = [
        np.array(c) / resolution
        for c in itertools.product(range(resolution + 1), repeat=terms - 1)
        if sum(c) <= resolution
    ]
    return np.array([np.r_[1 - p.sum(), p] for p in points])


def _quadratic_minimum(points: np.ndarray, values: np.ndarray, best: int, step: float):
    """Minimiser of a quadratic fitted to the grid points near the best one (free weights only:
    the first weight is 1 minus the others), kept inside the simplex; the best grid point when
    the fit is not convex."""
    free = points[:, 1:]
    near = np.linalg.norm(free - free[best], axis=1) <= 1.5 * step + 1e-12
    x, y = free[near] - free[best], values[near]
    d = free.shape[1]
    columns = [np.ones(len(x))] + [x[:, i] for i in range(d)]
    pairs = [(i, j) for i in range(d) for j in range(i, d)]
    columns += [x[:, i] * x[:, j] for i, j in pairs]
    design = np.column_stack(columns)
    fallback = points[best], values[best], None
    if len(x) < design.shape[1]:
        return fallback
    coef = np.linalg.lstsq(design, y, rcond=None)[0]
    gradient = coef[1 : 1 + d]
    hessian = np.zeros((d, d))
    for (i, j), c in zip(pairs, coef[1 + d :]):
        hessian[i, j] += c if i != j else 2 * c
        if i != j:
            hessian[j, i] += c
    if np.any(np.linalg.eigvalsh(hessian) <= 0):
        return fallback[0], fallback[1], hessian
    offset = -np.linalg.solve(hessian, gradient)
    offset *= min(1.0, step / max(np.linalg.norm(offset), 1e-15))  # stay within one grid step
    weights = np.clip(free[best] + offset, 0.0, 1.0)
    if weights.sum() > 1:
        weights /= weights.sum()
    value = coef[0] + gradient @ offset + 0.5 * offset @ hessian @ offset
    return np.r_[1 - weights.sum(), weights], float(value), hessian


def estimate(points: np.ndarray, errors: np.ndarray, step: float):
    """Weights minimising the summed error curves ``errors`` (grid points x trials)."""
    total = errors.mean(axis=1)
    best = int(np.argmin(total))
    return _quadratic_minimum(points, total, best, step)


def _interpolate(points: np.ndarray, values: np.ndarray, weights: np.ndarray, step: float) -> float:
    """One trial's error at ``weights`` (inverse-distance weighting of the nearest grid points)."""
    distance = np.linalg.norm(points[:, 1:] - weights[1:], axis=1)
    if distance.min() < 1e-12:
        return float(values[np.argmin(distance)])
    near = distance <= 1.5 * step
    if not near.any():
        near = distance <= distance.min() + 1e-12
    factor = 1 / distance[near] ** 2
    return float(np.sum(factor * values[near]) / factor.sum())


@dataclass
class Identification:
    """The identified weights and everything that supports them (see the module docstring)."""

    terms: list[str]
    weights: dict[str, float]
    ci95: dict[str, tuple[float, float]]
    fit_error: float
    loo_error: float
    per_trial: list[dict[str, Any]]
    grid_weights: list[list[float]]
    grid_error: list[float]
    grid_errors: list[list[float]]
    scales: list[dict[str, float]]
    identifiability: dict[str, Any]
    time_s: float
    fits: list[TrialFit] = field(default_factory=list)
    system: BimanualSystem | None = None
    options: dict[str, Any] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        """The ``identify.json`` dictionary."""
        return _jsonable(
            {
                "terms": self.terms,
                "weights": self.weights,
                "ci95": {k: list(v) for k, v in self.ci95.items()},
                "fit_error": self.fit_error,
                "loo_error": self.loo_error,
                "trials": [item["trial"] for item in self.per_trial],
                "per_trial": self.per_trial,
                "identifiability": self.identifiability,
                "scales": self.scales,
                "grid": {
                    "weights": self.grid_weights,
                    "mean_fit_error": self.grid_error,
                    "fit_error_by_trial": self.grid_errors,
                },
                "time_s": self.time_s,
                "options": self.options,
            }
        )

    def plot(self, out_dir: str | Path | None = None):
        from .fit_figures import identification_figure

        return identification_figure(self, out_dir)

    def save(self, out_dir: str | Path) -> Path:
        """``identify.json``, ``identify.png``, and ``system.json`` with the URDF copies."""
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        if self.system is not None:
            self.system.save(out_dir)
        (out_dir / "identify.json").write_text(json.dumps(self.summary(), indent=2) + "\n")
        self.plot(out_dir)
        return out_dir


class _TermValues:
    """Each cost term's integral over a solution, with the NLP's own quadrature."""

    def __init__(self, system: BimanualSystem, terms: list[str], options):
        from .ocp import IntervalModel

        self.terms = terms
        self.interval = IntervalModel(system, {t: 1.0 for t in terms}, options)
        self.theta = system.theta  # the system's numbers, parameters of the interval functions

    def __call__(self, solution: Solution) -> dict[str, float]:
        n = solution.nodes
        states = np.hstack([solution.p, solution.pd, solution.tau]).T
        controls = solution.taudot[:n].T
        h = solution.t[1] - solution.t[0]
        mapped = self.interval.cost_residual.map(n)
        out = {}
        for k, term in enumerate(self.terms):
            unit = np.eye(len(self.terms))[k]
            residual = np.array(mapped(states[:NX, :n], controls, h, ca.DM(unit), self.theta))
            out[term] = float(0.5 * np.sum(residual**2))
        return out


def identify(
    system: BimanualSystem,
    trials: list[TrialResult] | Any,
    terms: list[str] | tuple[str, ...] = ("torque_change", "min_jerk"),
    fint: str | tuple | float | None = "auto",
    nodes: int = 100,
    resolution: int | None = None,
    bootstrap: int = 200,
    seed: int = 0,
    progress: Callable[[int, int, str], None] | None = None,
    **options: Any,
) -> Identification:
    """Weights of the cost mix of ``terms`` that best predict ``trials``.

    Args:
        system: the arms and the object.
        trials: `bimanual.experiment.TrialResult` objects (or an `AnalysisResult`).
        terms: cost term names (see `bimanual.costs`), two or more.
        fint: boundary interaction force, as in `bimanual.predict_trial`.
        nodes: shooting intervals of every inner solve.
        resolution: grid steps per weight (default 8 for two terms, 4 for three, 4 beyond).
        bootstrap: resamples of the trials for the confidence intervals.
        seed: of the bootstrap.
        progress: called as ``progress(done, total, what)`` after each inner solve.
        options: `bimanual.OcpOptions` fields of the inner solves.

    Raises:
        InputError: unknown or repeated terms, fewer than two terms, fewer trials than terms, or
            a trial whose boundary state cannot be measured.
    """
    started = time.perf_counter()
    trials = list(getattr(trials, "trials", trials))
    names = list(parse_cost({t: 1.0 for t in terms}))
    if len(names) != len(list(terms)) or len(names) < 2:
        raise InputError(f"terms must be two or more different cost terms, got {list(terms)}")
    if len(trials) < len(names):
        raise InputError(
            f"identifying {len(names)} weights needs at least {len(names)} trials, got {len(trials)}"
        )
    resolution = resolution or DEFAULT_RESOLUTION.get(len(names), 4)
    if not isinstance(resolution, int) or resolution < 2:
        raise InputError(f"resolution must be an integer >= 2, got {resolution!r}")
    tasks = []
    for trial in trials:
        check_recording(trial)
        mode = ("measured" if trial.normalized_forces else "free") if fint == "auto" else fint
        task = Task.from_trial(trial, fint=mode)
        check_boundary_grip(system, task, trial)
        tasks.append(task)
    options.setdefault("substeps", substeps_for([t.duration for t in tasks], nodes))
    points = simplex_grid(len(names), resolution)
    corners = [
        int(np.argmax(np.all(np.isclose(points, np.eye(len(names))[k]), axis=1)))
        for k in range(len(names))
    ]
    total = len(points) * len(trials)
    done = 0

    def report(what: str) -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress(done, total, what)

    def solve_mix(i: int, weights: dict[str, float], warm: Solution | None) -> Solution:
        solution = solve(system, tasks[i], cost=weights, nodes=nodes, warm_start=warm, **options)
        if solution.status != "solved" and warm is not None:  # retry from the quintic guess
            solution = solve(system, tasks[i], cost=weights, nodes=nodes, **options)
        return solution

    # single-term optima: the corners of the simplex, and the scale of each term
    scales: list[dict[str, float]] = [{} for _ in trials]
    solutions: dict[tuple[int, int], Solution] = {}
    term_values = None
    for k, name in enumerate(names):
        for i in range(len(trials)):
            unit = {t: (1.0 if t == name else MINIMUM_WEIGHT) for t in names}
            solutions[corners[k], i] = solve_mix(i, unit, solutions.get((corners[0], i)))
            if term_values is None:
                term_values = _TermValues(system, names, _solved_options(solutions[corners[k], i]))
            scales[i][name] = term_values(solutions[corners[k], i])[name]
            report(f"trial {i + 1}: {name} alone")
    errors = np.full((len(points), len(trials)), np.nan)
    observed = [trial_profiles(t) for t in trials]
    for (g, i), solution in solutions.items():
        errors[g, i] = _fit_error(solution, trials[i], observed[i])
    for g, point in enumerate(points):
        if g in corners:
            continue
        for i in range(len(trials)):
            previous = _nearest_solved(points, g, i, solutions)
            weights = {
                t: float(max(point[k], MINIMUM_WEIGHT) / scales[i][t]) for k, t in enumerate(names)
            }
            solutions[g, i] = solve_mix(i, weights, previous)
            errors[g, i] = _fit_error(solutions[g, i], trials[i], observed[i])
            report(f"trial {i + 1}: weights {np.round(point, 3).tolist()}")
    failed = np.isnan(errors) | np.array(
        [
            [solutions[g, i].status != "solved" for i in range(len(trials))]
            for g in range(len(points))
        ]
    )
    errors = np.where(failed, np.nan, errors)
    failures = [
        {"weights": points[g].tolist(), "trial": trials[i].file, "message": solutions[g, i].message}
        for g in range(len(points))
        for i in range(len(trials))
        if failed[g, i]
    ]
    usable = ~np.any(np.isnan(errors), axis=1)
    if not usable.any():
        raise InputError("no weight on the grid could be solved for every trial")
    grid, grid_errors = points[usable], errors[usable]
    step = 1.0 / resolution
    best_weights, _, hessian = estimate(grid, grid_errors, step)

    # the fit of each trial at the identified weights (warm-started from the nearest grid point)
    fits = []
    for i, trial in enumerate(trials):
        nearest = int(np.argmin(np.linalg.norm(grid - best_weights, axis=1)))
        g = int(np.flatnonzero(usable)[nearest])
        weights = {
            t: float(max(best_weights[k], MINIMUM_WEIGHT) / scales[i][t])
            for k, t in enumerate(names)
        }
        if np.allclose(points[g], best_weights):
            solution = solutions[g, i]
        else:
            solution = solve_mix(i, weights, solutions[g, i])
        fits.append(compare_trial(solution, trial, trials))
    per_trial_error = np.array([f.metrics["fit_error"] for f in fits])

    # leave-one-out and bootstrap from the kept error curves
    loo = []
    for j in range(len(trials)):
        others = [i for i in range(len(trials)) if i != j]
        w_j = estimate(grid, grid_errors[:, others], step)[0]
        loo.append(_interpolate(grid, grid_errors[:, j], w_j, step))
    rng = np.random.default_rng(seed)
    draws = np.array(
        [
            estimate(grid, grid_errors[:, rng.integers(len(trials), size=len(trials))], step)[0]
            for _ in range(bootstrap)
        ]
    )
    ci95 = {
        t: (float(np.percentile(draws[:, k], 2.5)), float(np.percentile(draws[:, k], 97.5)))
        for k, t in enumerate(names)
    }
    identifiability = _identifiability(
        names,
        grid,
        grid_errors,
        hessian,
        corners,
        solutions,
        trials,
        ci95,
    )
    return Identification(
        terms=names,
        weights={t: float(best_weights[k]) for k, t in enumerate(names)},
        ci95=ci95,
        fit_error=float(per_trial_error.mean()),
        loo_error=float(np.mean(loo)),
        per_trial=[
            {
                "trial": trial.file,
                "fit_error": float(per_trial_error[i]),
                "loo_error": float(loo[i]),
                "status": fits[i].solution.status,
                "path_rmse_m": fits[i].metrics["path_rmse_m"],
                "velocity_rmse_mps": fits[i].metrics["velocity_rmse_mps"]["overall"],
                "peak_speed_error": fits[i].metrics["peak_speed_error"],
            }
            for i, trial in enumerate(trials)
        ],
        grid_weights=grid.tolist(),
        grid_error=grid_errors.mean(axis=1).tolist(),
        grid_errors=grid_errors.tolist(),
        scales=scales,
        identifiability={**identifiability, "failed_solves": failures},
        time_s=time.perf_counter() - started,
        fits=fits,
        system=system,
        options={
            "nodes": nodes,
            "resolution": resolution,
            "bootstrap": bootstrap,
            "seed": seed,
            "fint": fint if not isinstance(fint, tuple) else list(fint),
            **{k: v for k, v in options.items()},
        },
    )


def _solved_options(solution: Solution):
    from .ocp import OcpOptions

    values = {k: v for k, v in solution.options.items() if k in OcpOptions.__dataclass_fields__}
    return OcpOptions(**values)


def _fit_error(solution: Solution, trial: TrialResult, observed) -> float:
    from .fit import fit_metrics, model_profiles

    return float(fit_metrics(model_profiles(solution, trial), observed)["fit_error"])


def _nearest_solved(points, g, i, solutions) -> Solution | None:
    solved = [(np.linalg.norm(points[h] - points[g]), h) for (h, j) in solutions if j == i]
    if not solved:
        return None
    return solutions[min(solved)[1], i]


def _identifiability(names, grid, errors, hessian, corners, solutions, trials, ci95):
    from .fit import fit_metrics, model_profiles

    total = errors.mean(axis=1)
    best = float(total.min())
    rise = float((total.max() - best) / max(best, 1e-15))
    pairs = {}
    for a, b in itertools.combinations(range(len(names)), 2):
        difference = []
        for i, trial in enumerate(trials):
            prediction_b = model_profiles(solutions[corners[b], i], trial)
            prediction_a = model_profiles(solutions[corners[a], i], trial)
            # the distance between the two predictions, in the units of fit_error
            difference.append(fit_metrics(prediction_a, prediction_b)["fit_error"])
        value = float(np.mean(difference))
        pairs[f"{names[a]}~{names[b]}"] = {
            "prediction_difference": value,
            "distinguishable": bool(value >= INDISTINGUISHABLE * best),
        }
    apart = [k.replace("~", " and ") for k, v in pairs.items() if not v["distinguishable"]]
    if apart:
        message = (
            f"the data cannot tell {'; '.join(apart)} apart: their single-term predictions differ "
            f"by less than {INDISTINGUISHABLE:g} of the best fit error ({best:.3g}), so the "
            "weights between them are not identified"
        )
    elif rise < FLAT:
        message = (
            f"the fit error changes by only {100 * rise:.1f} % across all weights: the weights are "
            "poorly identified"
        )
    else:
        widths = {t: hi - lo for t, (lo, hi) in ci95.items()}
        message = (
            f"identified: the fit error rises by {100 * rise:.0f} % from the best weights to the "
            f"worst; widest 95 % interval {max(widths.values()):.2f} ({max(widths, key=widths.get)})"
        )
    return {
        "message": message,
        "error_rise": rise,
        "curvature": None if hessian is None else np.asarray(hessian).tolist(),
        "pairs": pairs,
    }
