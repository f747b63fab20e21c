"""The command line in tests: as a user runs it (a subprocess), or `bimanual.cli.main` in the
test's own process (no interpreter start and no import of CasADi and Pinocchio per case).

Both give the exit status and the two streams as ``returncode``, ``stdout`` and ``stderr``, so
that a test asserts the same things of either. In the process, `main` runs with the test's
working folder set to ``cwd``, ``MPLBACKEND=Agg`` as the command sets it, an argparse exit
taken as its status, and log records of WARNING and above on ``stderr`` in the command's format
(as its ``logging.basicConfig`` writes them in a process of its own). What only a process of its
own shows stays a subprocess test: a signal (Ctrl-C), the real ``python -m bimanual.cli``,
``--help``/``--version`` and the standard output of ``--json -``.
"""

from __future__ import annotations

import logging
import os
import signal
import subprocess
import sys
from dataclasses import dataclass


@dataclass(frozen=True)
class CliResult:
    """What an in-process run gave: as `subprocess.CompletedProcess`, without ``args``."""

    returncode: int
    stdout: str
    stderr: str


def run_subprocess(*args, cwd=None, timeout=600) -> subprocess.CompletedProcess:
    """``python -m bimanual.cli ARGS`` in a process of its own, its output captured as text."""
    return subprocess.run(
        [sys.executable, "-m", "bimanual.cli", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=timeout,
    )


def start_in_session(*args, cwd) -> subprocess.Popen:
    """``python -m bimanual.cli ARGS`` started in a process and session of its own (its process
    group: what a terminal's Ctrl-C reaches), its streams piped as text; no background compile."""
    return subprocess.Popen(
        [sys.executable, "-m", "bimanual.cli", *map(str, args)],
        cwd=cwd,
        env={**os.environ, "BIMANUAL_BACKGROUND_COMPILE": "0"},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def interrupt_group(process: subprocess.Popen, timeout: float = 60) -> str:
    """SIGINT to ``process``'s group, as a terminal's Ctrl-C; its standard error once it has
    ended (the group killed if it has not ended within ``timeout`` seconds)."""
    try:
        os.killpg(process.pid, signal.SIGINT)
        _, err = process.communicate(timeout=timeout)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
    return err


def run_in_process(capsys, monkeypatch, *args, cwd=None) -> CliResult:
    """``bimanual.cli.main(ARGS)`` in this process (pytest's ``capsys`` and ``monkeypatch``)."""
    from bimanual.cli import main

    capsys.readouterr()  # what the test printed before is not the command's
    root = logging.getLogger()
    with monkeypatch.context() as patch:
        if cwd is not None:
            patch.chdir(cwd)
        patch.setenv("MPLBACKEND", "Agg")
        handler = logging.StreamHandler(sys.stderr)  # capsys's stream, as the command's own
        handler.setLevel(logging.WARNING)
        handler.setFormatter(logging.Formatter("%(message)s"))
        root.addHandler(handler)
        try:
            returncode = main([str(arg) for arg in args])
        except SystemExit as exit_:  # argparse: usage errors (status 2)
            returncode = exit_.code if isinstance(exit_.code, int) else int(bool(exit_.code))
        finally:
            root.removeHandler(handler)
    captured = capsys.readouterr()
    return CliResult(returncode, captured.out, captured.err)
