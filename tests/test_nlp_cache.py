"""The compiled-NLP cache: damaged libraries are rebuilt, never loaded; failures fall back."""

from __future__ import annotations

import logging
import os
import signal
import time

import casadi as ca
import numpy as np
import pytest

from bimanual import nlp_cache


def toy_nlp():
    """min (x - p)^2 + (y - 2)^2 s.t. x + y >= 1: the optimum is x = p, y = 2 for p > -1."""
    x, p = ca.MX.sym("x", 2), ca.MX.sym("p")
    return {"x": x, "p": p, "f": (x[0] - p) ** 2 + (x[1] - 2) ** 2, "g": x[0] + x[1]}


OPTIONS = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes"}


def solved_x(solver):
    result = solver(x0=[0, 0], p=0.5, lbg=1.0, ubg=np.inf)
    return np.array(result["x"]).ravel()


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("BIMANUAL_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"


def compiled(key="toy"):
    return nlp_cache.compiled_solver(toy_nlp(), "ipopt", dict(OPTIONS), key)[0]


def wait_until(condition, timeout: float = 120.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.2)
    return condition()


@pytest.fixture
def background(cache, monkeypatch):
    monkeypatch.setenv(nlp_cache.BACKGROUND_ENV, "1")
    return cache


def is_compiled(solver) -> bool:
    return solver.get_function("nlp_f").class_name() == "External"


def test_library_and_checksum_are_written_without_chdir(cache, monkeypatch):
    def no_chdir(path):
        raise AssertionError("the library changed the working directory")

    monkeypatch.setattr(os, "chdir", no_chdir)
    solver = compiled()
    assert is_compiled(solver)
    assert np.allclose(solved_x(solver), [0.5, 2.0])
    library = cache / "nlp_toy.so"
    assert nlp_cache.file_checksum(library) in (cache / "nlp_toy.so.sha256").read_text()
    assert [p.name for p in cache.iterdir() if p.name.startswith(".build")] == []


@pytest.mark.parametrize(
    "damage",
    [
        lambda data: data[: len(data) // 2],  # truncated: loading it gave SIGBUS
        lambda data: data[:4096] + b"\0\0\0\0" + data[4100:],  # four zeroed bytes: a segfault
        lambda data: b"",  # empty: a traceback
    ],
    ids=["truncated", "zeroed", "empty"],
)
def test_a_damaged_library_is_rebuilt_not_loaded(cache, damage, caplog):
    compiled()
    library = cache / "nlp_toy.so"
    library.write_bytes(damage(library.read_bytes()))
    with caplog.at_level(logging.WARNING, logger="bimanual.nlp_cache"):
        solver = compiled()
    assert "does not match its checksum" in caplog.text
    assert is_compiled(solver) and np.allclose(solved_x(solver), [0.5, 2.0])
    assert nlp_cache.verified(library)


def test_a_cache_that_cannot_be_written_gives_the_uncompiled_solver(tmp_path, monkeypatch, caplog):
    (tmp_path / "a_file").write_text("")
    monkeypatch.setenv("BIMANUAL_CACHE", str(tmp_path / "a_file" / "cache"))
    with caplog.at_level(logging.WARNING, logger="bimanual.nlp_cache"):
        solver = compiled()
    assert "cannot be written" in caplog.text
    assert not is_compiled(solver) and np.allclose(solved_x(solver), [0.5, 2.0])


def test_a_failing_compiler_is_named_and_the_uncompiled_solver_used(
    cache, tmp_path, monkeypatch, caplog
):
    script = tmp_path / "badcc"
    script.write_text("#!/bin/sh\necho 'nlp.c:1: error: out of memory' >&2\nexit 1\n")
    script.chmod(0o755)
    monkeypatch.setenv("CC", str(script))
    with caplog.at_level(logging.WARNING, logger="bimanual.nlp_cache"):
        solver = compiled()
    assert "compiling the NLP failed (badcc exit status 1: nlp.c:1: error: out of memory)" in (
        caplog.text
    )
    assert not is_compiled(solver) and np.allclose(solved_x(solver), [0.5, 2.0])
    assert not (cache / "nlp_toy.so").exists()


def test_without_waiting_the_library_is_compiled_in_the_background(background):
    solver, pending = nlp_cache.compiled_solver(
        toy_nlp(), "ipopt", dict(OPTIONS), "toy", wait=False
    )
    assert not is_compiled(solver) and np.allclose(solved_x(solver), [0.5, 2.0])  # now, uncompiled
    assert pending is not None and pending.start()
    assert wait_until(pending.ready), "the background compile did not finish"
    library = pending.load()
    assert is_compiled(library) and np.allclose(solved_x(library), [0.5, 2.0])
    assert wait_until(lambda: not (background / "nlp_toy.so.lock").exists(), 10)
    assert [p.name for p in background.iterdir() if p.name.startswith(".build")] == []
    again, pending = nlp_cache.compiled_solver(toy_nlp(), "ipopt", dict(OPTIONS), "toy", wait=False)
    assert is_compiled(again) and pending is None  # the next process loads it


def test_a_killed_background_compile_leaves_no_library_and_its_lock_is_taken_over(
    background, tmp_path, monkeypatch
):
    slow = tmp_path / "slowcc"
    slow.write_text("#!/bin/sh\nsleep 60\n")
    slow.chmod(0o755)
    monkeypatch.setenv("CC", str(slow))
    _, pending = nlp_cache.compiled_solver(toy_nlp(), "ipopt", dict(OPTIONS), "toy", wait=False)
    assert pending.start()
    lock = background / "nlp_toy.so.lock"
    pid = int(lock.read_text())
    _, second = nlp_cache.compiled_solver(toy_nlp(), "ipopt", dict(OPTIONS), "toy", wait=False)
    assert second.start() and not second.started  # one compile runs, the second waits for it
    assert int(lock.read_text()) == pid
    os.killpg(pid, signal.SIGKILL)  # the compile dies mid-way (its own session: gcc too)
    assert wait_until(lambda: not nlp_cache._lock_is_live(lock), 10)
    assert not (background / "nlp_toy.so").exists() and not pending.ready()
    monkeypatch.delenv("CC")
    _, pending = nlp_cache.compiled_solver(toy_nlp(), "ipopt", dict(OPTIONS), "toy", wait=False)
    assert pending.start() and int(lock.read_text()) != pid  # the stale lock is taken over
    assert wait_until(pending.ready) and is_compiled(pending.load())


def test_one_background_compile_at_a_time_the_next_starts_when_it_is_over(
    background, tmp_path, monkeypatch
):
    slow = tmp_path / "slowcc"
    slow.write_text("#!/bin/sh\nsleep 60\n")
    slow.chmod(0o755)
    monkeypatch.setenv("CC", str(slow))
    _, first = nlp_cache.compiled_solver(toy_nlp(), "ipopt", dict(OPTIONS), "one", wait=False)
    assert first.start() and first.started
    _, second = nlp_cache.compiled_solver(toy_nlp(), "ipopt", dict(OPTIONS), "two", wait=False)
    assert second.start() and not second.started  # busy: tried again at its next solve
    lock = background / "nlp_one.so.lock"
    os.killpg(int(lock.read_text()), signal.SIGKILL)
    assert wait_until(lambda: not nlp_cache._lock_is_live(lock), 10)
    monkeypatch.delenv("CC")
    assert second.start() and second.started
    assert wait_until(second.ready) and is_compiled(second.load())


def test_functions_given_in_the_options_are_compiled_and_loaded_from_the_library(cache):
    """A given ``jac_g`` and ``hess_lag`` (here the exact ones, written by hand) go into the
    library; the loaded solver evaluates them as compiled code, with the values of the given
    functions and the same optimum."""
    nlp = toy_nlp()
    x, p = nlp["x"], nlp["p"]
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g")
    jac_g = ca.Function(
        "nlp_jac_g", [x, p], [nlp["g"], ca.DM.ones(1, 2)], ["x", "p"], ["g", "jac_g_x"]
    )
    hess_lag = ca.Function(
        "nlp_hess_l",
        [x, p, lam_f, lam_g],
        [ca.triu(lam_f * 2 * ca.DM.eye(2))],
        ["x", "p", "lam_f", "lam_g"],
        ["hess_gamma_x_x"],
    )
    options = {**OPTIONS, "jac_g": jac_g, "hess_lag": hess_lag}
    solver = nlp_cache.compiled_solver(nlp, "ipopt", options, "given")[0]
    assert is_compiled(solver)
    for name, given, args in (
        ("nlp_jac_g", jac_g, ([0.3, -1.0], 0.5)),
        ("nlp_hess_l", hess_lag, ([0.3, -1.0], 0.5, 2.0, 1.0)),
    ):
        loaded = solver.get_function(name)
        assert loaded.class_name() == "External"
        for ours, theirs in zip(loaded.call(list(args)), given.call(list(args))):
            assert np.allclose(ca.DM(ours).full(), ca.DM(theirs).full())
    assert np.allclose(solved_x(solver), [0.5, 2.0])
