"""A library's files: the library, its checksum and the record of what it holds, and their checks.

Beside a library ``<kind>_<key>.so`` lie ``<kind>_<key>.so.sha256`` and, while a background
compile runs, ``<kind>_<key>.so.lock`` (`bimanual.cache_locks`). The checksum file holds the
library's SHA-256 (in ``sha256sum``'s form) and, on its second line, the *record* of what the
library holds (`library_record`: the key of the problem, the CasADi version, and each
function's name and the shape, number of nonzeros and a hash of the pattern of each input and
output). `load_library` loads a library only if it matches its checksum, if its record is the
one expected and if the loaded functions have the recorded names and sparsities, so that a
library of another problem (copied over this one with its checksum, say) is never used for it.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import casadi as ca

LIBRARY_SUFFIXES = ("", ".sha256", ".lock")  # a library, its checksum and record, its lock


def file_checksum(path: Path) -> str:
    """SHA-256 of a file's bytes, in hexadecimal."""
    digest = hashlib.sha256()
    with path.open("rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def checksum_path(library: Path) -> Path:
    return library.with_name(library.name + ".sha256")


def signature(function: ca.Function) -> dict:
    """A function's name and, per input and output, ``[rows, columns, nonzeros, pattern]``."""

    def shape(sparsity: ca.Sparsity) -> list:
        pattern = hashlib.sha256(sparsity.serialize().encode()).hexdigest()[:12]
        return [sparsity.size1(), sparsity.size2(), sparsity.nnz(), pattern]

    return {
        "name": function.name(),
        "inputs": [shape(function.sparsity_in(i)) for i in range(function.n_in())],
        "outputs": [shape(function.sparsity_out(i)) for i in range(function.n_out())],
    }


def library_record(functions, key: str) -> dict:
    """What a library of ``functions`` under ``key`` holds (as its JSON reads back)."""
    record = {"key": key, "casadi": ca.__version__, "functions": [signature(f) for f in functions]}
    return json.loads(json.dumps(record))


def read_record(library: Path) -> dict | None:
    """The record in ``library``'s checksum file, or ``None`` if it has none."""
    try:
        lines = checksum_path(library).read_text().splitlines()
        record = json.loads(lines[1]) if len(lines) > 1 else None
    except (OSError, ValueError):
        return None
    return record if isinstance(record, dict) else None


def target_problem(library: Path) -> str:
    """Why ``library``'s files cannot be put in place (a folder in the way, say), or empty."""
    for path in (library.with_name(library.name + suffix) for suffix in LIBRARY_SUFFIXES):
        if path.is_dir():
            return f"{path} is a folder"
        if path.exists() and not path.is_file():
            return f"{path} is not a regular file"
    return ""


def verified(library: Path) -> bool:
    """Whether ``library`` exists and matches the checksum beside it."""
    try:
        expected = checksum_path(library).read_text().split()[0]
        return bool(expected) and file_checksum(library) == expected
    except (OSError, IndexError):
        return False


def record_mismatch(record: dict | None, expected: dict) -> str:
    """Why a library's record is not the ``expected`` one, or empty."""
    if record is None:
        return "it has no record of the problem it holds (made by an older version)"
    if record.get("key") != expected["key"]:
        return f"it holds another problem (key {record.get('key')}, not {expected['key']})"
    if record.get("casadi") != expected["casadi"]:
        return f"it was made with CasADi {record.get('casadi')}, not {expected['casadi']}"
    if record.get("functions") != expected["functions"]:
        return "its record lists other functions or shapes than those expected"
    return ""


def _shapes(found: dict) -> str:
    inputs, outputs = (
        ", ".join(f"{r}x{c}" for r, c, *_ in found[k]) for k in ("inputs", "outputs")
    )
    return f"({inputs}) -> ({outputs})"


def _functions_mismatch(loaded, expected: dict) -> str:
    """Why the functions loaded from a library are not the ``expected`` ones, or empty."""
    for function, wanted in zip(loaded, expected["functions"]):
        found = signature(function)
        if found != wanted:
            shapes = _shapes(found)
            other = "another sparsity" if shapes == _shapes(wanted) else f"not {_shapes(wanted)}"
            return f"its function {wanted['name']} is {shapes}, {other}"
    return ""


def load_library(library: Path, expected: dict) -> tuple[tuple[ca.Function, ...] | None, str]:
    """The functions of ``library`` if it holds what the record ``expected``
    (`library_record`) says, else ``None`` and why not (empty when
    there is no library). The functions are ``casadi.external`` ones (no derivatives)."""
    if not library.exists():
        return None, ""
    if not verified(library):
        return None, "it does not match its checksum (damaged)"
    mismatch = record_mismatch(read_record(library), expected)
    if mismatch:
        return None, mismatch
    try:
        loaded = tuple(ca.external(f["name"], str(library)) for f in expected["functions"])
    except RuntimeError as error:  # intact but unusable
        return None, f"it cannot be loaded ({str(error).strip().splitlines()[-1]})"
    mismatch = _functions_mismatch(loaded, expected)
    return (None, mismatch) if mismatch else (loaded, "")
