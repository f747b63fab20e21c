"""The optimal control problem against closed forms and its own refinement."""

from __future__ import annotations

import numpy as np
import pytest
from gantry import write_gantry_system
from nlp_points import point_off_guess

from bimanual.errors import InfeasibleProblemError, InputError, UnreachablePoseError
from bimanual.ocp import OcpOptions, solve
from bimanual.system import BimanualSystem
from bimanual.task import Task


def minimum_jerk_shape(s):
    return 10 * s**3 - 15 * s**4 + 6 * s**5


@pytest.fixture(scope="module")
def default_solution(system):
    return solve(system, Task.between_targets(1, 3))


def test_default_solution_is_solved_and_checked(default_solution):
    sol = default_solution
    assert sol.status == "solved", sol.message
    assert sol.checks["dynamics_residual"].value < 1e-6
    assert sol.checks["boundary_error"].value < 1e-6
    assert sol.forces.min_friction_margin >= -1e-6
    assert np.allclose(sol.forces.fint[[0, -1]], 10.0, atol=1e-6)
    summary = sol.summary()
    assert summary["status"] == "solved" and summary["nodes"] == 100
    assert 1.7 < summary["normalized_peak_velocity"] < 2.1


def test_min_jerk_cost_gives_the_polynomial(system):
    task = Task.between_targets(2, 3)
    sol = solve(system, task, cost="min_jerk", compile=False)
    assert sol.status == "solved", sol.message
    s = sol.t / task.duration
    expected = task.start[0] + (task.goal[0] - task.start[0]) * minimum_jerk_shape(s)
    assert np.abs(sol.p[:, 0] - expected).max() < 1e-3 * abs(task.goal[0] - task.start[0]) * 10
    peak = sol.summary()["normalized_peak_velocity"]
    assert peak == pytest.approx(1.875, rel=5e-3)


def test_massless_gantries_turn_torque_change_into_min_jerk(tmp_path):
    system = BimanualSystem.from_json(write_gantry_system(tmp_path))
    task = Task(start=(-0.1, 0.40, 0.0), goal=(0.1, 0.50, 0.2), duration=1.0)
    sol = solve(system, task, nodes=60, compile=False)
    assert sol.status == "solved", sol.message
    s = sol.t / task.duration
    delta = np.array(task.goal) - np.array(task.start)
    expected = np.array(task.start)[None, :2] + delta[None, :2] * minimum_jerk_shape(s)[:, None]
    assert np.abs(sol.p[:, :2] - expected).max() < 1e-3


def test_mesh_refinement_changes_the_objective_by_less_than_one_percent(system):
    task = Task.between_targets(4, 1)
    coarse = solve(system, task, nodes=100)
    fine = solve(system, task, nodes=200)
    assert coarse.status == fine.status == "solved"
    assert fine.objective == pytest.approx(coarse.objective, rel=0.01)


def test_warm_start_from_a_nearby_goal(system, default_solution):
    moved = Task(start=(0.0, 0.35, 0.0), goal=(0.11, 0.45, 0.0), name="moved")
    warm = solve(system, moved, warm_start=default_solution)
    cold = solve(system, moved)
    assert warm.status == cold.status == "solved"
    assert warm.objective == pytest.approx(cold.objective, rel=1e-6)
    assert warm.iterations <= cold.iterations


def test_multipliers_start_only_a_solve_of_the_same_nlp(system):
    """IPOPT's multipliers of a solve start another only where the NLP is the same one: a
    duration that changes the RK4 substeps (5 at 1.0 s, 8 at 1.5 s, N = 20) makes another NLP,
    so only the states and controls carry over; one of the same substeps takes them all."""
    from bimanual.options import default_substeps

    assert default_substeps(1.0, 20) != default_substeps(1.5, 20)
    first = solve(system, Task.between_targets(1, 3), nodes=20, compile=False)
    assert first.status == "solved" and first.options["warm_start"] == "cold"
    longer = Task.between_targets(1, 3, duration=1.5)
    other = solve(system, longer, nodes=20, compile=False, warm_start=first)
    assert other.status == "solved" and other.options["warm_start"] == "primal"
    moved = Task(start=(0.0, 0.35, 0.0), goal=(0.11, 0.45, 0.0), name="moved")
    same = solve(system, moved, nodes=20, compile=False, warm_start=first)
    assert same.status == "solved" and same.options["warm_start"] == "primal-dual"


