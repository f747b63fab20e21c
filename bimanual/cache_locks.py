"""Who owns a lock or a build folder of the library cache, and whether that owner still runs.

A process is named by its id, its start time and its host (`Owner`): a process id alone is
reused by the system once its process is gone, so an owner runs only if a process of that id
runs on this host *and* started at the recorded time (field 22 of ``/proc/<pid>/stat``, in
clock ticks since boot; a zombie does not run). The owner of another host cannot be asked: its
lock or folder is taken for live until it is `LOCK_STALE_S` old.

A lock file ``<file>.lock`` (``nlp_<key>.so.lock``) names, as JSON, the process that makes
``<file>``, which has a path to ``<file>`` among its arguments (``python -m bimanual.nlp_cache
<file>``). It is stale, and taken over at once, when that process does not run, when the
process of that id is another (another start time, or no ``<file>`` among its arguments:
``echo 1 > ...lock`` names the init process), when it cannot be read or parsed, or when it is
older than `LOCK_STALE_S`. A lock is taken and released under a guard (``flock`` on
``<cache>/.locks``, held while the compiling process is started, released by the kernel if its
holder dies), so that two processes that both find a lock stale do not both take it. A build
folder (``.build-<pid>.<start>.<host>.*``) names its owner in its name, and is removed by the
next compile once that owner does not run (`remove_stale_builds`).
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import shutil
import socket
import subprocess
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass
from pathlib import Path

LOCK_STALE_S = 900  # a lock older than this is stale even if its process runs [s]
CHILDREN: dict[int, subprocess.Popen] = {}  # background compiles started by this process


def process_start(pid: int) -> str | None:
    """Start time of process ``pid`` (clock ticks since boot, as text), or ``None`` if no such
    process runs (a zombie does not); ``""`` where ``/proc`` does not tell."""
    if pid in CHILDREN:
        CHILDREN[pid].poll()  # reaps this process's own finished compiles
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        if Path("/proc/self/stat").exists():
            return None
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return None
        except PermissionError:
            pass
        return ""
    except OSError:
        return None
    fields = stat[stat.rindex(")") + 2 :].split()  # after the command name, which may hold spaces
    return None if fields[0] in ("Z", "X") else fields[19]


def _host() -> str:
    return hashlib.sha256(socket.gethostname().encode()).hexdigest()[:8]


@dataclass(frozen=True)
class Owner:
    """A process: its id, start time (`process_start`) and host (a hash of its name)."""

    pid: int
    start: str
    host: str

    @classmethod
    def of(cls, pid: int) -> Owner | None:
        """The owner that process ``pid`` of this host is (``None`` if it does not run)."""
        start = process_start(pid)
        return None if start is None else cls(pid, start, _host())

    def runs(self) -> bool:
        """Whether this process runs (on another host: assumed, until its lock is stale)."""
        if self.host != _host():
            return True
        start = process_start(self.pid)
        return start is not None and (start == self.start or "" in (start, self.start))

    def prefix(self) -> str:
        """The name of this owner's build folders, up to the random part."""
        return f".build-{self.pid}.{self.start}.{self.host}."


def this_process() -> Owner:
    owner = Owner.of(os.getpid())
    assert owner is not None
    return owner


def _read_owner(lock: Path) -> Owner | None:
    """The owner a lock names, or ``None`` if it cannot be read or parsed."""
    try:
        data = json.loads(lock.read_text())
        return Owner(int(data["pid"]), str(data["start"]), str(data["host"]))
    except (OSError, ValueError, KeyError, TypeError):
        return None


def wait_for_exec(process, path: Path, timeout: float = 2.0) -> None:
    """Wait (at most ``timeout`` seconds) until the just-started ``process`` (a
    ``subprocess.Popen``) names ``path`` among its arguments, or ends: until it has exec'd, its
    arguments are its parent's, and a lock naming it would be judged stale (`lock_is_live`)."""
    deadline = time.monotonic() + timeout
    while not _names(process.pid, path) and process.poll() is None:
        if time.monotonic() > deadline:
            return
        time.sleep(0.001)


def _names(pid: int, path: Path) -> bool:
    """Whether process ``pid`` has a path to a file named as ``path`` among its arguments (the
    folder may be spelt another way); true where it cannot be told."""
    try:
        arguments = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except OSError:
        return not Path("/proc/self/cmdline").exists()
    return os.fsencode(path.name) in (os.path.basename(argument) for argument in arguments)


def lock_is_live(lock: Path) -> bool:
    """Whether ``lock`` (``<file>.lock``) is younger than `LOCK_STALE_S` and names a running
    owner that has a path to ``<file>`` among its arguments (the compile of that file)."""
    owner = _read_owner(lock)
    try:
        age = time.time() - lock.stat().st_mtime
    except OSError:
        return False
    if owner is None or age > LOCK_STALE_S or not owner.runs():
        return False
    return owner.host != _host() or _names(owner.pid, lock.with_suffix(""))


@contextlib.contextmanager
def _guard(folder: Path) -> Iterator[None]:
    descriptor = os.open(folder / ".locks", os.O_CREAT | os.O_RDWR, 0o644)
    try:
        fcntl.flock(descriptor, fcntl.LOCK_EX)
        yield
    finally:
        os.close(descriptor)  # releases the flock


def take_lock(lock: Path, start: Callable[[], Owner], others: str = "") -> Owner | None:
    """Unless a live lock is at ``lock`` (or, with ``others``, a glob pattern, at any path of
    that pattern in its folder), call ``start`` (which starts the holder, a process with the
    locked file among its arguments) and make the owner it returns hold ``lock``, a stale lock
    replaced; that owner, or ``None``. ``OSError`` when the lock cannot be written."""
    with _guard(lock.parent):
        if lock_is_live(lock):
            return None
        if others and any(lock_is_live(path) for path in lock.parent.glob(others)):
            return None
        owner = start()
        lock.unlink(missing_ok=True)
        partial = lock.with_name(f".{lock.name}.{os.getpid()}")
        partial.write_text(json.dumps({**asdict(owner), "time": time.time()}) + "\n")
        try:
            os.link(partial, lock)  # whole at once: a reader never sees it half written
        finally:
            partial.unlink(missing_ok=True)
        return owner


def release_lock(lock: Path, holder: Owner) -> None:
    """Remove ``lock`` if ``holder`` holds it (a lock taken over since is left alone)."""
    with contextlib.suppress(OSError), _guard(lock.parent):
        if _read_owner(lock) == holder:
            lock.unlink()


def _build_owner(build: Path) -> Owner | None:
    """The owner a build folder's name gives, or ``None`` for a name of another form."""
    parts = build.name.removeprefix(".build-").split(".")
    if len(parts) < 4 or not parts[0].isdigit():
        return None
    return Owner(int(parts[0]), parts[1], parts[2])


def remove_stale_builds(folder: Path) -> None:
    """Remove the ``.build-*`` folders whose owner does not run (left by killed compiles) and
    those older than `LOCK_STALE_S` (as a lock: of another host, or named by older versions)."""
    for build in folder.glob(".build-*"):
        owner = _build_owner(build)
        try:
            old = time.time() - build.stat().st_mtime > LOCK_STALE_S
        except OSError:
            continue
        if old or (owner is not None and not owner.runs()):
            shutil.rmtree(build, ignore_errors=True)
