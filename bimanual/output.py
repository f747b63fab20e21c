"""Safe result files: output checks before the work starts, and atomic writes.

Every command that writes results follows five rules, and this module holds them once:

1. **Check before the work.** `check_output_dir` and `check_output_file` reject, with an
   `InputError` naming the option, an output that could not be written anyway (an existing file
   where a folder goes, a folder where a file goes, a missing or read-only parent) or that must not
   be replaced (a folder the toolkit did not write, the working directory or one of its parents),
   so that a long solve is never wasted on a bad path and nothing of the user's is deleted.
2. **Replace only what the toolkit wrote.** A result folder holds the marker file `MARKER`;
   `replace_dir` replaces an existing folder only when it holds the marker (or is empty).
3. **Atomic.** `replace_dir` builds the new folder as a hidden sibling and renames it into place
   at the end; `write_text` and `write_files` write each file to a temporary sibling and rename it.
   A failure or a Ctrl-C before the end leaves the earlier result as it was and removes the
   temporary files (also those of a run that was killed, once its process is gone).
4. **A failure never replaces a success.** The marker records whether the run succeeded;
   `destination` sends a run that failed (a solve that did not converge, an analysis with no
   trial) beside an earlier result that succeeded, into ``<out>.failed``.
5. **One swap at a time.** The rename that replaces a folder holds an ``flock`` on its parent
   folder, so that two runs finishing at once into one folder each replace it whole.

Writability is tried (a file created and removed), never inferred from permission bits, which
say nothing of a read-only mount, ``/proc``, or a process running as root.

Typical use, in a command::

    out = check_output_dir(args.out, "--out")           # before solving
    json_path = check_output_file(args.json, "--json")  # None, "-" or a Path
    ...                                                 # the long work
    target = destination(out, succeeded)                # ``out``, or beside a success
    with replace_dir(target, succeeded=succeeded) as folder:  # a temporary sibling
        result.save_files(folder)                       # write freely into it
    # here ``target`` holds the new files and the marker; on an exception the old one is kept
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import shutil
import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path

from .errors import InputError
from .writable import can_write_in, check_name_length, looks_writable

MARKER = ".bimanual-result"
"""Name of the marker file in every folder the toolkit writes."""

SWEEP_RECORD = "sweep.json"
"""The file that makes a folder a sweep's: never replaced by another command's result."""
_PARTIAL = ".partial-"
_OLD = ".old-"


def _describe(option: str) -> str:
    return f"{option} " if option else ""


COMMANDS_SHARING = {"distribute": {"solve"}}
"""Commands that add their files to another command's folder (distribute: a solve's)."""


def is_toolkit_dir(path: str | Path) -> bool:
    """Whether ``path`` is a folder written by the toolkit: it holds the `MARKER` file."""
    return (Path(path) / MARKER).is_file()


def _marker_field(path: str | Path, key: str) -> str | None:
    """The value of ``key: value`` in ``path``'s marker (None: no marker, or not recorded)."""
    try:
        text = (Path(path) / MARKER).read_text(errors="replace")
    except OSError:
        return None
    for line in text.splitlines():
        if line.startswith(f"{key}: "):
            return line.split(": ", 1)[1].strip() or None
    return None


def written_by(path: str | Path) -> str | None:
    """The command whose result ``path`` holds, as its marker records it (None: not recorded)."""
    return _marker_field(path, "command")


def _check_same_command(path: Path, option: str, command: str | None) -> None:
    other = written_by(path) if command else None
    if other and other != command and other not in COMMANDS_SHARING.get(command, ()):
        raise InputError(
            f"{_describe(option)}{path} holds the result of bimanual {other}, which bimanual "
            f"{command} does not replace; give another folder"
        )


def _contains_working_directory(path: Path) -> bool:
    try:
        here = Path.cwd().resolve()
    except OSError:  # the working directory is gone
        return False
    target = path.resolve()
    return here == target or target in here.parents


def _check_parent(path: Path, option: str) -> None:
    parent = path.resolve().parent if path.name else path.resolve()
    if not parent.exists():
        # folders are created on the way (like mkdir -p) as long as the nearest existing one is
        # writable and no file stands in the way
        ancestor = parent
        while not ancestor.exists():
            ancestor = ancestor.parent
        if not ancestor.is_dir():
            raise InputError(f"{_describe(option)}{path}: {ancestor} is a file, not a folder")
        parent = ancestor
    elif not parent.is_dir():
        raise InputError(f"{_describe(option)}{path}: {parent} is a file, not a folder")
    if not can_write_in(parent):
        raise InputError(
            f"{_describe(option)}{path} cannot be created: folder {parent} is not writable"
        )


