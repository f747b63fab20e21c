"""A sweep's results table: ``DIR/results.parquet`` (or ``.csv``) and ``DIR/sweep.json``.

The table is rewritten atomically (a temporary file renamed over it) after every finished group
of cases, so that an interrupted sweep loses at most the groups in flight.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from ..errors import InputError
from .spec import CASE_COLUMNS


class ResultsStore:
    """``DIR/results.parquet`` (or ``.csv``) and ``DIR/sweep.json``, rewritten atomically."""

    def __init__(self, out: str | Path | None):
        self.out = Path(out) if out is not None else None
        self.rows: list[dict[str, Any]] = []
        try:
            import pyarrow  # noqa: F401

            self.format = "parquet"
        except ImportError:  # pragma: no cover
            self.format = "csv"
        if self.out is not None:
            self.out.mkdir(parents=True, exist_ok=True)
            self.rows = self._read()

    @property
    def path(self) -> Path | None:
        return None if self.out is None else self.out / f"results.{self.format}"

    def _read(self) -> list[dict[str, Any]]:
        import pandas as pd

        for fmt in ("parquet", "csv"):
            path = self.out / f"results.{fmt}"
            if path.is_file():
                frame = pd.read_parquet(path) if fmt == "parquet" else pd.read_csv(path)
                return frame.to_dict("records")
        return []

    def check_settings(self, meta: dict[str, Any]) -> None:
        """Refuse an ``out`` folder written with other shared settings; else record them."""
        if self.out is None:
            return
        path = self.out / "sweep.json"
        if path.is_file():
            before = json.loads(path.read_text())
            old, new = before["settings"], meta["settings"]
            changed = [k for k in new if old.get(k) != new[k]]
            if changed:
                listed = ", ".join(f"{k} = {old.get(k)!r}, now {new[k]!r}" for k in changed)
                raise InputError(
                    f"--out {self.out}: it holds a sweep with other shared settings ({listed}); "
                    "only the grid may change between runs: use another --out folder"
                )
            meta = {**meta, "grids": before.get("grids", []) + meta["grids"]}
        _write_text(path, json.dumps(meta, indent=2, default=str) + "\n")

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
            frame = (
                pd.read_parquet(self.path) if self.format == "parquet" else pd.read_csv(self.path)
            )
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
        partial = self.path.with_name(f".{self.path.name}.partial")
        if self.format == "parquet":
            frame.to_parquet(partial, index=False)
        else:  # pragma: no cover
            frame.to_csv(partial, index=False)
        partial.replace(self.path)


def _missing(value: Any) -> bool:
    return value is None or (isinstance(value, float) and math.isnan(value))


def _arrow_safe(frame):
    """Columns of mixed Python types as text (Parquet wants one type per column)."""
    for column in [c for c in frame.columns if frame[c].dtype.kind == "O"]:
        kinds = {type(v) for v in frame[column] if not _missing(v)}
        if len(kinds) > 1 and not kinds <= {int, float, bool}:
            frame[column] = [None if _missing(v) else str(v) for v in frame[column]]
    return frame


def _write_text(path: Path, text: str) -> None:
    partial = path.with_name(f".{path.name}.partial")
    partial.write_text(text)
    partial.replace(path)