def test_a_warm_start_that_raises_or_fails_is_solved_cold():
    """`warm_or_cold`: the cold guess after a start that raises or does not end solved; an
    error of the task itself comes from the cold solve."""
    from types import SimpleNamespace

    from bimanual.warm_starts import warm_or_cold

    calls = []

    def solve_from(start):
        calls.append(start)
        if start == "does not fit":
            raise ValueError(start)
        return SimpleNamespace(status="failed" if start == "poor" else "solved")

    for start in ("does not fit", "poor"):
        calls.clear()
        result, kept = warm_or_cold(solve_from, start)
        assert calls == [start, None] and not kept and result.status == "solved"
    assert warm_or_cold(solve_from, "good")[1] is True

    def bad_task(start):
        raise InputError("duration must lie in [0.05, 60] s")

    with pytest.raises(InputError, match="duration"):
        warm_or_cold(bad_task, "any")


def test_rotation_in_start_and_goal(system):
    task = Task(start=(0.0, 0.45, -0.1), goal=(0.0, 0.45, 0.15), duration=1.0)
    sol = solve(system, task, nodes=50, compile=False)
    assert sol.status == "solved", sol.message
    assert sol.p[-1, 2] == pytest.approx(0.15, abs=1e-8)


def test_weighted_cost_is_accepted(system):
    sol = solve(
        system,
        Task.between_targets(1, 4),
        cost="torque_change+0.01*min_jerk",
        nodes=40,
        compile=False,
    )
    assert sol.status == "solved"
    assert set(sol.cost) == {"torque_change", "min_jerk"}


def test_friction_that_cannot_hold_the_weight(system):
    with pytest.raises(InfeasibleProblemError, match="friction constraint.*fint >= 27.8"):
        solve(system.replace(mu=0.3), Task.between_targets(1, 3))


def test_bad_tasks_fail_before_any_solve(system):
    with pytest.raises(InputError, match="unknown target '7'"):
        Task.between_targets(1, 7)
    with pytest.raises(InputError, match="duration must be a positive"):
        Task.between_targets(1, 3, duration=-1.0)
    with pytest.raises(InputError, match="nodes must be an integer >= 10"):
        solve(system, Task.between_targets(1, 3), nodes=3)
    with pytest.raises(UnreachablePoseError, match="out of reach of the"):
        solve(system, Task(start=(0.0, 0.45, 0.0), goal=(0.0, 0.80, 0.0)))
    with pytest.raises(InputError, match="unknown cost"):
        solve(system, Task.between_targets(1, 3), cost="min_snap")


def test_all_twelve_motions_solve_at_the_defaults(system):
    failures = []
    for a in "1234":
        for b in "1234":
            if a != b:
                sol = solve(system, Task.between_targets(a, b))
                if sol.status != "solved":
                    failures.append(f"{a}-{b}: {sol.message}")
    assert not failures, failures


def test_hessians_and_solvers_reach_the_same_optimum(system):
    task = Task.between_targets(3, 2)
    results = {
        name: solve(system, task, nodes=25, compile=False, **kwargs)
        for name, kwargs in {
            "gauss-newton": {},
            "exact": {"hessian": "exact"},
            "fatrop": {"solver": "fatrop"},
        }.items()
    }
    for name, sol in results.items():
        assert sol.status == "solved", (name, sol.message)
    reference = results["exact"].objective
    for sol in results.values():
        assert sol.objective == pytest.approx(reference, rel=1e-6)


def test_a_solver_that_stops_early_is_reported_as_failed(system, tmp_path):
    sol = solve(system, Task.between_targets(1, 3), nodes=20, compile=False, max_iterations=2)
    assert sol.status == "failed"
    assert "Maximum_Iterations_Exceeded" in sol.message and "failed check" in sol.message
    sol.save(tmp_path / "run")
    summary = (tmp_path / "run" / "summary.json").read_text()
    assert '"status": "failed"' in summary


# -- arguments checked before any build or solve ----------------------------------------------


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda s: solve(s, "1-3"), "task must be a Task"),
        (lambda s: solve(s, Task.between_targets(1, 3), nodes="100"), "nodes must be an integer"),
        (lambda s: solve(s, Task.between_targets(1, 3), nodes=0), "nodes must be an integer"),
        (lambda s: solve("system", Task.between_targets(1, 3)), "system must be a BimanualSystem"),
        (lambda s: solve(s, Task.between_targets(1, 3), nodez=50), "unknown option(s) nodez"),
        (
            lambda s: solve(s, Task.between_targets(1, 3), options=OcpOptions(nodes=50), nodes=60),
            "nodes=60 conflicts with options.nodes=50",
        ),
        (
            lambda s: solve(
                s, Task.between_targets(1, 3), options=OcpOptions(solver="ipopt"), solver="fatrop"
            ),
            "solver='fatrop' conflicts with options.solver='ipopt'",
        ),
        (lambda s: solve(s, Task.between_targets(1, 3, duration=1e6)), "duration must lie"),
        (lambda s: solve(s, Task.between_targets(1, 3), cost=3), "cost must be a string"),
        (lambda s: Task(start="0,0.45,0", goal=(0, 0.35, 0)), "start must be three"),
        (lambda s: Task(start=(0, 0.45, 0), goal=(0, 0.35, 0), fint="10"), "fint must be"),
    ],
)
def test_api_misuse_is_an_input_error(system, call, message):
    with pytest.raises(InputError) as error:
        call(system)
    assert message in str(error.value)


