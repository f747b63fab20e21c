"""The compiled-kernel cache: damaged libraries and libraries of other problems are rebuilt,
never loaded; failures fall back; compiles are bounded and leave nothing behind."""

from __future__ import annotations

import json
import logging
import os
import shutil
import signal
import subprocess
import sys
import time

import casadi as ca
import numpy as np
import psutil
import pytest

from bimanual import cache_locks, compile_process, library_files, nlp_cache
from bimanual.transcription.shooting import WITHOUT_NLP_GRAD


def toy_functions(target: float = 2.0, size: int = 2):
    """The SX functions of min (x - p)^2 + (y - target)^2 s.t. x + y >= 1 (the optimum is
    x = p, y = target for p + target > 1) and its derivatives: what a library holds. With
    ``size`` > 2 the variable has more entries, each with a cost z^2 (another shape)."""
    x, p = ca.SX.sym("x", size), ca.SX.sym("p")
    f = (x[0] - p) ** 2 + (x[1] - target) ** 2 + ca.sumsqr(x[2:])
    g = x[0] + x[1]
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


def compiled(key="toy", target: float = 2.0, size: int = 2):
    """The toy functions from their library, or None (then the SX ones are used)."""
    return nlp_cache.compiled_functions(toy_functions(target, size), key)[0]


def compiled_or_not(key="toy"):
    return nlp_cache.compiled_functions(toy_functions(), key, wait=False)


def lock_pid(lock) -> int:
    return json.loads(lock.read_text())["pid"]


def build_folders(folder) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith(".build"))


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


def stand_in_compiler(folder, body: str):
    """A stand-in for gcc: a script that adds its process id (that of its group: a compiler
    leads one) to ``folder/compiler.pids``, then runs ``body``."""
    script = folder / "cc"
    script.write_text(f'#!/bin/sh\necho $$ >> "{folder}/compiler.pids"\n{body}\n')
    script.chmod(0o755)
    return script


CC1 = 'sleep 300 &\necho $! >> "$(dirname "$0")/compiler.pids"\nwait'  # gcc waiting for a cc1


def compiler_pids(folder) -> list[int]:
    path = folder / "compiler.pids"
    return [int(word) for word in path.read_text().split()] if path.exists() else []


def running(pids) -> list[int]:
    """The processes of ``pids``, or of the groups they lead, that still run (not zombies)."""
    alive = []
    for process in psutil.process_iter(["pid", "status"]):
        try:
            group = os.getpgid(process.pid)
        except OSError:
            continue
        if (process.pid in pids or group in pids) and process.status() != psutil.STATUS_ZOMBIE:
            alive.append(process.pid)
    return alive


def kill_all(pids) -> None:
    for pid in running(pids):
        os.kill(pid, signal.SIGKILL)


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
    monkeypatch.setenv("CC", str(stand_in_compiler(tmp_path, "exec sleep 60")))
    _, pending = compiled_or_not()
    assert pending.start()
    lock = background / "nlp_toy.so.lock"
    pid = lock_pid(lock)
    _, second = compiled_or_not()
    assert second.start() and not second.started  # one compile runs, the second waits for it
    assert lock_pid(lock) == pid
    os.kill(pid, signal.SIGKILL)  # the compile dies mid-way (no handler runs: the lock stays)
    assert wait_until(lambda: not cache_locks.lock_is_live(lock), 10)
    assert lock.exists() and not (background / "nlp_toy.so").exists() and not pending.ready()
    monkeypatch.delenv("CC")
    _, pending = compiled_or_not()
    assert pending.start() and lock_pid(lock) != pid  # the stale lock is taken over
    assert wait_until(pending.ready) and is_compiled(pending.load())
    # the killed compile's folders are removed too; the library is ready once its checksum is
    # in place, before its compile removes its own build folder and lock: wait for those
    assert wait_until(lambda: not lock.exists(), 10)
    assert build_folders(background) == []
    kill_all(compiler_pids(tmp_path))  # SIGKILL ran no handler: gcc's stand-in outlived it


def test_one_background_compile_at_a_time_the_next_starts_when_it_is_over(
    background, tmp_path, monkeypatch
):
    monkeypatch.setenv("CC", str(stand_in_compiler(tmp_path, "exec sleep 60")))
    _, first = compiled_or_not("one")
    assert first.start() and first.started
    _, second = compiled_or_not("two")
    assert second.start() and not second.started  # busy: tried again at its next solve
    lock = background / "nlp_one.so.lock"
    os.kill(lock_pid(lock), signal.SIGTERM)
    assert wait_until(lambda: not cache_locks.lock_is_live(lock), 10)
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


