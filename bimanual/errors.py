"""The toolkit's errors: one base class and a few children whose messages name the input.

The command line turns `InputError` (and its children) into exit status 2 and
`ProblemError` (and its children) into exit status 3, printing only the message.
"""

from __future__ import annotations


class BimanualError(Exception):
    """Base class of every error raised on purpose by the toolkit."""


class InputError(BimanualError, ValueError):
    """An input (file, number, option) is malformed or out of its valid range."""


class ModelError(InputError):
    """A URDF or system description cannot be used (missing frame, unsupported joint, ...)."""


class FrameNotFound(ModelError):
    """A frame name does not exist in a model; the message lists the frames that do."""

    def __init__(self, frame: str, model_name: str, available: list[str]):
        shown = ", ".join(available[:30]) + (" ..." if len(available) > 30 else "")
        super().__init__(
            f"frame {frame!r} not found in model {model_name!r}; frames that exist: {shown}"
        )
        self.frame = frame
        self.available = available


class OptionError(InputError):
    """An option a model does not support, or a value of it the model does not take.

    Attributes: ``option`` (its name), ``value``, ``model`` (as messages name it, e.g. ``"3-D
    model"``), ``reason`` (why, or what to give instead).
    """

    def __init__(self, option: str, value: object, model: str, reason: str = ""):
        super().__init__(
            f"option {option}={value!r} is not supported by the {model}"
            + (f" ({reason})" if reason else "")
        )
        self.option, self.value, self.model, self.reason = option, value, model, reason


class UnreachablePoseError(InputError):
    """An object pose the arms cannot reach; says which arm and by how much."""

    def __init__(self, message: str, arm: str = "", distance_m: float = float("nan")):
        super().__init__(message)
        self.arm = arm
        self.distance_m = distance_m


class ProblemError(BimanualError):
    """The problem is well formed but has no acceptable solution.

    A solver that does not converge raises nothing: `bimanual.solve` returns a `Solution` whose
    ``status`` is ``"failed"`` (or ``"infeasible"``) with the solver's reason in ``message``.
    """


class InfeasibleProblemError(ProblemError):
    """The constraints cannot all hold (for example friction cannot carry the weight)."""