def test_numpy_scalars_are_numbers():
    task = Task((0, 0.45, 0), (0, 0.35, 0), duration=np.float32(1.0), fint=np.float64(5.0))
    assert task.duration == 1.0 and task.fint == (5.0, 5.0)
    assert OcpOptions(nodes=np.int64(50)).nodes == 50


def test_check_of_a_diverged_iterate_is_bounded(system):
    """Huge alternating torque rates: the re-integration gives up within its budget of steps
    (about 0.4 s here)."""
    import time

    from bimanual.interval_flow import max_steps
    from bimanual.ocp import initial_guess
    from bimanual.solution import Solution

    task = Task.between_targets(1, 3)
    guess = initial_guess(system, task, 20)
    states, controls = guess[:12].T.copy(), guess[12:, :-1].T.copy()
    controls[:] = 1e6 * np.sign(np.random.default_rng(0).standard_normal(controls.shape))
    states[:, 6:] += 200.0
    solution = Solution.from_nodes(system, task, states, controls, cost={})
    started = time.perf_counter()
    check = solution.check()["dynamics_residual"]
    assert time.perf_counter() - started < 5.0
    assert not check.passed and check.value == np.inf
    assert f"stopped after {max_steps(20)} steps" in check.detail
    states[3, 0] = np.nan  # a non-finite iterate is not integrated at all
    nan_solution = Solution.from_nodes(system, task, states, controls, cost={})
    assert "not finite" in nan_solution.check()["dynamics_residual"].detail


def test_a_non_3r_chain_solves_on_the_compiled_path(tmp_path, monkeypatch, caplog):
    """Gantry (PPR) arms, Newton IK: the NLP compiles (no fallback) and gives minimum jerk."""
    import logging

    monkeypatch.setenv("BIMANUAL_CACHE", str(tmp_path / "cache"))
    system = BimanualSystem.from_json(write_gantry_system(tmp_path))
    assert str(system.arms["left"].ik_method).startswith("Newton")
    task = Task(start=(-0.1, 0.40, 0.0), goal=(0.1, 0.50, 0.2), duration=1.0)
    from bimanual import solution_checks

    integrated = []  # the rates the check integrated: the library's, compiled
    real_end_states = solution_checks.end_states
    monkeypatch.setattr(
        solution_checks,
        "end_states",
        lambda rate, *rest: integrated.append(rate.class_name()) or real_end_states(rate, *rest),
    )
    with caplog.at_level(logging.WARNING, logger="bimanual.nlp_cache"):
        sol = solve(system, task, nodes=20, compile=True)
    assert sol.options["compiled"] is True and "without compiled" not in caplog.text
    assert integrated == ["External"]
    assert list((tmp_path / "cache").glob("nlp_*.so")), "no library was compiled"
    assert sol.status == "solved", sol.message
    s = sol.t / task.duration
    delta = np.array(task.goal) - np.array(task.start)
    expected = np.array(task.start)[None, :2] + delta[None, :2] * minimum_jerk_shape(s)[:, None]
    assert np.abs(sol.p[:, :2] - expected).max() < 2e-3