# -- a library of another problem ----------------------------------------------------------


def copy_library(cache, source: str, target: str) -> None:
    """Copy ``nlp_<source>.so`` and its checksum over ``nlp_<target>.so`` (as a user might)."""
    for suffix in (".so", ".so.sha256"):
        shutil.copyfile(cache / f"nlp_{source}{suffix}", cache / f"nlp_{target}{suffix}")


def test_a_library_of_another_problem_copied_with_its_checksum_is_refused_and_rebuilt(
    cache, caplog
):
    """The libraries of two costs, (y - 2)^2 and (y - 3)^2, have the same functions and
    shapes: the first copied over the second matches its checksum, yet is refused (its record
    names the other key), and the rebuilt library gives the second's optimum y = 3."""
    compiled("two", target=2.0)
    compiled("three", target=3.0)
    copy_library(cache, "two", "three")
    with caplog.at_level(logging.WARNING, logger="bimanual.nlp_cache"):
        functions = compiled("three", target=3.0)
    assert is_compiled(functions) and np.allclose(solved_x(functions), [0.5, 3.0])
    assert "holds another problem (key two, not three)" in caplog.text
    assert library_files.read_record(cache / "nlp_three.so")["key"] == "three"


@pytest.mark.parametrize("record", ["its own", "forged"])
def test_a_library_of_another_shape_is_rebuilt_without_a_traceback(cache, caplog, record):
    """A library whose variable has three entries, copied over the toy's with its checksum
    (and, forged, with the record the toy's library would have): refused with the reason,
    rebuilt, and the toy solves compiled to its optimum, again at the next call."""
    compiled("three-entries", size=3)
    compiled("toy")
    checksum = cache / "nlp_toy.so.sha256"
    expected = checksum.read_text().splitlines()[1:]
    copy_library(cache, "three-entries", "toy")
    if record == "forged":
        checksum.write_text("\n".join(checksum.read_text().splitlines()[:1] + expected) + "\n")
    with caplog.at_level(logging.WARNING, logger="bimanual.nlp_cache"):
        functions = compiled("toy")
    assert is_compiled(functions) and np.allclose(solved_x(functions), [0.5, 2.0])
    reason = {"its own": "holds another problem", "forged": "toy_f is (3x1, 1x1) -> (1x1)"}
    assert f"refusing compiled library {cache / 'nlp_toy.so'}" in caplog.text
    assert reason[record] in caplog.text
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="bimanual.nlp_cache"):
        again = compiled("toy")
    assert caplog.text == "" and np.allclose(solved_x(again), [0.5, 2.0])


def test_a_library_without_its_record_is_rebuilt(cache, caplog):
    compiled()
    checksum = cache / "nlp_toy.so.sha256"
    checksum.write_text(checksum.read_text().splitlines()[0] + "\n")  # as older versions wrote
    with caplog.at_level(logging.WARNING, logger="bimanual.nlp_cache"):
        functions = compiled()
    assert "has no record of the problem it holds" in caplog.text
    assert (
        is_compiled(functions) and library_files.read_record(cache / "nlp_toy.so")["key"] == "toy"
    )


def test_a_library_of_another_cost_of_a_real_problem_is_rebuilt_with_the_right_optimum(
    tmp_path, monkeypatch, caplog
):
    """Gantry arms, N = 10: the library of torque+min_jerk copied over that of min_jerk (the
    same functions and shapes, another sparsity) is refused and rebuilt, and the compiled solve
    has the optimum of the uncompiled one."""
    from gantry import write_gantry_system

    from bimanual import ocp
    from bimanual.costs import parse_cost, with_regularization
    from bimanual.planar_nlp import ShootingProblem
    from bimanual.system import BimanualSystem
    from bimanual.task import Task

    cache = tmp_path / "cache"
    monkeypatch.setenv("BIMANUAL_CACHE", str(cache))
    monkeypatch.setattr(ocp, "_PROBLEMS", ocp.OrderedDict())
    system = BimanualSystem.from_json(write_gantry_system(tmp_path))
    task = Task(start=(-0.1, 0.40, 0.0), goal=(0.1, 0.50, 0.2), duration=1.0)

    def problem(cost, compile):
        weights = with_regularization(parse_cost(cost))
        return ShootingProblem(
            system, weights, ocp.OcpOptions(nodes=10, substeps=1, compile=compile)
        )

    other = problem("torque+min_jerk", True)  # compiles its library (no solve)
    assert other.compiled
    copy_library(cache, other.cache_key(), problem("min_jerk", False).cache_key())
    uncompiled = ocp.solve(system, task, cost="min_jerk", nodes=10, substeps=1, compile=False)
    assert uncompiled.status == "solved", uncompiled.message
    with caplog.at_level(logging.WARNING, logger="bimanual.nlp_cache"):
        compiled = ocp.solve(system, task, cost="min_jerk", nodes=10, substeps=1, compile=True)
    assert compiled.options["compiled"] and compiled.status == "solved", compiled.message
    assert compiled.objective == pytest.approx(uncompiled.objective, abs=1e-8, rel=1e-8)
    assert "holds another problem" in caplog.text


