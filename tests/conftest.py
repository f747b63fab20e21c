"""Shared fixtures: the default system is built once per test session."""

from __future__ import annotations

import os
import signal

import pytest

# no background compiles from solves with compile="auto" (the CLI's default) while the suite
# runs: they would load the machine and write to the user's cache; tests that want one set it
os.environ["BIMANUAL_BACKGROUND_COMPILE"] = "0"

# a shell starts a background job (``pytest &``, ``nohup pytest &``) with SIGINT ignored, which
# its processes inherit: the tests of Ctrl-C (sent to this process or to the commands it starts)
# would then wait for an interrupt that never comes. A handled signal is reset on exec, so the
# commands these tests start take Ctrl-C as a terminal's user would give it
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

from bimanual.system import BimanualSystem


@pytest.fixture(scope="session")
def system() -> BimanualSystem:
    return BimanualSystem.default()


@pytest.fixture(scope="session")
def human():
    """example-robot-data's human arms in 3-D, the handle in the plane (built once)."""
    import bimanual as bm

    return bm.from_robot("human")


@pytest.fixture(scope="session")
def human_solution(human):
    """The 3-D human pair's 1-3 movement at N = 12 (a few seconds; shared by the modules)."""
    import bimanual as bm

    return bm.solve(human, bm.Task.between_targets(1, 3), nodes=12)


@pytest.fixture
def cli(capsys, monkeypatch):
    """``cli(*args, cwd=None)``: the command line in this process (`cli_helpers.run_in_process`),
    with ``returncode``, ``stdout`` and ``stderr`` as a subprocess's."""
    from cli_helpers import run_in_process

    def call(*args, cwd=None):
        return run_in_process(capsys, monkeypatch, *args, cwd=cwd)

    return call


@pytest.fixture(scope="session")
def trials_source(tmp_path_factory):
    """Four synthetic 1->3 trials with their system (one solve at N = 20, uncompiled)."""
    folder = tmp_path_factory.mktemp("hostile") / "trials"
    args = ["simulate-trials", "1-3", "--nodes", "20", "--no-compile", "--trials", "4"]
    from bimanual.cli import main

    assert main([*args, "--out", str(folder)]) == 0
    return folder


@pytest.fixture(scope="session")
def spatial_source(tmp_path_factory):
    """A 3-D result folder (the human pair, N = 10), for the cases that damage its files."""
    folder = tmp_path_factory.mktemp("hostile") / "spatial"
    args = ["solve", "1-3", "--robot", "human", "--nodes", "10", "--no-figures"]
    from bimanual.cli import main

    assert main([*args, "--out", str(folder)]) == 0
    return folder
