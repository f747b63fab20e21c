"""bimanual: two arms moving an object held between their open palms.

Data flow: URDF/TOML models -> `BimanualSystem` -> optimal control (`solve`),
per-instant force distribution (`distribute`) or experiment analysis
(`bimanual.experiment`) -> solutions -> files and figures.
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import Any

# public name -> module that defines it; imported on first use (PEP 562), so that
# ``import bimanual`` and the command line's input checks do not load Pinocchio, CasADi and SciPy
_EXPORTS = {
    "Subject": "anthropometry",
    "Arm": "arm",
    "Comparison": "compare",
    "compare": "compare",
    "ContactForces": "contact",
    "Distribution": "distribution",
    "Trajectory": "distribution",
    "distribute": "distribution",
    "BimanualError": "errors",
    "FrameNotFound": "errors",
    "InfeasibleProblemError": "errors",
    "InputError": "errors",
    "ModelError": "errors",
    "ProblemError": "errors",
    "UnreachablePoseError": "errors",
    "Handle": "handle",
    "OcpOptions": "ocp",
    "solve": "ocp",
    "Solution": "solution",
    "BimanualSystem": "system",
    "Task": "task",
    "SpatialSystem": "spatial",
    "SpatialSolution": "spatial",
    "SpatialOptions": "spatial",
    "TrialFit": "fit",
    "predict_trial": "fit",
    "Identification": "identification",
    "identify": "identification",
    "SweepSpec": "sweeps",
    "sweep": "sweeps",
    "plot_sweep": "sweeps",
}


def __getattr__(name: str) -> Any:
    if name == "experiment":
        return importlib.import_module(".experiment", __name__)
    if name in _EXPORTS:
        value = getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class _Package(types.ModuleType):
    """The package, whose function ``compare`` keeps its name when the module
    ``bimanual.compare`` that defines it is imported (the import system sets a package
    attribute for every submodule it loads, which would shadow the function)."""

    def __setattr__(self, name: str, value: Any) -> None:
        if isinstance(value, types.ModuleType) and _EXPORTS.get(name) == name:
            value = getattr(value, name)
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


def __dir__() -> list[str]:
    return sorted(__all__)


__version__ = "0.1.0"

__all__ = [
    "Arm",
    "Comparison",
    "Distribution",
    "OcpOptions",
    "Solution",
    "SpatialOptions",
    "SpatialSolution",
    "SpatialSystem",
    "SweepSpec",
    "Task",
    "Trajectory",
    "TrialFit",
    "Identification",
    "compare",
    "distribute",
    "experiment",
    "plot_sweep",
    "identify",
    "predict_trial",
    "solve",
    "sweep",
    "BimanualError",
    "BimanualSystem",
    "ContactForces",
    "FrameNotFound",
    "Handle",
    "InfeasibleProblemError",
    "InputError",
    "ModelError",
    "ProblemError",
    "Subject",
    "UnreachablePoseError",
    "__version__",
]
