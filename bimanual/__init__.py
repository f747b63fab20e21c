"""bimanual: two arms moving an object held between their open palms.

Data flow: URDF/TOML models -> `BimanualSystem` -> optimal control (`solve`),
per-instant force distribution (`distribute`) or experiment analysis
(`bimanual.experiment`) -> solutions -> files and figures.
"""

from __future__ import annotations

import importlib
from typing import Any

# public name -> module that defines it; imported on first use (PEP 562), so that
# ``import bimanual`` and the command line's input checks do not load Pinocchio, CasADi and SciPy
_EXPORTS = {
    "Subject": "anthropometry",
    "Arm": "arm",
    "Comparison": "comparison",
    "compare": "api",
    "load_solution": "api",
    "export_motion": "exports",
    "from_robot": "api",
    "from_robots": "api",
    "OcpOptions": "options",
    "ContactForces": "contact",
    "Distribution": "distribution",
    "Trajectory": "distribution",
    "distribute": "api",
    "BimanualError": "errors",
    "FrameNotFound": "errors",
    "InfeasibleProblemError": "errors",
    "InputError": "errors",
    "ModelError": "errors",
    "ProblemError": "errors",
    "UnreachablePoseError": "errors",
    "Handle": "handle",
    "solve": "api",
    "Solution": "solution",
    "BimanualSystem": "system",
    "Task": "task",
    "TargetSet": "targets",
    "read_targets": "targets",
    "SpatialSystem": "spatial",
    "SpatialSolution": "spatial",
    "SpatialOptions": "spatial",
    "MODELS": "models",
    "plot": "figures",
    "save": "figures",
    "replay_html": "replays",
    "write_replay": "replays",
    "TrialFit": "fit",
    "predict_trial": "fit",
    "Identification": "identification",
    "identify": "identification",
    "SweepSpec": "sweeps",
    "sweep": "sweeps",
    "plot_sweep": "sweeps",
    "scorecard": "scorecards",
    "Scorecard": "scorecards",
    "fit_scorecard": "scorecards",
}


def __getattr__(name: str) -> Any:
    if name == "experiment":
        return importlib.import_module(".experiment", __name__)
    if name in _EXPORTS:
        value = getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)


__version__ = "0.1.0"

__all__ = [
    "replay_html",
    "write_replay",
    "Arm",
    "Comparison",
    "Distribution",
    "OcpOptions",
    "Solution",
    "SpatialOptions",
    "SpatialSolution",
    "SpatialSystem",
    "SweepSpec",
    "TargetSet",
    "Task",
    "Trajectory",
    "TrialFit",
    "Identification",
    "compare",
    "distribute",
    "from_robot",
    "from_robots",
    "load_solution",
    "export_motion",
    "plot",
    "save",
    "experiment",
    "plot_sweep",
    "identify",
    "predict_trial",
    "read_targets",
    "solve",
    "sweep",
    "scorecard",
    "Scorecard",
    "fit_scorecard",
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