# -- what is in the library's place ----------------------------------------------------------


@pytest.mark.parametrize("folder", ["nlp_toy.so", "nlp_toy.so.sha256"])
@pytest.mark.parametrize("wait", [True, False])
def test_a_folder_in_the_library_place_falls_back_before_compiling(
    background, tmp_path, monkeypatch, caplog, folder, wait
):
    (background / folder).mkdir(parents=True)
    monkeypatch.setenv("CC", str(stand_in_compiler(tmp_path, "exit 1")))
    with caplog.at_level(logging.WARNING, logger="bimanual.nlp_cache"):
        functions, pending = nlp_cache.compiled_functions(toy_functions(), "toy", wait=wait)
    assert functions is None and pending is None
    assert compiler_pids(tmp_path) == []  # found before the compiler runs
    assert len(caplog.records) == 1 and f"{background / folder} is a folder" in caplog.text
    assert np.allclose(solved_x(toy_functions()), [0.5, 2.0])  # the uncompiled path


# -- locks ---------------------------------------------------------------------------------


def lock_of(pid: int, start: str) -> str:
    host = cache_locks.this_process().host
    return json.dumps({"pid": pid, "start": start, "host": host, "time": time.time()})


@pytest.mark.parametrize(
    "content",
    [
        lambda: "1\n",  # the old form, naming the init process
        lambda: lock_of(1, str(int(cache_locks.process_start(1)) + 1)),  # PID 1, later start
        lambda: lock_of(1, cache_locks.process_start(1)),  # PID 1 itself: not a compile
        lambda: "garbage {",
        lambda: "",
    ],
    ids=["old-form", "reused-pid", "not-a-compile", "garbage", "empty"],
)
def test_a_lock_of_no_running_compile_is_taken_over_at_once(background, content):
    background.mkdir()
    lock = background / "nlp_toy.so.lock"
    lock.write_text(content())
    _, pending = compiled_or_not()
    assert pending.start() and pending.started  # at once: no wait for a lock's age
    assert wait_until(pending.ready, 60) and is_compiled(pending.load())


def test_a_live_lock_holds_until_it_is_older_than_the_bound(background):
    """A process that runs with the library among its arguments holds its lock; once the
    lock is older than `LOCK_STALE_S` it is taken over all the same."""
    background.mkdir()
    library = background / "nlp_toy.so"
    holder = subprocess.Popen(
        [sys.executable, "-c", "import time; time.sleep(60)", str(library)],
        start_new_session=True,
    )
    try:
        # until the child has exec'd, its arguments are this process's: wait for its own
        assert wait_until(
            lambda: library.name in " ".join(psutil.Process(holder.pid).cmdline()), 10
        )
        start = cache_locks.process_start(holder.pid)
        lock = background / "nlp_toy.so.lock"
        lock.write_text(lock_of(holder.pid, start))
        _, pending = compiled_or_not()
        assert pending.start() and not pending.started  # busy: it waits for the holder
        old = time.time() - cache_locks.LOCK_STALE_S - 1
        os.utime(lock, (old, old))
        assert pending.start() and pending.started
        assert wait_until(pending.ready, 60) and holder.poll() is None  # it ran all along
    finally:
        holder.kill()
        holder.wait()


def test_build_folders_of_processes_that_ended_are_removed_by_the_next_compile(cache):
    cache.mkdir()
    me = cache_locks.this_process()
    ended = cache / f"{cache_locks.Owner(me.pid, str(int(me.start) + 1), me.host).prefix()}x"
    live = cache / f"{me.prefix()}y"  # this process's: a compile of another thread, say
    other_host = cache / f"{cache_locks.Owner(1, '1', 'elsewhere').prefix()}z"
    for folder in (ended, live, other_host):
        folder.mkdir()
    assert is_compiled(compiled())
    assert not ended.exists() and live.exists() and other_host.exists()


