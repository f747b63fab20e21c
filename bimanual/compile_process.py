"""Making a library of compiled kernels: CasADi's C code, gcc within bounds, checksum and record.

gcc runs in a process group of its own (``start_new_session``: the terminal's Ctrl-C does not
reach it) with its address space limited to `COMPILE_MEMORY_BYTES` and its processor time to
`COMPILE_TIMEOUT_S` (``setrlimit``: ``cc1`` inherits both), and is waited for at most
`COMPILE_TIMEOUT_S` of wall time. On a timeout, and on ``KeyboardInterrupt`` or ``SystemExit``
while it runs (SIGTERM raises ``SystemExit`` during the compile, where no other handler is
set), its whole group is killed, so that no ``cc1`` outlives the compile. The files are made in
a private build folder (``.build-<owner>.*``, `bimanual.cache_locks`), which is removed however
the compile ends, and moved into place library first, checksum second.

The checksum file ``<library>.sha256`` holds the library's SHA-256 and, on its second line, the
record of what it holds (the key, the CasADi version, each function's name and sparsities:
`bimanual.library_files`), so that a reader can tell a library of another problem from the one
it expects.
"""

from __future__ import annotations

import contextlib
import functools
import json
import os
import re
import resource
import shutil
import signal
import subprocess
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path

import casadi as ca

from .cache_locks import remove_stale_builds, this_process
from .library_files import checksum_path, file_checksum, library_record, target_problem

COMPILER_FLAGS = ("-O1",)
COMPILE_TIMEOUT_S = 600  # wall and processor time of one gcc run [s] (default kernels: ~5 s)
COMPILE_MEMORY_BYTES = 4 << 30  # address space of gcc and each of its processes [bytes]


def compiler() -> str | None:
    return shutil.which(os.environ.get("CC", "gcc")) or shutil.which("cc")


@contextlib.contextmanager
def terminate_raises() -> Iterator[None]:
    """Within the block, SIGTERM raises ``SystemExit`` (so that ``finally`` blocks run), where
    it would end the process without them (the main thread, no handler of the caller's)."""
    if (
        threading.current_thread() is not threading.main_thread()
        or signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL
    ):
        yield
        return

    def handler(signum, frame):
        raise SystemExit(128 + signum)

    signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _limits() -> list[tuple[int, tuple[int, int]]]:
    """The soft limits of `COMPILE_MEMORY_BYTES` and `COMPILE_TIMEOUT_S` (within the hard ones)."""
    limits = []
    for which, value in (
        (resource.RLIMIT_AS, COMPILE_MEMORY_BYTES),
        (resource.RLIMIT_CPU, COMPILE_TIMEOUT_S),
    ):
        hard = resource.getrlimit(which)[1]
        limits.append(
            (which, (value if hard == resource.RLIM_INFINITY else min(value, hard), hard))
        )
    return limits


def _apply_limits(limits) -> None:  # in the child, between fork and exec
    for which, values in limits:
        resource.setrlimit(which, values)


def kill_group(process: subprocess.Popen) -> None:
    """Kill ``process``'s whole group (it leads one of its own) and reap it."""
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    for stream in (process.stdout, process.stderr):
        if stream is not None:
            stream.close()


def run_compiler(command: list[str]) -> tuple[int, str]:
    """Run ``command`` within the bounds (see the module): its exit status and standard error.

    ``subprocess.TimeoutExpired`` after `COMPILE_TIMEOUT_S`; an interrupt is passed on. Either
    way its process group is killed first.
    """
    process = subprocess.Popen(
        command,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        preexec_fn=functools.partial(_apply_limits, _limits()),
    )
    try:
        with terminate_raises():
            _, stderr = process.communicate(timeout=COMPILE_TIMEOUT_S)
    except BaseException:
        kill_group(process)
        raise
    return process.returncode, stderr


def _first_line(text: str) -> str:
    text = text.strip()
    return text.splitlines()[0] if text else "no reason given"


def _failure(what: str, compiler_path: str, status: int, stderr: str) -> str:
    reason = next(
        (line for line in stderr.splitlines() if "error" in line.lower()), _first_line(stderr)
    )
    text = f"compiling {what} failed ({Path(compiler_path).name} exit status {status}: "
    text += f"{reason.strip()})"
    if status < 0 or re.search(r"memory|signal|killed", stderr, re.IGNORECASE):
        text += f"; the compiler's memory is limited to {COMPILE_MEMORY_BYTES >> 20} MiB"
    return text


def build_library(functions, library: Path, what: str = "the NLP", key: str | None = None) -> str:
    """Generate the C code of the CasADi ``functions`` and compile it into ``library`` (with
    its checksum and the record of ``key``, by default the key in its name ``<kind>_<key>.so``);
    ``what`` names them in a failure.

    Returns an empty string on success, else why it failed (a folder where the library goes
    is found before gcc runs). ``KeyboardInterrupt`` and ``SystemExit`` are passed on, once the
    compiler and the build folder are gone.
    """
    functions = tuple(functions)
    compiler_path = compiler()
    if compiler_path is None:
        return "no C compiler found"
    problem = target_problem(library)
    if problem:
        return f"cannot write {what} into the cache ({problem})"
    key = key if key is not None else library.name.removesuffix(".so").partition("_")[2]
    remove_stale_builds(library.parent)
    try:
        build = Path(tempfile.mkdtemp(dir=library.parent, prefix=this_process().prefix()))
    except OSError as error:
        return f"cannot make a build folder in {library.parent} ({error.strerror or error})"
    with terminate_raises():  # a SIGTERM during the compile still removes the build folder
        return _build(functions, library, what, key, compiler_path, build)


def _build(functions, library: Path, what: str, key: str, compiler_path: str, build: Path) -> str:
    try:
        try:
            generator = ca.CodeGenerator("nlp.c", {"with_header": False})
            for function in functions:
                generator.add(function)
            source = Path(generator.generate(str(build) + os.sep))
        except RuntimeError as error:
            return f"CasADi cannot generate C code for {what} ({_first_line(str(error))})"
        partial = build / "nlp.so"
        command = [compiler_path, "-fPIC", "-shared", *COMPILER_FLAGS, str(source)]
        try:
            status, stderr = run_compiler([*command, "-o", str(partial), "-lm"])
        except subprocess.TimeoutExpired:
            return f"compiling {what} failed (stopped at the time limit, {COMPILE_TIMEOUT_S} s)"
        except (OSError, subprocess.SubprocessError) as error:
            return f"compiling {what} failed ({error})"
        if status != 0 or not partial.is_file():
            return _failure(what, compiler_path, status, stderr)
        checksum = build / "nlp.so.sha256"
        record = json.dumps(library_record(functions, key), sort_keys=True)
        checksum.write_text(f"{file_checksum(partial)}  {library.name}\n{record}\n")
        # library first, then its checksum: a reader in between sees a mismatch and rebuilds
        partial.replace(library)
        checksum.replace(checksum_path(library))
    except OSError as error:
        return f"cannot write {what} into {library.parent} ({error.strerror or error})"
    finally:
        shutil.rmtree(build, ignore_errors=True)
    return ""