def check_output_dir(
    path: str | Path, option: str = "--out", replace: bool = True, command: str | None = None
) -> Path:
    """Check that a result folder can be written at ``path``; returns it as a `Path`.

    Args:
        path: the folder.
        option: the name of the option or argument, for the messages.
        replace: the whole folder will be replaced (`replace_dir`); else files are only added to
            it (`write_files`), which any existing folder the toolkit wrote allows.

    Raises:
        InputError: ``path`` is a file; it is the working directory or holds it; it is a
            non-empty folder without the `MARKER` (not written by the toolkit); it or its parent
            is not writable.
    """
    if str(path).strip() in ("", "-"):  # Path("") would be the working directory
        raise InputError(f"{_describe(option)}needs a folder name, got {str(path)!r}")
    path = Path(path)
    check_name_length(path, option)
    if path.exists() and not path.is_dir():
        raise InputError(f"{_describe(option)}{path} is an existing file, not a folder")
    if path.is_dir():
        if replace and _contains_working_directory(path):
            raise InputError(
                f"{_describe(option)}{path} is the working directory or holds it; "
                "give a new folder for the results"
            )
        if replace and (path / SWEEP_RECORD).is_file():
            raise InputError(
                f"{_describe(option)}{path} holds a sweep, which only bimanual sweep adds to "
                "(its rows would be lost); give another folder"
            )
        if any(path.iterdir()) and not is_toolkit_dir(path):
            raise InputError(
                f"{_describe(option)}{path} exists and was not written by bimanual (no {MARKER} "
                "file in it); give a new or empty folder, or remove it yourself"
            )
        _check_same_command(path, option, command)
        if not replace and not looks_writable(path):  # files are added into it
            raise InputError(f"{_describe(option)}folder {path} is not writable")
    _check_parent(path, option)  # a replaced folder is built beside it, in its parent
    return path


def check_output_file(path: str | Path | None, option: str = "--json") -> Path | str | None:
    """Check that a file can be written at ``path`` (``"-"`` is standard output, kept as is).

    Raises:
        InputError: ``path`` is a folder, its folder does not exist or is not writable, or the
            file exists and is read-only.
    """
    if path is None or str(path) == "-":
        return path
    if str(path).strip() == "":
        raise InputError(f"{_describe(option)}needs a file name")
    path = Path(path)
    check_name_length(path, option)
    if path.is_dir():
        raise InputError(f"{_describe(option)}{path} is a folder, not a file")
    parent = path.resolve().parent
    if not parent.is_dir():
        raise InputError(f"{_describe(option)}{path}: folder {parent} does not exist")
    if not can_write_in(parent):
        raise InputError(f"{_describe(option)}{path}: folder {parent} is not writable")
    if path.exists() and not os.access(path, os.W_OK):
        raise InputError(f"{_describe(option)}{path} exists and is read-only")
    return path


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # pragma: no cover (someone else's process)
        return True
    return True


def remove_stale_partials(path: str | Path) -> None:
    """Remove temporary siblings of ``path`` left by a run that was killed (its process is gone)."""
    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        return
    for prefix in (f".{path.name}{_PARTIAL}", f".{path.name}{_OLD}"):
        for entry in parent.glob(f"{prefix}*"):
            pid_text = entry.name[len(prefix) :].split(".", 1)[0]
            if pid_text.isdigit() and not _pid_alive(int(pid_text)):
                _remove(entry)


def _remove(entry: Path) -> None:
    if entry.is_dir() and not entry.is_symlink():
        shutil.rmtree(entry, ignore_errors=True)
    else:
        with contextlib.suppress(FileNotFoundError):
            entry.unlink()


