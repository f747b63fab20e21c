"""The names an option can take, each written once: a ``Literal`` type and the tuple of its values.

The modules check their options against these tuples and the command line offers them as its
``choices``; this module imports nothing heavy, so that the command line can build its parser
without loading CasADi or Pinocchio.
"""

from __future__ import annotations

from enum import Enum
from typing import Literal, get_args

Solver = Literal["ipopt", "fatrop"]
Hessian = Literal["gauss-newton", "exact", "limited-memory"]
Objective = Literal["min_torque", "min_fint", "min_torque_fint"]
Kinematics = Literal["encoders", "pose"]
Contact = Literal["rays", "polyhedral", "closed-form", "corners"]
Derivatives = Literal["implicit", "ad"]
Grip = Literal["coulomb", "margin", "stop", "chance", "coupled"]

SOLVERS: tuple[str, ...] = get_args(Solver)
HESSIANS: tuple[str, ...] = get_args(Hessian)
OBJECTIVES: tuple[str, ...] = get_args(Objective)
KINEMATICS: tuple[str, ...] = get_args(Kinematics)
CONTACTS: tuple[str, ...] = get_args(Contact)
DERIVATIVES: tuple[str, ...] = get_args(Derivatives)
GRIPS: tuple[str, ...] = get_args(Grip)

INFEASIBLE_SOLVER_STATUSES = frozenset({"Infeasible_Problem_Detected"})
"""Solver return statuses that mean the NLP is infeasible (IPOPT's), not that it failed."""


class IkMethod(str, Enum):
    """How an arm's inverse kinematics is computed."""

    CLOSED_FORM_3R = "closed-form planar 3R"
    NEWTON = "Newton (unrolled steps)"

    def __str__(self) -> str:
        return self.value

    def __repr__(self) -> str:
        return repr(self.value)
