"""Arms in 3-D: full-coordinate systems, the rectangular palm's wrench cone, the full-coordinate
optimal control and its checks by Pinocchio (issue 15).

- `SpatialArm` (``arm``): a chain with a palm contact frame, its CasADi terms and IK;
- `SpatialSystem` (``system``): two arms and the handle, closed-chain dynamics;
- ``contact``: the exact contact wrench cone of a rectangular palm;
- ``step``: the closed-chain solve and the RK4 step with their Jacobians by the implicit
  function theorem; ``kernels``: the step's and the path's kernels compiled to C, cached;
- `solve` (``ocp``): minimum torque change in full coordinates;
- `SpatialSolution` (``solution``): the result and its checks;
- `distribute_spatial` (``distribution``): the per-instant least-torque palm wrenches.
"""

from .arm import SpatialArm
from .distribution import SpatialDistribution, distribute_spatial
from .ocp import SpatialOptions, solve
from .solution import SpatialSolution
from .system import SpatialSystem

__all__ = [
    "SpatialArm",
    "SpatialDistribution",
    "SpatialOptions",
    "SpatialSolution",
    "SpatialSystem",
    "distribute_spatial",
    "solve",
]
