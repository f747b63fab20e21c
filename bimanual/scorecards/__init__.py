"""The scorecard: model variants solved over the twelve motions, held against the paper.

`scorecard` runs it (on Dask) and returns a `Scorecard`; the findings and their rules are in
`bimanual.scorecards.findings`, the variants and their spec file in
`bimanual.scorecards.variants`, the files in `bimanual.scorecards.files`. The command line's
``bimanual scorecard [SPEC.toml] --out DIR`` is `bimanual.cli.scorecard`.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "scorecard": "run",
    "Scorecard": "run",
    "Variant": "variants",
    "read_spec": "variants",
    "FINDINGS": "findings",
    "Trace": "findings",
    "fit_scorecard": "fit",
    "ModelFit": "fit",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        value = getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