@contextlib.contextmanager
def replace_dir(
    path: str | Path, option: str = "--out", succeeded: bool = True, command: str | None = None
) -> Iterator[Path]:
    """A temporary sibling folder that replaces ``path`` when the block ends without error.

    The folder gets the `MARKER`, which records whether the run ``succeeded``. An existing
    ``path`` is replaced only if the toolkit wrote it (checked again here, by
    `check_output_dir`). On any exception, Ctrl-C included, the temporary folder is removed and
    ``path`` keeps its earlier content. The swap itself holds a lock on the parent folder, so
    that two runs finishing at once into one ``path`` each replace it whole, one after the
    other. A failed run should not replace a result that succeeded: give it `destination`.
    """
    path = check_output_dir(path, option, command=command)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_partials(path)
    partial = Path(
        tempfile.mkdtemp(prefix=f".{path.name}{_PARTIAL}{os.getpid()}.", dir=path.parent)
    )
    try:
        yield partial
        _write_marker(partial, succeeded, command)
        os.chmod(partial, 0o777 & ~_umask())
        with _locked(path.parent):
            _swap(partial, path)
    finally:
        if partial.exists():
            _remove(partial)


def _swap(partial: Path, path: Path) -> None:
    """Rename ``partial`` to ``path``, the earlier ``path`` removed once the new one is in."""
    if not path.exists():
        partial.rename(path)
        return
    if any(path.iterdir()) and not is_toolkit_dir(path):  # someone else's, made meanwhile
        raise InputError(f"{path} was created by someone else during the run; not replaced")
    old = path.with_name(f".{path.name}{_OLD}{os.getpid()}")
    _remove(old)
    path.rename(old)
    try:
        partial.rename(path)
    except BaseException:
        old.rename(path)  # put the earlier result back
        raise
    _remove(old)


@contextlib.contextmanager
def _locked(folder: Path) -> Iterator[None]:
    """An exclusive lock (``flock``) on ``folder`` itself: no lock file is left behind."""
    descriptor = os.open(folder, os.O_RDONLY)
    try:
        fcntl.flock(descriptor, fcntl.LOCK_EX)
        yield
    finally:
        os.close(descriptor)  # closing releases the lock


def _write_marker(folder: Path, succeeded: bool, command: str | None = None) -> None:
    status = "succeeded" if succeeded else "failed"
    lines = ["written by bimanual; the folder may be replaced by it", f"status: {status}"]
    if command:
        lines.append(f"command: {command}")
    (folder / MARKER).write_text("\n".join(lines) + "\n")


def holds_success(path: str | Path) -> bool:
    """Whether ``path`` is a toolkit folder whose run succeeded (or whose status is unknown:
    a folder written before the marker recorded it, unless its ``summary.json`` says so)."""
    path = Path(path)
    if not path.is_dir() or not is_toolkit_dir(path):
        return False
    status = _marker_field(path, "status")
    if status is not None:
        return status == "succeeded"
    try:
        status = json.loads((path / "summary.json").read_text()).get("status", "solved")
    except (OSError, ValueError, AttributeError):
        return True
    return status == "solved"


def destination(
    path: str | Path, succeeded: bool, option: str = "--out", command: str | None = None
) -> Path:
    """Where a run writes its result: ``path``, unless the run failed and ``path`` holds a
    result that succeeded; then beside it, ``<path>.failed`` (checked as ``path`` was), so that
    a failed or refused run never replaces a result that solved."""
    path = Path(path)
    if succeeded or not holds_success(path):
        return path
    return check_output_dir(path.with_name(path.name + ".failed"), option, command=command)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_files(
    folder: str | Path, files: Mapping[str, str | bytes], command: str | None = None
) -> None:
    """Write several files into ``folder`` all or none: every temporary file first, then renames.

    The folder is created if needed and gets the `MARKER` (the toolkit wrote into it).
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    written: list[tuple[Path, Path]] = []
    try:
        for name, content in files.items():
            target = folder / name
            written.append((_temporary_copy(target, content), target))
        for temporary, target in written:
            os.replace(temporary, target)
        if not (folder / MARKER).exists():
            _write_marker(folder, succeeded=True, command=command)
    finally:
        for temporary, _ in written:
            if temporary.exists():
                temporary.unlink()


def write_text(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary sibling and a rename (atomic)."""
    path = Path(path)
    temporary = _temporary_copy(path, text)
    try:
        os.replace(temporary, path)
    finally:
        if temporary.exists():
            temporary.unlink()


def _temporary_copy(target: Path, content: str | bytes) -> Path:
    descriptor, name = tempfile.mkstemp(
        prefix=f".{target.name}{_PARTIAL}{os.getpid()}.", dir=target.parent
    )
    temporary = Path(name)
    try:
        with os.fdopen(descriptor, "wb") as stream:
            stream.write(content.encode() if isinstance(content, str) else content)
        os.chmod(temporary, 0o666 & ~_umask())
    except BaseException:
        temporary.unlink()
        raise
    return temporary
