"""bimanual: two arms moving an object held between their open palms.

Data flow: URDF/TOML models -> :class:`BimanualSystem` -> optimal control (:func:`solve`),
per-instant force distribution (:func:`distribute`) or experiment analysis
(:mod:`bimanual.experiment`) -> solutions -> files and figures.
"""

from .anthropometry import Subject
from .arm import Arm
from .contact import ContactForces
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
from .handle import Handle
from .system import BimanualSystem

__version__ = "0.1.0"

__all__ = [
    "Arm",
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
