"""A sweep's folder: checked before the work, locked while a sweep writes into it.

``DIR`` holds ``results.parquet`` (or ``results.csv``), ``sweep.json``, ``cases/`` and the
toolkit's marker `bimanual.output.MARKER`. A sweep folder is resumable, so an existing one is
a valid ``--out`` (`check_sweep_dir`), and so is a new or empty folder or another folder the
toolkit wrote (files are only added to it: `bimanual.output.check_output_dir` with
``replace=False``). A folder of sweep files without the marker (written before the marker
existed) counts as a sweep folder too. Refused, with an `InputError` naming the file and what
to do: a results table or ``sweep.json`` that cannot be read, and whatever
`check_output_dir` refuses (a file, someone else's folder, a folder that cannot be written).

One sweep at a time writes into a folder: `SweepLock` holds an OS file lock (the `filelock`
package, ``DIR/.sweep.lock``; the system releases it when the process ends, killed or not)
for the whole sweep. A second sweep into the same folder is **refused at once**, naming the
process that holds it (``DIR/.sweep.owner``), rather than waiting: a sweep may run for hours,
and a command that hangs without a word is worse than one that says why it stopped.
"""

from __future__ import annotations

import contextlib
import json
import os
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..output import MARKER, SWEEP_RECORD, check_output_dir, write_text
from ..writable import looks_writable

RESULTS = ("results.parquet", "results.csv")
RECORD = SWEEP_RECORD
LOCK = ".sweep.lock"
OWNER = ".sweep.owner"
_NAMES = {*RESULTS, RECORD, "cases", LOCK, OWNER, MARKER}
_PARTIALS = tuple(f".{name}." for name in (*RESULTS, RECORD, OWNER))  # temporary files


def _reason(error: BaseException) -> str:
    """An exception as one short line."""
    text = " ".join(str(error).split()) or type(error).__name__
    return text if len(text) <= 160 else text[:157] + "..."


def read_table(path: Path, option: str = "--out"):
    """The results table at ``path`` as a DataFrame; one that cannot be read is an `InputError`
    naming the file and the way out."""
    import pandas as pd

    try:
        frame = pd.read_parquet(path) if path.suffix == ".parquet" else pd.read_csv(path)
        missing = sorted({"case_key", "status"} - set(frame.columns))
        if missing:
            raise ValueError(f"no column {', '.join(missing)}")
    except Exception as error:  # noqa: BLE001 - pyarrow, pandas and the OS raise their own
        raise InputError(
            f"{option} {path.parent}: {path} is not a readable results table ({_reason(error)}); "
            "move it aside and re-run to start the sweep afresh, or give another folder"
        ) from None
    return frame


def read_record(path: Path, option: str = "--out") -> dict[str, Any]:
    """``sweep.json`` (the shared settings and the grids run so far); one that cannot be read
    is an `InputError` naming the file and the way out."""
    try:
        data = json.loads(path.read_text())
        if not isinstance(data, dict) or not isinstance(data.get("settings"), dict):
            raise ValueError("no table of settings")
        if not isinstance(data.get("grids", []), list):
            raise ValueError("grids is not a list")
    except (OSError, UnicodeDecodeError, ValueError) as error:
        raise InputError(
            f"{option} {path.parent}: {path} is not a sweep record ({_reason(error)}); delete it "
            "to resume without the check of the shared settings, or give another folder"
        ) from None
    return data


def _holds_only_sweep_files(folder: Path) -> bool:
    return all(
        entry.name in _NAMES or entry.name.startswith(_PARTIALS) for entry in folder.iterdir()
    )


def check_sweep_dir(out: str | Path, option: str = "--out") -> Path:
    """Check that a sweep can write into ``out`` (before any work; nothing is written).

    Raises:
        InputError: ``out`` is a file, someone else's folder (not empty, no marker), not
            writable or under a folder that is not; its results table or ``sweep.json``
            cannot be read.
    """
    out = Path(out)
    if out.is_dir() and not (out / MARKER).exists() and _holds_only_sweep_files(out):
        if not looks_writable(out):  # a sweep folder from before the marker
            raise InputError(f"{option} folder {out} is not writable")
    else:
        check_output_dir(out, option, replace=False)
    if out.is_dir():
        for name in (*RESULTS, RECORD):
            path = out / name
            if path.exists() and not path.is_file():
                raise InputError(f"{option} {out}: {path} is not a file; move it aside")
        for name in RESULTS:
            if (out / name).is_file():
                read_table(out / name, option)
        if (out / RECORD).is_file():
            read_record(out / RECORD, option)
    return out


class SweepLock:
    """``with SweepLock(out):`` creates ``out`` and holds its lock, or refuses at once.

    Raises:
        InputError: another process holds the lock (its pid in the message), or the folder
            cannot be created or locked.
    """

    def __init__(self, out: Path, option: str = "--out"):
        self.out, self.option = Path(out), option
        self._lock = None

    def __enter__(self) -> SweepLock:
        from filelock import FileLock, Timeout

        try:
            self.out.mkdir(parents=True, exist_ok=True)
            lock = FileLock(str(self.out / LOCK), timeout=0)
            lock.acquire()
        except Timeout:
            holder = _owner(self.out)
            raise InputError(
                f"{self.option} {self.out} is in use by another sweep "
                f"({f'pid {holder}' if holder else 'pid unknown'}); "
                "wait for it to end or give another folder"
            ) from None
        except OSError as error:
            raise InputError(
                f"{self.option} {self.out}: cannot create or lock the folder ({_reason(error)})"
            ) from None
        self._lock = lock
        try:
            write_text(self.out / OWNER, f"{os.getpid()}\n")
        except BaseException:
            lock.release()
            raise
        return self

    def __exit__(self, *exc_info) -> None:
        if _owner(self.out) == str(os.getpid()):
            with contextlib.suppress(OSError):
                (self.out / OWNER).unlink()
        self._lock.release()


def _owner(out: Path) -> str:
    """The pid written by the process that holds the lock ("" if none can be read)."""
    try:
        text = (out / OWNER).read_text().strip()
    except (OSError, UnicodeDecodeError):
        return ""
    return text if text.isdigit() else ""