# -- bounds and interrupts -------------------------------------------------------------------

WAITING_COMPILE = """
import sys
from test_nlp_cache import toy_functions
from bimanual import nlp_cache
print(nlp_cache.compiled_functions(toy_functions(), "toy", wait=True)[0])
"""


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_an_interrupted_compile_leaves_no_compiler_process_nor_build_folder(
    cache, tmp_path, signum
):
    """Ctrl-C (SIGINT) or SIGTERM to a process waiting for its compile: it ends, and neither
    gcc (a stand-in waiting for a child, as gcc for cc1) nor its child nor the build folder
    remain."""
    environment = {
        **os.environ,
        "CC": str(stand_in_compiler(tmp_path, CC1)),
        "PYTHONPATH": os.pathsep.join([os.path.dirname(__file__), *sys.path]),
    }
    process = subprocess.Popen([sys.executable, "-c", WAITING_COMPILE], env=environment)
    assert wait_until(lambda: len(compiler_pids(tmp_path)) == 2, 60), "no compile started"
    os.kill(process.pid, signum)
    assert process.wait(30) != 0
    try:
        assert running(compiler_pids(tmp_path)) == []
        assert build_folders(cache) == [] and not (cache / "nlp_toy.so").exists()
    finally:
        kill_all(compiler_pids(tmp_path))


def test_sigterm_to_the_background_compile_leaves_no_compiler_process_nor_folder(
    background, tmp_path, monkeypatch
):
    monkeypatch.setenv("CC", str(stand_in_compiler(tmp_path, CC1)))
    _, pending = compiled_or_not()
    assert pending.start()
    lock = background / "nlp_toy.so.lock"
    pid = lock_pid(lock)
    assert wait_until(lambda: len(compiler_pids(tmp_path)) == 2, 60), "no compile started"
    os.kill(pid, signal.SIGTERM)
    try:
        assert cache_locks.CHILDREN[pid].wait(30) != 0
        assert running(compiler_pids(tmp_path)) == []
        assert build_folders(background) == [] and not lock.exists()
    finally:
        kill_all(compiler_pids(tmp_path))


def test_a_compile_past_the_time_limit_is_stopped_whole_into_the_fallback(
    cache, tmp_path, monkeypatch, caplog
):
    monkeypatch.setenv("CC", str(stand_in_compiler(tmp_path, CC1)))
    monkeypatch.setattr(compile_process, "COMPILE_TIMEOUT_S", 1)
    started = time.monotonic()
    with caplog.at_level(logging.WARNING, logger="bimanual.nlp_cache"):
        functions = compiled()
    try:
        assert time.monotonic() - started < 10
        assert functions is None and "stopped at the time limit, 1 s" in caplog.text
        assert running(compiler_pids(tmp_path)) == [] and build_folders(cache) == []
    finally:
        kill_all(compiler_pids(tmp_path))


def test_the_compiler_runs_within_the_memory_and_time_limits(cache, tmp_path, monkeypatch):
    limits = tmp_path / "limits"
    body = f'ulimit -v > "{limits}"\nulimit -t >> "{limits}"\nexit 1'
    monkeypatch.setenv("CC", str(stand_in_compiler(tmp_path, body)))
    assert compiled() is None
    memory_kib, time_s = (int(word) for word in limits.read_text().split())
    assert memory_kib == nlp_cache.COMPILE_MEMORY_BYTES // 1024 == 4 << 20
    assert time_s == nlp_cache.COMPILE_TIMEOUT_S


def test_gcc_out_of_its_memory_limit_fails_cleanly_into_the_fallback(cache, monkeypatch, caplog):
    """Real gcc with 16 MiB of address space: cc1 cannot run; the warning says why."""
    monkeypatch.setattr(compile_process, "COMPILE_MEMORY_BYTES", 16 << 20)
    with caplog.at_level(logging.WARNING, logger="bimanual.nlp_cache"):
        functions = compiled()
    assert functions is None and "the compiler's memory is limited to 16 MiB" in caplog.text
    assert "solving without compiled derivatives" in caplog.text
    assert not (cache / "nlp_toy.so").exists() and build_folders(cache) == []
    assert np.allclose(solved_x(toy_functions()), [0.5, 2.0])
