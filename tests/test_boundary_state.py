"""Tasks with any boundary state: velocity, acceleration and free internal forces at the ends.

Oracles: the quintic through given end states solved here from its 6 x 6 linear system (the
exact minimum-jerk solution, which massless gantries turn minimum torque change into), Newton's
law for the inverse dynamics, and the relaxation inequality (freeing a condition cannot raise the
optimum).
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from gantry import write_gantry_system

from bimanual.errors import InputError
from bimanual.ocp import solve
from bimanual.system import BimanualSystem
from bimanual.task import Task

MOVING = dict(
    start_velocity=(0.10, 0.05, 0.0),
    goal_velocity=(-0.05, 0.10, 0.0),
    start_acceleration=(0.5, -0.3, 0.0),
    goal_acceleration=(0.2, 0.4, 0.0),
)


def quintic(x0, v0, a0, x1, v1, a1, duration, t):
    """Coefficients of the quintic through (x, v, a) at 0 and T from its linear system."""
    rows = []
    for time in (0.0, duration):
        rows.append([time**k for k in range(6)])
        rows.append([k * time ** (k - 1) if k >= 1 else 0.0 for k in range(6)])
        rows.append([k * (k - 1) * time ** (k - 2) if k >= 2 else 0.0 for k in range(6)])
    c = np.linalg.solve(np.array(rows), np.array([x0, v0, a0, x1, v1, a1]))
    return sum(c[k] * t**k for k in range(6)), sum(k * c[k] * t ** (k - 1) for k in range(1, 6))


def test_minimum_jerk_is_the_quintic_through_the_end_states():
    task = Task(start=(-0.1, 0.4, 0.1), goal=(0.1, 0.5, -0.2), duration=0.9, **MOVING)
    t = np.linspace(0.0, 0.9, 37)
    p, pd, _ = task.minimum_jerk(t)
    for j in range(3):
        ends = [getattr(task, k)[j] for k in MOVING]
        x, v = quintic(task.start[j], ends[0], ends[2], task.goal[j], ends[1], ends[3], 0.9, t)
        assert np.allclose(p[:, j], x, atol=1e-12) and np.allclose(pd[:, j], v, atol=1e-12)


def test_grip_gives_the_acceleration_and_the_internal_forces(system):
    p, pd, pdd = np.array([0.03, 0.42, 0.05]), np.array([0.3, -0.2, 0.4]), np.array([1.5, -2, 3])
    tau = system.grip(p, pd, pdd, 12.0, 1.0, -0.1)
    assert np.allclose(system.forward_dynamics(p, pd, tau), pdd, atol=1e-10)
    forces = system.contact_forces(p, pd, tau)
    assert (forces.fint, forces.shear, forces.twist) == pytest.approx((12.0, 1.0, -0.1), abs=1e-9)


def test_gantries_with_moving_ends_follow_the_quintic(tmp_path):
    system = BimanualSystem.from_json(write_gantry_system(tmp_path))
    task = Task(start=(-0.1, 0.40, 0.0), goal=(0.1, 0.50, 0.0), fint=(10, 12), **MOVING)
    sol = solve(system, task, nodes=60, compile=False)
    assert sol.status == "solved", sol.message
    for j in range(2):
        ends = [getattr(task, k)[j] for k in MOVING]
        x, v = quintic(task.start[j], ends[0], ends[2], task.goal[j], ends[1], ends[3], 1.0, sol.t)
        assert np.abs(sol.p[:, j] - x).max() < 1e-4
        assert np.abs(sol.pd[:, j] - v).max() < 1e-3
    errors = sol.boundary_errors()
    assert {"velocity@start", "acceleration@goal", "fint@goal", "twist@start"} <= set(errors)
    assert max(errors.values()) < 1e-6


def test_a_free_squeeze_is_chosen_and_never_costs_more(system):
    given = Task.between_targets(1, 3, **MOVING)
    free_end = Task.between_targets(1, 3, fint=(10.0, None), **MOVING)
    a = solve(system, given, nodes=30, compile=False)
    b = solve(system, free_end, nodes=30, compile=False)
    assert a.status == b.status == "solved", (a.message, b.message)
    assert b.objective <= a.objective * (1 + 1e-8)
    assert "fint@goal" not in b.boundary_errors() and "fint@start" in b.boundary_errors()
    assert b.forces.fint[0] == pytest.approx(10.0, abs=1e-6)
    assert b.forces.min_friction_margin > -1e-6  # the free end stays inside the cones
    assert b.options["warm_build"]  # a new boundary state reuses the NLP


def test_choices_that_leave_the_optimum_non_unique_are_refused(tmp_path):
    with pytest.raises(InputError, match="twist is free at both ends"):
        Task(start=(0, 0.4, 0), goal=(0.1, 0.4, 0), twist=None)
    gantries = BimanualSystem.from_json(write_gantry_system(tmp_path))
    task = Task(start=(-0.1, 0.40, 0.0), goal=(0.1, 0.50, 0.0), fint=None)
    with pytest.raises(InputError, match="fint is free at both ends.*not unique"):
        solve(gantries, task, nodes=20, compile=False)


def test_cli_solve_with_moving_ends_and_a_free_squeeze(tmp_path):
    out = tmp_path / "run"
    system = write_gantry_system(tmp_path)  # light dynamics: the test is about the options
    result = subprocess.run(
        [sys.executable, "-m", "bimanual.cli", "solve", "2-3", "--nodes", "20", "--no-compile"]
        + ["--system", str(system)]
        + ["--start-velocity", "0.02,0,0", "--goal-velocity", "0.01,0,0"]
        + ["--start-acceleration", "0.3,0,0", "--goal-acceleration=-0.3,0,0"]
        + ["--fint", "free,12", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["task"]["fint"] == [None, 12.0]
    assert summary["task"]["start_acceleration"] == [0.3, 0.0, 0.0]
    assert summary["fint_N"]["end"] == pytest.approx(12.0, abs=1e-6)
    bad = subprocess.run(
        [sys.executable, "-m", "bimanual.cli", "solve", "2-3", "--goal-velocity", "1,x,0"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert bad.returncode == 2 and "--goal-velocity" in bad.stderr
