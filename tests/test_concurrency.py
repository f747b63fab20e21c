"""Threads and processes: concurrent solves give the answers they give alone, and systems,
solutions, distributions and comparisons of both models pickle to equal objects.

The threaded solves run in a subprocess: a crash in IPOPT (as two threads sharing one solver did)
would otherwise take pytest down with it.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import json
import multiprocessing
import pickle
import subprocess
import sys
import threading
import time
from collections import OrderedDict

import numpy as np
import pytest

import bimanual as bm
from bimanual.comparison import Comparison
from bimanual.spatial.compare import SpatialComparison
from bimanual.transcription import cached_problem

PLANAR_THREADS = r"""
import json, sys, threading
import numpy as np
import bimanual as bm

options = json.loads(sys.argv[1])
system = bm.BimanualSystem.default()
tasks = [bm.Task.parse_motion(motion) for motion in ("1-3", "2-4")]

def solve_and_distribute(task):
    solution = bm.solve(system, task, nodes=10, **options)
    return solution, bm.distribute(system, solution)

alone = [solve_and_distribute(task) for task in tasks]  # one after the other
threaded, barrier = [None] * len(tasks), threading.Barrier(len(tasks))
def work(k):
    barrier.wait()  # they start together, on the one NLP the solves alone built
    threaded[k] = solve_and_distribute(tasks[k])
threads = [threading.Thread(target=work, args=(k,)) for k in range(len(tasks))]
for thread in threads:
    thread.start()
for thread in threads:
    thread.join()
outcome = lambda s: [s.status, s.objective, s.iterations, s.options["warm_build"]]
print(json.dumps({
    "threaded": [outcome(s) for s, _ in threaded],
    "alone": [outcome(s) for s, _ in alone],
    "same_distributions": [
        bool(np.array_equal(a.tau, b.tau) and np.array_equal(a.forces.fint, b.forces.fint))
        for (_, a), (_, b) in zip(threaded, alone)
    ],
}))
"""

SPATIAL_THREADS = r"""
import copy, json, pickle, sys, threading
import numpy as np
import bimanual as bm

sys.setswitchinterval(1e-5)  # threads switch often: a race shows in a few repeats
with open(sys.argv[1], "rb") as stream:
    reference = pickle.load(stream)  # solved in the test's process
system, task = reference.system, reference.task
pose = system.palm_target_se3(system.motion.embed(task.start), "left")
checks = lambda: {name: c.value for name, c in copy.copy(reference).check().items()}
wrenches = lambda: np.hstack(list(bm.distribute(system, reference).wrench.values()))
ik = lambda: system.arms["left"].ik(pose)
alone = {"checks": checks(), "wrenches": wrenches(), "ik": ik()}
same = {"checks": [], "wrenches": [], "ik": []}
equal = {  # ProxSuite's wrenches differ by 2e-15 N from one run to the next, even alone
    "checks": lambda a, b: a == b,
    "wrenches": lambda a, b: bool(np.allclose(a, b, rtol=0, atol=1e-12)),
    "ik": lambda a, b: bool(np.array_equal(a, b)),
}
solved = []
def repeat(name, function, times):
    for _ in range(times):
        same[name].append(equal[name](function(), alone[name]))
work = [
    lambda: solved.append(bm.solve(system, task, nodes=reference.nodes)),
    lambda: repeat("checks", checks, 2),
    lambda: repeat("checks", checks, 2),
    lambda: repeat("wrenches", wrenches, 3),
    lambda: repeat("ik", ik, 10),
]
threads = [threading.Thread(target=w) for w in work]
for thread in threads:
    thread.start()
for thread in threads:
    thread.join()
