"""A sweep's results table: ``DIR/results.parquet`` (or ``.csv``) and ``DIR/sweep.json``.

The table is rewritten atomically (`bimanual.output.write_files`: a temporary file of a unique
name, renamed over it) after every finished group of cases, so that an interrupted sweep loses
at most the groups in flight. The folder is checked when the store is made and locked while it
is open (`bimanual.sweeps.folder`): two sweeps never write one table.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..output import write_files
from .folder import RECORD, RESULTS, SweepLock, check_sweep_dir, read_record, read_table
from .spec import CASE_COLUMNS


class ResultsStore:
    """``DIR/results.parquet`` (or ``.csv``) and ``DIR/sweep.json``, rewritten atomically.

    ``ResultsStore(out)`` checks ``out`` (`check_sweep_dir`, nothing written); ``with
    store.open():`` creates and locks the folder and reads its rows. ``out=None``: the rows are
    kept in memory only.
    """

    def __init__(self, out: str | Path | None):
        self.out = check_sweep_dir(out) if out is not None else None
        self.rows: list[dict[str, Any]] = []
        try:
            import pyarrow  # noqa: F401

            self.format = "parquet"
        except ImportError:  # pragma: no cover
            self.format = "csv"

    @contextlib.contextmanager
    def open(self) -> Iterator[ResultsStore]:
        """Hold the folder's lock (a second sweep into it is refused) and read its rows."""
        if self.out is None:
            yield self
            return
        with SweepLock(self.out):
            check_sweep_dir(self.out)  # again: another sweep may have written since
            self.rows = self._read()
            yield self

    @property
    def path(self) -> Path | None:
        return None if self.out is None else self.out / f"results.{self.format}"

    def _read(self) -> list[dict[str, Any]]:
        for name in RESULTS:
            if (self.out / name).is_file():
                return read_table(self.out / name).to_dict("records")
        return []

    def check_settings(self, meta: dict[str, Any]) -> None:
        """Refuse an ``out`` folder written with other shared settings; else record them."""
        if self.out is None:
            return
        path = self.out / RECORD
        if path.is_file():
            before = read_record(path)
            old, new = before["settings"], meta["settings"]
            changed = [k for k in new if old.get(k) != new[k]]
            if changed:
                listed = ", ".join(f"{k} = {old.get(k)!r}, now {new[k]!r}" for k in changed)
                raise InputError(
                    f"--out {self.out}: it holds a sweep with other shared settings ({listed}); "
                    "only the grid may change between runs: use another --out folder"
                )
            meta = {**meta, "grids": before.get("grids", []) + meta["grids"]}
        write_files(self.out, {RECORD: json.dumps(meta, indent=2, default=str) + "\n"})

    def finished(self) -> set[str]:
        return {r["case_key"] for r in self.rows if r.get("status") != "lost"}

    def add(self, rows: list[dict[str, Any]]) -> None:
        keys = {r["case_key"] for r in rows}
        self.rows = [r for r in self.rows if r["case_key"] not in keys] + rows
        if self.out is not None:
            self._write()

    def frame(self, keys: list[str] | None = None):
        """The rows (of ``keys``, in their order) as a DataFrame; read back from the file
        when there is one, so that a fresh and a resumed sweep return the same frame."""
        import pandas as pd

        first = [*CASE_COLUMNS, "status", "message"]
        if self.out is not None and self.path.is_file() and keys is not None:
            frame = read_table(self.path)
        else:
            frame = pd.DataFrame(self.rows)
        if frame.empty:
            return pd.DataFrame(columns=first)
        if keys is not None:
            frame = frame.set_index("case_key", drop=False).loc[
                [k for k in keys if k in set(frame["case_key"])]
            ]
            frame = frame.reset_index(drop=True)
        return frame[first + [c for c in frame.columns if c not in first]]

    def _write(self) -> None:
        frame = _arrow_safe(self.frame())
        if self.format == "parquet":
            buffer = io.BytesIO()
            frame.to_parquet(buffer, index=False)
            data: str | bytes = buffer.getvalue()
        else:  # pragma: no cover
            data = frame.to_csv(index=False)
        write_files(self.out, {self.path.name: data})


def _missing(value: Any) -> bool:
    return value is None or (isinstance(value, float) and math.isnan(value))


def _arrow_safe(frame):
    """Columns of mixed Python types as text (Parquet wants one type per column)."""
    for column in [c for c in frame.columns if frame[c].dtype.kind == "O"]:
        kinds = {type(v) for v in frame[column] if not _missing(v)}
        if len(kinds) > 1 and not kinds <= {int, float, bool}:
            frame[column] = [None if _missing(v) else str(v) for v in frame[column]]
    return frame
