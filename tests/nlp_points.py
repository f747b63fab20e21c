"""A point of a planar NLP off its initial guess, where derivatives are compared."""

from __future__ import annotations

import numpy as np

from bimanual.ocp import initial_guess


def point_off_guess(problem, system, task, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The NLP vector of ``task``'s quintic guess moved by ``1e-3`` standard normal steps
    (``seed``), and the NLP's parameters for ``task`` and ``system``."""
    guess = problem._flatten(initial_guess(system, task, problem.options.nodes))
    w = guess + 1e-3 * np.random.default_rng(seed).standard_normal(guess.size)
    return w, problem.parameters(task.duration, problem.weights, system)
