"""Reading the files the toolkit takes in: TOML, JSON, CSV and NPZ, each checked at the edge.

Every file a user gives (a subject or sweep TOML, a ``system.json``, a result's
``summary.json`` and ``nodes.npz``, a trial or manifest CSV) is read by one of these functions,
which turn whatever can go wrong with a file into one `InputError` naming it and what is wrong:
missing, a folder, unreadable, binary where text is expected, malformed, truncated. Nothing
deeper in the toolkit sees an `OSError` or a decoder's exception from a user's file.

Text files are read as UTF-8; a byte-order mark (which spreadsheet programs write) is skipped.
"""

from __future__ import annotations

import csv
import glob
import io
import json
import sys
import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


def expand(source: str | Path) -> list[Path]:
    """The files a user names: a path that exists is taken as it is (``run[1].csv`` is that
    file, not a pattern matching ``run1.csv``); otherwise the matches of the glob pattern
    (``data/S3/*.csv``, ``**`` for any depth), sorted. A broken link is returned as given, so
    that the reader says it is one."""
    path = Path(source)
    if path.exists() or path.is_symlink():
        return [path]
    return sorted(Path(match) for match in glob.glob(str(source), recursive=True))


def files_in(folder: Path, suffix: str) -> list[Path]:
    """Every entry under ``folder`` whose name ends with ``suffix`` in any case (``.csv`` and
    ``.CSV``), sorted; broken links and folders with that name are kept, for the reader to
    name them."""
    try:
        return sorted(p for p in folder.rglob("*") if p.name.lower().endswith(suffix.lower()))
    except OSError as error:  # a folder in it that cannot be listed
        raise InputError(
            f"{error.filename or folder}: folder cannot be read ({error.strerror or error})"
        ) from None


def checked_file(path: str | Path, what: str = "file") -> Path:
    """``path`` as a `Path` when it is an existing file; else an `InputError` naming it."""
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{path}: a folder, not a file ({what} expected)")
    if not path.is_file():
        kind = "broken link" if path.is_symlink() else "file not found"
        raise InputError(f"{path}: {kind} ({what} expected)")
    return path


def read_bytes(path: str | Path, what: str = "file") -> bytes:
    """The bytes of a file the user gave."""
    path = checked_file(path, what)
    try:
        return path.read_bytes()
    except OSError as error:
        raise InputError(f"{path}: cannot be read ({error.strerror or error})") from None


def read_text(path: str | Path, what: str = "text file") -> str:
    """A UTF-8 text file (a leading byte-order mark skipped); binary content is refused."""
    data = read_bytes(path, what)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        raise InputError(f"{path}: not a {what} (byte {error.start} is not UTF-8 text)") from None
    if "\x00" in text:
        raise InputError(f"{path}: not a {what} (it holds NUL bytes: a binary file?)")
    return text


def read_toml(path: str | Path, what: str = "TOML text file") -> dict[str, Any]:
    """A TOML file as a dictionary."""
    text = read_text(path, what if "TOML" in what else f"TOML text file ({what})")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise InputError(f"{path}: malformed TOML ({error})") from None


def refuse_unknown_keys(path: str | Path, table: dict[str, Any], known: Sequence[str]) -> None:
    """An `InputError` naming ``path`` and the top-level keys of ``table`` not in ``known``."""
    unknown = sorted(set(table) - set(known))
    if unknown:
        raise InputError(f"{path}: unknown key(s) {', '.join(unknown)}; known: {', '.join(known)}")


def read_json(path: str | Path, what: str = "JSON file") -> Any:
    """A JSON file's value (NaN and infinity, which the toolkit never writes, are refused)."""
    text = read_text(path, what)

    def refuse(constant: str) -> None:
        raise ValueError(f"{constant} is not JSON")

    try:
        return json.loads(text, parse_constant=refuse)
    except ValueError as error:  # json.JSONDecodeError is a ValueError
        raise InputError(f"{path}: malformed JSON ({error})") from None


def read_json_object(path: str | Path, what: str = "JSON file") -> dict[str, Any]:
    """A JSON file that must hold an object (a dictionary)."""
    value = read_json(path, what)
    if not isinstance(value, dict):
        raise InputError(f"{path}: expected a JSON object, got a {type(value).__name__}")
    return value


def read_csv_rows(path: str | Path, what: str = "CSV text file") -> list[list[str]]:
    """The rows of a CSV file (the header first), as text fields."""
    text = read_text(path, what)
    try:
        return list(csv.reader(io.StringIO(text, newline="")))
    except csv.Error as error:
        raise InputError(f"{path}: malformed CSV ({error})") from None


def read_npz(path: str | Path, arrays: Sequence[str]) -> dict[str, np.ndarray]:
    """Every array of a NumPy ``.npz`` file, which must hold the named ``arrays`` (no pickled
    objects are loaded)."""
    path = checked_file(path, "NumPy .npz file")
    try:
        with np.load(path, allow_pickle=False) as data:
            missing = [name for name in arrays if name not in data.files]
            if missing:
                raise InputError(f"{path}: no array {', '.join(missing)} in it")
            return {name: np.asarray(data[name]) for name in data.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as error:
        raise InputError(f"{path}: not a readable .npz file ({error})") from None
