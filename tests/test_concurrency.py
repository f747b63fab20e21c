"""Processes: systems, solutions, distributions and comparisons of both models pickle to equal
objects, and an unpickled system solves as the original does, here and in a worker process.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import multiprocessing
import pickle

import numpy as np
import pytest

import bimanual as bm
from bimanual.comparison import Comparison
from bimanual.spatial.compare import SpatialComparison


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
    3-D system's pickle: `test_spatial_objects_pickle`)."""
    context = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(1, mp_context=context) as pool:
        task = planar_solution.task
        theirs = pool.submit(bm.solve, system, task, nodes=10, compile=False).result(300)
    assert theirs.status == planar_solution.status == "solved"
    assert theirs.objective == pytest.approx(planar_solution.objective, rel=0, abs=1e-12)
    assert theirs.iterations == planar_solution.iterations
    assert np.allclose(theirs.p, planar_solution.p, rtol=0, atol=1e-9)
    assert theirs.system.files() == system.files()
