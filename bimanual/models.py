"""The models the toolkit solves, each with the table of its problems (as qpsolvers' solvers).

A system says which model it belongs to by its class attribute ``model`` (``"planar"`` for
`bimanual.system.BimanualSystem`, ``"spatial"`` for `bimanual.spatial.SpatialSystem`); the
entry points `bimanual.solve`, `bimanual.distribute`, `bimanual.compare` and
`bimanual.load_solution` look the model up here and call its function. The functions are named
``"module:attribute"`` and imported on first use, so that this table costs nothing to import and
no planar module has to know the 3-D package. A new model registers itself with `register`.
"""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from .errors import InputError, OptionError
from .options import PLANAR, SPATIAL, ModelOptions

ROLES = ("solve", "distribute", "compare", "load_solution")


@dataclass(frozen=True)
class Model:
    """One model: its name in messages, its options, and its functions by role (`ROLES`).

    Attributes:
        name: the model's name as messages give it (``"planar"``, ``"3-D"``).
        options: the options its optimal control supports (`bimanual.options.ModelOptions`).
        functions: role -> ``"module:attribute"`` of the function that plays it.
    """

    name: str
    options: ModelOptions
    functions: Mapping[str, str]

    def function(self, role: str) -> Callable[..., Any]:
        """The function of ``role``, imported on first use."""
        module, path = self.functions[role].split(":")
        value: Any = importlib.import_module(module)
        for attribute in path.split("."):
            value = getattr(value, attribute)
        return value

    def call(self, role: str, *args: Any, **options: Any) -> Any:
        """Call the function of ``role``; a keyword it does not take is an `InputError` naming
        the option and this model (never dropped)."""
        function = self.function(role)
        parameters = inspect.signature(function).parameters
        takes_any = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters.values())
        if not takes_any:
            unknown = [name for name in options if name not in parameters]
            if unknown:
                accepted = [
                    name
                    for name, p in parameters.items()
                    if p.kind is p.KEYWORD_ONLY or p.default is not p.empty
                ]
                raise OptionError(
                    unknown[0],
                    options[unknown[0]],
                    f"{self.name} model's {role.replace('_', ' ')}",
                    f"its options: {', '.join(accepted) or 'none'}",
                )
        return function(*args, **options)


MODELS: dict[str, Model] = {
    "planar": Model(
        name="planar",
        options=PLANAR,
        functions={
            "solve": "bimanual.ocp:solve",
            "distribute": "bimanual.distribution:distribute",
            "compare": "bimanual.comparison:compare",
            "load_solution": "bimanual.solution:Solution.load",
        },
    ),
    "spatial": Model(
        name="3-D",
        options=SPATIAL,
        functions={
            "solve": "bimanual.spatial.ocp:solve",
            "distribute": "bimanual.spatial.distribution:distribute_spatial",
            "compare": "bimanual.spatial.compare:compare_spatial",
            "load_solution": "bimanual.spatial.solution:SpatialSolution.load",
        },
    ),
}
"""Model key (a system's ``model`` attribute, a result's ``system.json`` ``kind``) -> model."""


def register(key: str, model: Model) -> None:
    """Add a model (its systems' class attribute ``model`` is ``key``)."""
    missing = [role for role in ("solve",) if role not in model.functions]
    if missing:
        raise InputError(f"model {key!r} has no function for {', '.join(missing)}")
    MODELS[key] = model


def model_of(system: Any) -> Model:
    """The model of ``system`` (by its ``model`` attribute); an `InputError` for anything else."""
    key = getattr(type(system), "model", None)
    if not isinstance(key, str) or key not in MODELS:
        raise InputError(
            "system must be a BimanualSystem or a SpatialSystem (a system of a model in "
            f"bimanual.models.MODELS), got {type(system).__name__}"
        )
    return MODELS[key]


def model_named(kind: str, where: str = "") -> Model:
    """The model of a result's ``kind`` (``system.json``); an `InputError` naming ``where``."""
    if kind not in MODELS:
        raise InputError(f"{where}unknown system kind {kind!r}; kinds: {', '.join(MODELS)}")
    return MODELS[kind]
