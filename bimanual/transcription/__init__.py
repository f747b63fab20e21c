"""The multiple-shooting transcription, written once for any interval model.

`kernels`: the functions of one interval (`kernels.Kernels`) and their compiled library;
`shooting`: the NLP of ``N`` intervals assembled from them (`shooting.MultipleShooting`).
"""

from .kernels import Kernels, compiled_kernels, cost_derivatives, with_jacobian
from .shooting import MultipleShooting, RawResult, cached_problem, gauss_newton_hessian, stage_order

__all__ = [
    "Kernels",
    "MultipleShooting",
    "RawResult",
    "cached_problem",
    "compiled_kernels",
    "cost_derivatives",
    "gauss_newton_hessian",
    "stage_order",
    "with_jacobian",
]
