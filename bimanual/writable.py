"""Whether a path can be written: tried, or read from the file system, never guessed."""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

from .errors import InputError

MAX_NAME_BYTES = 200
"""Longest file or folder name written (the file systems' 255, less the temporary sibling's
``.<name>.partial-<pid>.<random>``)."""


def check_name_length(path: Path, option: str) -> None:
    """Refuse a path with a name the file system cannot take beside its temporary sibling."""
    longest = max((len(part.encode()) for part in path.parts), default=0)
    if longest > MAX_NAME_BYTES:
        raise InputError(
            f"{option + ' ' if option else ''}has a name of {longest} bytes; at most {MAX_NAME_BYTES}"
        )


def can_write_in(folder: Path) -> bool:
    """Whether a file can be created in ``folder``: tried, not inferred from the permission
    bits (which say nothing of a read-only mount, ``/proc``, or a process running as root)."""
    try:
        times = os.stat(folder)
        descriptor, name = tempfile.mkstemp(prefix=".bimanual-probe-", dir=folder)
    except OSError:
        return False
    os.close(descriptor)
    os.unlink(name)
    with contextlib.suppress(OSError):  # the probe leaves the folder as it was, mtime included
        os.utime(folder, ns=(times.st_atime_ns, times.st_mtime_ns))
    return True


def looks_writable(folder: Path) -> bool:
    """Whether files can be added to an existing ``folder``, without writing into it: its
    permission bits, and a file system that is not mounted read-only."""
    return os.access(folder, os.W_OK | os.X_OK) and not os.statvfs(folder).f_flag & os.ST_RDONLY
