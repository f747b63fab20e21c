"""Where the shipped data live, and how TOML files are read.

The repository keeps ``urdf/`` and ``models/`` at its top level; a wheel installs them as
``bimanual/data/urdf`` and ``bimanual/data/models``. `data_dir` finds either.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from .errors import InputError

_PACKAGE = Path(__file__).resolve().parent


def data_dir(kind: str) -> Path:
    """Folder of shipped data of one ``kind`` (``"urdf"`` or ``"models"``)."""
    for candidate in (_PACKAGE / "data" / kind, _PACKAGE.parent / kind):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(f"shipped data folder {kind!r} not found next to {_PACKAGE}")


def urdf_path(name: str) -> Path:
    """Path of a shipped URDF file, e.g. ``urdf_path("left_arm.urdf")``."""
    return data_dir("urdf") / name


def model_path(name: str) -> Path:
    """Path of a shipped model file, e.g. ``model_path("subjects/default.toml")``."""
    return data_dir("models") / name


def read_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file; a missing or malformed file is an `InputError` naming it."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: file not found")
    try:
        with path.open("rb") as stream:
            return tomllib.load(stream)
    except tomllib.TOMLDecodeError as error:
        raise InputError(f"{path}: malformed TOML ({error})") from None