def test_one_kernel_library_serves_every_number_of_intervals_and_substeps(tmp_path, monkeypatch):
    """The library holds one interval's kernels: compiled for N = 20, it serves N = 12 and
    N = 10 with 3 RK4 substeps (no compile), with the optimum of the uncompiled NLP."""
    from bimanual import nlp_cache, ocp

    monkeypatch.setenv("BIMANUAL_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(ocp, "_PROBLEMS", ocp.OrderedDict())
    gantry = BimanualSystem.from_json(write_gantry_system(tmp_path))
    task = Task(start=(-0.1, 0.40, 0.0), goal=(0.1, 0.50, 0.2), duration=1.0)
    assert solve(gantry, task, nodes=20, compile=True).options["compiled"]

    def no_compile(*args, **kwargs):
        raise AssertionError("compiled again")

    monkeypatch.setattr(nlp_cache, "build_library", no_compile)
    for nodes, substeps in ((12, None), (10, 3)):
        compiled = solve(gantry, task, nodes=nodes, substeps=substeps, compile=True)
        uncompiled = solve(gantry, task, nodes=nodes, substeps=substeps, compile=False)
        assert compiled.options["compiled"] and not uncompiled.options["compiled"]
        assert compiled.status == "solved", compiled.message
        assert compiled.objective == pytest.approx(uncompiled.objective, rel=1e-9)
    assert len(list((tmp_path / "cache").glob("nlp_*.so"))) == 1


def test_one_library_compiled_in_the_background_serves_every_system_of_the_structure(
    tmp_path, monkeypatch
):
    """compile="auto": the first solve is uncompiled and starts a background compile; then
    other link masses, palm distance, handle, mu, gravity, weight share and duration solve on
    that library (no compile), with the optimum of an uncompiled NLP built for them."""
    import time

    from bimanual import nlp_cache, ocp

    monkeypatch.setenv("BIMANUAL_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv(nlp_cache.BACKGROUND_ENV, "1")
    monkeypatch.setattr(ocp, "_PROBLEMS", ocp.OrderedDict())
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    first = BimanualSystem.from_json(write_gantry_system(tmp_path / "a", 0.30, mass=0.5))
    other = BimanualSystem.from_json(write_gantry_system(tmp_path / "b", 0.34, mass=1.2))
    other = other.replace(handle=other.handle.with_mass(1.4), mu=0.8, gravity=9.7, weight_share=0.4)
    assert other.structure_key == first.structure_key

    def task(duration: float = 1.0) -> Task:
        return Task(start=(-0.1, 0.40, 0.0), goal=(0.1, 0.50, 0.2), duration=duration, fint=30.0)

    sol = solve(first, task(), nodes=10, substeps=1)
    assert sol.status == "solved", sol.message
    assert sol.options["compile"] == "auto" and not sol.options["compiled"]
    (problem,) = ocp._PROBLEMS.values()
    assert problem.background is not None, "no background compile was started"
    deadline = time.monotonic() + 600
    while not problem.background.ready() and time.monotonic() < deadline:
        time.sleep(0.5)
    assert problem.background.ready(), "the background compile did not finish"

    def no_compile(*args, **kwargs):
        raise AssertionError("compiled again")

    monkeypatch.setattr(nlp_cache, "build_library", no_compile)
    switched = solve(first, task(), nodes=10, substeps=1)
    assert switched.options["compiled"]  # this process switched to the library
    solver = problem.solver
    for duration in (1.0, 0.8):  # one RK4 step per interval: one graph for both durations
        sol = solve(other, task(duration), nodes=10, substeps=1)
        assert sol.status == "solved", sol.message
        assert sol.options["compiled"] and sol.options["warm_build"] and problem.solver is solver
    assert len(list((tmp_path / "cache").glob("nlp_*.so"))) == 1
    monkeypatch.setattr(ocp, "_PROBLEMS", ocp.OrderedDict())  # as in a new process
    loaded = solve(other, task(0.8), nodes=10, substeps=1, compile=True)
    assert loaded.options["compiled"] and not loaded.options["warm_build"]
    uncompiled = solve(other, task(0.8), nodes=10, substeps=1, compile=False)
    assert not uncompiled.options["compiled"]
    for result in (loaded, uncompiled):
        assert result.objective == pytest.approx(sol.objective, rel=1e-9)


@pytest.mark.parametrize("cop_limit, joint_limits", [(True, True), (False, False)])
def test_block_sparse_constraint_jacobian_equals_automatic_differentiation(
    system, cop_limit, joint_limits
):
    """The Jacobian IPOPT is given (assembled from per-interval SX Jacobians) against CasADi's
    own AD of the NLP's constraints, at a point off the initial guess."""
    import casadi as ca

    from bimanual.costs import parse_cost, with_regularization
    from bimanual.ocp import ShootingProblem

    weights = with_regularization(parse_cost("torque_change"))
    options = OcpOptions(
        nodes=12, substeps=2, compile=False, cop_limit=cop_limit, joint_limits=joint_limits
    )
    problem = ShootingProblem(system, weights, options)
    task = Task.between_targets(1, 3)
    w, params = point_off_guess(problem, system, task, seed=1)
    constraints = problem.solver.get_function("nlp_g")
    x = ca.MX.sym("x", w.size)
    p = ca.MX.sym("p", params.size)
    reference = ca.Function("reference", [x, p], [ca.jacobian(constraints(x, p), x)])
    g, jacobian = problem.constraint_jacobian(w, params)
    expected = reference(w, params).full()
    assert np.allclose(g.full(), constraints(w, params).full(), rtol=0, atol=1e-12)
    assert np.abs(jacobian.full() - expected).max() <= 1e-9 * np.abs(expected).max()
