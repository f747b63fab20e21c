"""Where the shipped data live (read them with `bimanual.readers`).

The repository keeps ``urdf/`` and ``models/`` at its top level; a wheel installs them as
``bimanual/data/urdf`` and ``bimanual/data/models``. `data_dir` finds either. The sample
sessions live inside the package, ``bimanual/data/sessions/`` (`session_path`).
"""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent


def data_dir(kind: str) -> Path:
    """Folder of shipped data of one ``kind`` (``"urdf"``, ``"models"`` or ``"sessions"``)."""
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


def session_path(subject: str | None = None) -> Path:
    """The shipped sample session (a folder per subject: ``S3/``, made by
    ``scripts/make_sample_session.py``), or one subject's folder, e.g. ``session_path("S3")``;
    ``bimanual sample-data --out DIR`` copies it."""
    folder = data_dir("sessions")
    return folder if subject is None else folder / subject
