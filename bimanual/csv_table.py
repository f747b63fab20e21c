"""Numeric tables as CSV files: a header line, then one row of numbers per line.

Every result of the toolkit that writes a table (``solution.csv``, ``distribution.csv``) goes
through `csv_text` / `write_csv`, and every one that reads one back through `read_csv`. Numbers
are written with ``repr(float)``, the shortest text that reads back to the same double, so that a
table read back holds exactly the values written.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from .errors import InputError
from .readers import read_csv_rows


def csv_text(columns: list[str] | tuple[str, ...], rows: np.ndarray, extra=None) -> str:
    """A numeric table with a header line as CSV text (full double precision).

    ``extra`` maps further column names to per-row values written as they are (text columns).
    """
    stream = io.StringIO(newline="")
    writer = csv.writer(stream)
    writer.writerow(list(columns) + list((extra or {}).keys()))
    extra_values = list(zip(*(extra or {}).values())) if extra else None
    for i, row in enumerate(np.asarray(rows)):
        values = [repr(float(v)) for v in row]
        writer.writerow(values + (list(extra_values[i]) if extra_values else []))
    return stream.getvalue()


def write_csv(
    path: Path, columns: list[str] | tuple[str, ...], rows: np.ndarray, extra=None
) -> None:
    """Write a numeric table with a header line (full double precision)."""
    Path(path).write_text(csv_text(columns, rows, extra), newline="")


def read_csv(path: Path, required: list[str] | tuple[str, ...]) -> dict[str, np.ndarray]:
    """Read a numeric CSV with a header into columns; a missing column names the file.

    A column outside ``required`` that holds text is left out; one inside it is an `InputError`.
    """
    table = read_csv_rows(path)
    if not table:
        raise InputError(f"{path}: empty file")
    header, rows = table[0], table[1:]
    missing = [c for c in required if c not in header]
    if missing:
        raise InputError(f"{path}: missing column(s) {', '.join(missing)}")
    columns = {}
    for j, name in enumerate(header):
        try:
            columns[name] = np.array([float(row[j]) for row in rows])
        except (ValueError, IndexError):
            if name in required:
                raise InputError(
                    f"{path}: column {name!r} holds a value that is not a number"
                ) from None
    return columns
