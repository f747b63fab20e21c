"""The compiled-kernel cache: damaged libraries are rebuilt, never loaded; failures fall back."""

from __future__ import annotations

import logging
import os
import signal
import time

import casadi as ca
import numpy as np
import pytest

from bimanual import nlp_cache
from bimanual.transcription.shooting import WITHOUT_NLP_GRAD


def toy_functions():
    """The SX functions of min (x - p)^2 + (y - 2)^2 s.t. x + y >= 1 (the optimum is x = p,
    y = 2 for p > -1) and its derivatives: what a library holds."""
    x, p = ca.SX.sym("x", 2), ca.SX.sym("p")
    f, g = (x[0] - p) ** 2 + (x[1] - 2) ** 2, x[0] + x[1]
    return (
        ca.Function("toy_f", [x, p], [f]),
        ca.Function("toy_grad_f", [x, p], [f, ca.gradient(f, x)]),
        ca.Function("toy_g", [x, p], [g]),
        ca.Function("toy_jac_g", [x, p], [g, ca.jacobian(g, x)]),
        ca.Function("toy_hessian", [x, p], [ca.triu(ca.hessian(f, x)[0])]),
    )


def toy_solver(functions):
    """The toy NLP made of ``functions`` (SX or compiled), every derivative given to IPOPT (as
    `bimanual.transcription.shooting` does: compiled code has none)."""
    f, grad_f, g, jac_g, hessian = functions
    x, p = ca.MX.sym("x", 2), ca.MX.sym("p")
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g")
    options = {
        **OPTIONS,
        **WITHOUT_NLP_GRAD,
        "grad_f": ca.Function("nlp_grad_f", [x, p], grad_f(x, p), ["x", "p"], ["f", "grad_f_x"]),
        "jac_g": ca.Function("nlp_jac_g", [x, p], jac_g(x, p), ["x", "p"], ["g", "jac_g_x"]),
        "hess_lag": ca.Function(
            "nlp_hess_l",
            [x, p, lam_f, lam_g],
            [lam_f * hessian(x, p)],
            ["x", "p", "lam_f", "lam_g"],
            ["hess_gamma_x_x"],
        ),
    }
    return ca.nlpsol("toy", "ipopt", {"x": x, "p": p, "f": f(x, p), "g": g(x, p)}, options)


OPTIONS = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes"}


