"""Where the shipped data live (read them with `bimanual.readers`).

The repository keeps ``urdf/`` and ``models/`` at its top level; a wheel installs them as
``bimanual/data/urdf`` and ``bimanual/data/models``. `data_dir` finds either.
"""

from __future__ import annotations

from pathlib import Path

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
