"""Whether recorded trials identify the weights of a cost mix, and in which words.

Three measures, from the error curves of `bimanual.identification.identify` (fit errors on the
weight simplex, dimensionless like ``fit_error``):

- ``error_rise``: ``(max - min) / min`` of the mean fit error over the grid; below `FLAT` the
  weights are poorly identified;
- ``curvature``: the Hessian of the squared mean error at the optimum over the free weights
  (`bimanual.weight_simplex.estimate`), ``None`` when the grid gave none;
- ``pairs``: for each pair of terms, the ``fit_error`` of one single-term prediction against the
  other, averaged over trials; below `INDISTINGUISHABLE` times the best fit error (the misfit no
  weight explains) the data cannot tell the two terms apart.
"""

from __future__ import annotations

import itertools

import numpy as np

from .fit_metrics import fit_metrics
from .fit_profiles import model_profiles

INDISTINGUISHABLE = 0.25  # prediction difference below this fraction of the best fit error
FLAT = 0.05  # fit error rising by less than this fraction across the simplex


def identifiability(names, grid, errors, hessian, corners, solutions, trials, ci95):
    """The measures of the module docstring and a one-sentence ``message``: ``corners`` index
    the single-term optima in the grid, ``solutions[g, i]`` the solve of grid point ``g`` for
    trial ``i``; ``ci95`` the confidence intervals of the weights."""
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