(solution,) = solved
print(json.dumps({"solve": [solution.status, solution.objective, solution.iterations], **same}))
"""


def run_script(script: str, *args: str) -> dict:
    """Run ``script`` in a new interpreter; its last line of output, as JSON."""
    done = subprocess.run(
        [sys.executable, "-c", script, *args], capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, f"exit status {done.returncode}:\n{done.stderr[-3000:]}"
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("options", [{"compile": False}, {}], ids=["uncompiled", "default"])
def test_threads_solve_as_alone(options):
    """Two threads solving two planar tasks at once with the NLP that solved them one after
    the other get exactly the objectives, iteration counts and distributions they got alone.
    Before the solver lock, the threads' calls of the one IPOPT instance crashed it or came
    back ``failed``."""
    result = run_script(PLANAR_THREADS, json.dumps(options))
    alone = [outcome[:3] + [True] for outcome in result["alone"]]  # warm, as the threads'
    assert result["threaded"] == alone
    assert [status for status, *_ in alone] == ["solved"] * 2
    assert len({objective for _, objective, *_ in alone}) == 2  # not one answer twice
    assert result["same_distributions"] == [True] * 2


def test_problem_cache_builds_once_for_threads():
    """Threads asking an empty problem cache for one key at once get one problem, built once
    (the others wait for it and count as warm); a thread asking for another key meanwhile is
    not held up by that build."""
    cache, builds, results = OrderedDict(), [], {}
    started, barrier = threading.Event(), threading.Barrier(4)

    def build():
        builds.append(threading.get_ident())
        started.set()
        time.sleep(0.3)
        return object()

    def ask(name, key):
        if key == "slow":
            barrier.wait()  # the four ask at once
        else:
            started.wait()  # while the slow one builds
        begun = time.perf_counter()
        problem, warm = cached_problem(cache, key, build if key == "slow" else object, 4)
        results[name] = (problem, warm, time.perf_counter() - begun)

    threads = [threading.Thread(target=ask, args=(k, "slow")) for k in range(4)]
    threads.append(threading.Thread(target=ask, args=("other", "quick")))
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert len(builds) == 1
    assert len({id(results[k][0]) for k in range(4)}) == 1
    assert sorted(results[k][1] for k in range(4)) == [False, True, True, True]
    assert results["other"][1] is False and results["other"][2] < 0.2
    assert set(cache) == {"slow", "quick"}


def test_threads_share_a_spatial_system(human_solution, tmp_path):
    """A 3-D solve, the solution's checks (Pinocchio, in two threads), its per-instant
    distribution and the arm's IK running at once, on one system unpickled in a new process,
    give what they give alone: the solve the objective and iterations of the test process's,
    the checks and the IK identical values, the distribution the same to 1e-12 N (ProxSuite
    differs by 2e-15 N from one run to the next alone). Before, the threads shared each arm's
    Pinocchio workspace (wrong closure checks) and its IK solvers (crashes)."""
    path = tmp_path / "solution.pickle"
    path.write_bytes(pickle.dumps(human_solution))
    result = run_script(SPATIAL_THREADS, str(path))
    assert result["solve"] == [
        human_solution.status,
        human_solution.objective,
        human_solution.iterations,
    ]
    assert result["checks"] == [True] * 4
    assert result["wrenches"] == [True] * 3
    assert result["ik"] == [True] * 10


# -- pickling ------------------------------------------------------------------------------------


def assert_same(a, b, where="x"):
    """Equal field by field: arrays exactly (NaN where NaN), dataclasses and dicts by their
    entries; a system by its description (it is rebuilt, not copied)."""
    if isinstance(a, (bm.BimanualSystem, bm.SpatialSystem)):
        assert type(a) is type(b) and a.describe() == b.describe(), where
    elif dataclasses.is_dataclass(a):
        assert type(a) is type(b), where
        for field in dataclasses.fields(a):
            assert_same(getattr(a, field.name), getattr(b, field.name), f"{where}.{field.name}")
    elif isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for key in a:
            assert_same(a[key], b[key], f"{where}[{key!r}]")
    elif isinstance(a, (list, tuple)):
        assert type(a) is type(b) and len(a) == len(b), where
        for k, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{where}[{k}]")
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape, where
        assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), where
    elif isinstance(a, float) and np.isnan(a):
        assert np.isnan(b), where
    else:
        assert a == b, where


def round_trip(value):
    return pickle.loads(pickle.dumps(value))


@pytest.fixture(scope="module")
def planar_solution(system):
    return bm.solve(system, bm.Task.parse_motion("1-3"), nodes=10, compile=False)


def test_planar_objects_pickle(system, planar_solution):
    """The system, a solution, its distribution and their comparison come back equal (the
    system with its URDF texts, numbers and structure; every array of the rest), and the
    unpickled system solves the task to the same objective and iterations."""
    again = round_trip(system)
    assert again.files() == system.files()
    assert np.array_equal(again.theta, system.theta)
    assert again.structure_key == system.structure_key
    assert [str(again.arms[side].urdf) for side in ("left", "right")] == [
        str(system.arms[side].urdf) for side in ("left", "right")
    ]
    distribution = bm.distribute(system, planar_solution)
    comparison = Comparison(planar_solution, distribution)
    for value in (planar_solution, distribution, comparison):
        assert_same(value, round_trip(value))
    assert round_trip(planar_solution).summary() == planar_solution.summary()
    assert round_trip(comparison).summary() == comparison.summary()
    resolved = bm.solve(again, planar_solution.task, nodes=10, compile=False)
    assert resolved.status == "solved"
    assert resolved.objective == pytest.approx(planar_solution.objective, rel=0, abs=1e-12)
    assert resolved.iterations == planar_solution.iterations


def test_spatial_objects_pickle(human, human_solution):
    """The 3-D system, a solution, its distribution and their comparison come back equal. The
    pickles hold the arms' Pinocchio models and the numbers, not the CasADi functions built
    from them (which would serialise to megabytes)."""
    blob = pickle.dumps(human)
    assert len(blob) < 1_000_000
    again = pickle.loads(blob)
    assert again.describe() == human.describe()
    for side in ("left", "right"):
        arm, other = human.arms[side], again.arms[side]
        assert np.array_equal(arm.nominal, other.nominal)
        assert [i.toDynamicParameters().tolist() for i in arm.model.inertias] == [
            i.toDynamicParameters().tolist() for i in other.model.inertias
        ]
        q = arm.nominal + 0.1
        assert np.array_equal(arm.jacobian(q), other.jacobian(q))
    distribution = bm.distribute(human, human_solution)
    comparison = SpatialComparison(human_solution, distribution)
    for value in (human_solution, distribution, comparison):
        assert_same(value, round_trip(value))
    assert round_trip(human_solution).summary() == human_solution.summary()
    assert round_trip(comparison).summary() == comparison.summary()


def test_processes_solve_pickled_systems(system, planar_solution):
    """A worker process (spawned: nothing inherited but the pickles) solving with the pickled
    system returns, pickled, a solution of this process's objective, iterations and path (the
    3-D system's re-solve in another process: `test_threads_share_a_spatial_system`)."""
    context = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(1, mp_context=context) as pool:
        task = planar_solution.task
        theirs = pool.submit(bm.solve, system, task, nodes=10, compile=False).result(300)
    assert theirs.status == planar_solution.status == "solved"
    assert theirs.objective == pytest.approx(planar_solution.objective, rel=0, abs=1e-12)
    assert theirs.iterations == planar_solution.iterations
    assert np.allclose(theirs.p, planar_solution.p, rtol=0, atol=1e-9)
    assert theirs.system.files() == system.files()
