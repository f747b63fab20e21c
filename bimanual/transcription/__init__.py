"""The multiple-shooting transcription, written once for any interval model.

`kernels`: the functions of one interval (`kernels.Kernels`) and their compiled library;
`layout`: where each variable and constraint is in the NLP (`layout.Layout`);
`shooting`: the NLP of ``N`` intervals assembled from them (`shooting.MultipleShooting`).
"""

from .kernels import Kernels, compiled_kernels, cost_derivatives, with_jacobian
from .layout import Layout
from .shooting import MultipleShooting, RawResult, stage_order
from .solver import cached_problem

__all__ = [
    "Kernels",
    "Layout",
    "MultipleShooting",
    "RawResult",
    "cached_problem",
    "compiled_kernels",
    "cost_derivatives",
    "stage_order",
    "with_jacobian",
]