def solved_x(functions):
    result = toy_solver(functions)(x0=[0, 0], p=0.5, lbg=1.0, ubg=np.inf)
    return np.array(result["x"]).ravel()


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("BIMANUAL_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"


def compiled(key="toy"):
    """The toy functions from their library, or None (then the SX ones are used)."""
    return nlp_cache.compiled_functions(toy_functions(), key)[0]


def compiled_or_not(key="toy"):
    return nlp_cache.compiled_functions(toy_functions(), key, wait=False)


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


def is_compiled(functions) -> bool:
    return functions is not None and all(f.class_name() == "External" for f in functions)


def test_library_and_checksum_are_written_without_chdir(cache, monkeypatch):
    def no_chdir(path):
        raise AssertionError("the library changed the working directory")

    monkeypatch.setattr(os, "chdir", no_chdir)
    functions = compiled()
    assert is_compiled(functions)
    assert np.allclose(solved_x(functions), [0.5, 2.0])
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
        functions = compiled()
    assert "does not match its checksum" in caplog.text
    assert is_compiled(functions) and np.allclose(solved_x(functions), [0.5, 2.0])
    assert nlp_cache.verified(library)


def test_a_cache_that_cannot_be_written_gives_the_uncompiled_functions(
    tmp_path, monkeypatch, caplog
):
    (tmp_path / "a_file").write_text("")
    monkeypatch.setenv("BIMANUAL_CACHE", str(tmp_path / "a_file" / "cache"))
    with caplog.at_level(logging.WARNING, logger="bimanual.nlp_cache"):
        functions = compiled()
    assert "cannot be written" in caplog.text
    assert functions is None and np.allclose(solved_x(toy_functions()), [0.5, 2.0])


def test_a_failing_compiler_is_named_and_the_uncompiled_functions_used(
    cache, tmp_path, monkeypatch, caplog
):
    script = tmp_path / "badcc"
    script.write_text("#!/bin/sh\necho 'nlp.c:1: error: out of memory' >&2\nexit 1\n")
    script.chmod(0o755)
    monkeypatch.setenv("CC", str(script))
    with caplog.at_level(logging.WARNING, logger="bimanual.nlp_cache"):
        functions = compiled()
    assert "compiling the NLP failed (badcc exit status 1: nlp.c:1: error: out of memory)" in (
        caplog.text
    )
    assert functions is None and np.allclose(solved_x(toy_functions()), [0.5, 2.0])
    assert not (cache / "nlp_toy.so").exists()


def test_without_waiting_the_library_is_compiled_in_the_background(background):
    functions, pending = compiled_or_not()
    assert functions is None and np.allclose(solved_x(toy_functions()), [0.5, 2.0])  # now
    assert pending is not None and pending.start()
    assert wait_until(pending.ready), "the background compile did not finish"
    library = pending.load()
    assert is_compiled(library) and np.allclose(solved_x(library), [0.5, 2.0])
    assert wait_until(lambda: not (background / "nlp_toy.so.lock").exists(), 10)
    assert [p.name for p in background.iterdir() if p.name.startswith(".build")] == []
    again, pending = compiled_or_not()
    assert is_compiled(again) and pending is None  # the next process loads it


def test_a_killed_background_compile_leaves_no_library_and_its_lock_is_taken_over(
    background, tmp_path, monkeypatch
):
    slow = tmp_path / "slowcc"
    slow.write_text("#!/bin/sh\nsleep 60\n")
    slow.chmod(0o755)
    monkeypatch.setenv("CC", str(slow))
    _, pending = compiled_or_not()
    assert pending.start()
    lock = background / "nlp_toy.so.lock"
    pid = int(lock.read_text())
    _, second = compiled_or_not()
    assert second.start() and not second.started  # one compile runs, the second waits for it
    assert int(lock.read_text()) == pid
    os.killpg(pid, signal.SIGKILL)  # the compile dies mid-way (its own session: gcc too)
    assert wait_until(lambda: not nlp_cache._lock_is_live(lock), 10)
    assert not (background / "nlp_toy.so").exists() and not pending.ready()
    monkeypatch.delenv("CC")
    _, pending = compiled_or_not()
    assert pending.start() and int(lock.read_text()) != pid  # the stale lock is taken over
    assert wait_until(pending.ready) and is_compiled(pending.load())


def test_one_background_compile_at_a_time_the_next_starts_when_it_is_over(
    background, tmp_path, monkeypatch
):
    slow = tmp_path / "slowcc"
    slow.write_text("#!/bin/sh\nsleep 60\n")
    slow.chmod(0o755)
    monkeypatch.setenv("CC", str(slow))
    _, first = compiled_or_not("one")
    assert first.start() and first.started
    _, second = compiled_or_not("two")
    assert second.start() and not second.started  # busy: tried again at its next solve
    lock = background / "nlp_one.so.lock"
    os.killpg(int(lock.read_text()), signal.SIGKILL)
    assert wait_until(lambda: not nlp_cache._lock_is_live(lock), 10)
    monkeypatch.delenv("CC")
    assert second.start() and second.started
    assert wait_until(second.ready) and is_compiled(second.load())


def test_the_compiled_functions_evaluate_as_the_given_ones_and_serve_the_derivatives(cache):
    """The library holds the given functions (here the toy's values, gradient, Jacobian and
    exact Hessian, written by hand): loaded, they are compiled code with the values of the
    given functions, and IPOPT given the derivatives made of them finds the same optimum."""
    given = toy_functions()
    functions = compiled("given")
    assert is_compiled(functions)
    point = ([0.3, -1.0], 0.5)
    for loaded, theirs in zip(functions, given):
        assert loaded.name() == theirs.name()
        for ours, expected in zip(loaded.call(list(point)), theirs.call(list(point))):
            assert np.allclose(ca.DM(ours).full(), ca.DM(expected).full())
    assert np.allclose(solved_x(functions), [0.5, 2.0])
