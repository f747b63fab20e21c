"""Sweeps: many cases of the optimal control model on Dask, a row per case.

`SweepSpec` holds the grid (subjects x motions x masses x mu x durations x costs), `sweep`
runs it and returns a pandas DataFrame, `plot_sweep` draws any column against any swept
parameter. The command line's ``bimanual sweep SPEC.toml --out DIR`` is `bimanual.cli.sweep`.

The names are imported on first use (PEP 562), as the package's: importing `run` loads the
system's modules (CasADi, Pinocchio), which ``import bimanual.sweeps`` alone does not need.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "COMPILE_BREAK_EVEN": "run",
    "sweep": "run",
    "Case": "spec",
    "SweepSpec": "spec",
    "all_motions": "spec",
    "plot_sweep": "figures",
}

__all__ = ["COMPILE_BREAK_EVEN", "Case", "SweepSpec", "all_motions", "plot_sweep", "sweep"]


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        value = getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
