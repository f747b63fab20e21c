"""bimanual: two arms moving an object held between their open palms.

Data flow: URDF/TOML models -> `BimanualSystem` -> optimal control (`solve`),
per-instant force distribution (`distribute`) or experiment analysis
(`bimanual.experiment`) -> solutions -> files and figures.
"""

from . import experiment
from .anthropometry import Subject
from .arm import Arm
from .compare import Comparison, compare
from .contact import ContactForces
from .distribution import Distribution, Trajectory, distribute
from .errors import (
    BimanualError,
    FrameNotFound,
    InfeasibleProblemError,
    InputError,
    ModelError,
    ProblemError,
    SolverError,
    UnreachablePoseError,
)
from .fit import TrialFit, predict_trial
from .handle import Handle
from .identification import Identification, identify
from .ocp import OcpOptions, solve
from .solution import Solution
from .sweeps import SweepSpec, plot_sweep, sweep
from .system import BimanualSystem
from .task import Task

__version__ = "0.1.0"

__all__ = [
    "Arm",
    "Comparison",
    "Distribution",
    "OcpOptions",
    "Solution",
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
    "SolverError",
    "Subject",
    "UnreachablePoseError",
    "__version__",
]
