"""Per-instant QPs against an independent QP solver, equilibrium and the friction limit."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import numpy as np
import pytest
import qpsolvers

import bimanual as bm
from bimanual import distribution
from bimanual.arm import Arm
from bimanual.comparison import compare, torque_change_cost
from bimanual.distribution import Trajectory, as_trajectory, build_qps, distribute
from bimanual.errors import InputError, UnreachablePoseError
from bimanual.ocp import solve
from bimanual.system import BimanualSystem
from bimanual.task import Task


@pytest.fixture(scope="module")
def solution(system):
    return solve(system, Task.between_targets(1, 3))


def test_equality_and_exact_cones_hold_on_every_instant(system, solution):
    for objective in ("min_torque", "min_fint", "min_torque_fint"):
        dist = distribute(system, solution, objective=objective)
        assert np.all(dist.status_per_instant == "solved"), objective
        assert dist.equality_residual.max() <= 1e-8
        assert dist.forces.min_friction_margin >= -1e-9
        assert dist.forces.min_cop_margin >= -1e-9
        # torques reproduce the object's motion through the reduced dynamics
        for k in range(0, len(dist.t), 20):
            pdd = system.forward_dynamics(solution.p[k], solution.pd[k], dist.tau[k])
            assert np.allclose(pdd, solution.pdd[k], atol=1e-7)
            palm = system.contact_forces(solution.p[k], solution.pd[k], dist.tau[k])
            assert palm.fint == pytest.approx(dist.forces.fint[k], abs=1e-7)
            assert palm.mz_left == pytest.approx(dist.forces.mz_left[k], abs=1e-7)


def random_trajectory(count: int, seed: int = 0) -> Trajectory:
    rng = np.random.default_rng(seed)
    p = np.column_stack(
        [
            rng.uniform(-0.08, 0.08, count),
            rng.uniform(0.4, 0.52, count),
            rng.uniform(-0.05, 0.05, count),
        ]
    )
    pd = rng.normal(scale=0.3, size=(count, 3))
    pdd = rng.normal(scale=1.5, size=(count, 3))
    return Trajectory(np.arange(count) * 0.01, p, pd, pdd)


def quadprog_solution(data, k):
    """quadprog's optimum of instant ``k`` through qpsolvers; raises where it finds none."""
    finite_u, finite_l = data.u[k] < 1e19, data.l[k] > -1e19
    G = np.vstack([data.C[k][finite_u], -data.C[k][finite_l]])
    h = np.r_[data.u[k][finite_u], -data.l[k][finite_l]]
    x = qpsolvers.solve_qp(data.H[k], data.g[k], G, h, data.A[k], data.b[k], solver="quadprog")
    if x is None:
        raise ValueError("quadprog: constraints are inconsistent")
    return x


@pytest.mark.parametrize("objective", ["min_torque", "min_torque_fint"])
def test_optimum_agrees_with_quadprog_on_random_instants(system, objective):
    trajectory = random_trajectory(40)
    dist = distribute(system, trajectory, objective=objective)
    data = build_qps(system, trajectory, objective)
    for k in range(len(trajectory.t)):
        assert dist.status_per_instant[k] == "solved"
        z = np.array(
            [
                dist.forces.fn_left[k],
                dist.forces.ft_left[k],
                dist.forces.mz_left[k],
                dist.forces.fn_right[k],
                dist.forces.ft_right[k],
                dist.forces.mz_right[k],
            ]
        )
        reference = quadprog_solution(data, k)
        H, g = data.H[k], data.g[k]
        cost_z, cost_reference = (0.5 * x @ H @ x + g @ x for x in (z, reference))
        assert cost_z == pytest.approx(cost_reference, rel=1e-6, abs=1e-9)
        assert np.allclose(z, reference, rtol=1e-5, atol=1e-6)


def test_warm_start_along_a_trajectory_and_the_same_answer_in_any_order(system, solution):
    ordered = distribute(system, solution)
    order = np.random.default_rng(1).permutation(len(solution.t))
    shuffled = distribute(
        system,
        Trajectory(solution.t[order], solution.p[order], solution.pd[order], solution.pdd[order]),
    )
    assert np.allclose(shuffled.tau, ordered.tau[order], atol=1e-6)
    # every instant of the trajectory but the first starts from its predecessor's solution
    assert ordered.iterations.mean() < 0.5 * shuffled.iterations.mean()


@pytest.mark.parametrize("mu", [1.0, 0.7])
def test_static_hold_with_minimum_fint_sits_on_the_friction_limit(system, mu):
    held = system.replace(mu=mu)
    still = Trajectory(
        np.zeros(1), np.array([[0.0, 0.45, 0.0]]), np.zeros((1, 3)), np.zeros((1, 3))
    )
    dist = distribute(held, still, objective="min_fint")
    fz_left, fz_right = held.fz
    assert dist.forces.fn_left[0] == pytest.approx(fz_left / mu, abs=1e-6)
    assert dist.forces.fn_right[0] == pytest.approx(fz_right / mu, abs=1e-6)
    assert dist.forces.min_friction_margin == pytest.approx(0.0, abs=1e-6)


def with_wrist_effort(system, effort: float, folder) -> BimanualSystem:
    """The system with both wrists' URDF effort limit set to ``effort`` [N m]."""
    arms = []
    for side in ("left", "right"):
        arm = system.arms[side]
        text = re.sub(
            r'(<joint name="wrist".*?effort=")[^"]*',
            lambda match: f"{match.group(1)}{float(effort)!r}",
            arm.urdf.read_text(),
            flags=re.S,
        )
        path = folder / f"{side}_arm.urdf"
        path.write_text(text)
        arms.append(Arm(side, path, arm.base))
    return BimanualSystem(*arms, handle=system.handle, mu=system.mu)


@pytest.mark.parametrize("fraction", [0.99, 0.9])
def test_binding_torque_limits_agree_with_quadprog(system, solution, tmp_path, fraction):
    """Wrist limits below the unlimited optimum's peak: the instants that break them are solved
    again with the torque rows (0.99), or found infeasible as quadprog finds them (0.9)."""
    unlimited = distribute(system, solution)
    effort = fraction * np.abs(unlimited.tau[:, [2, 5]]).max()
    limited_system = with_wrist_effort(system, effort, tmp_path)
    dist = distribute(limited_system, solution)
    data = build_qps(limited_system, as_trajectory(solution))
    solved = dist.status_per_instant == "solved"
    assert np.abs(dist.tau[solved][:, [2, 5]]).max() <= effort + 1e-8
    assert solved.all() if fraction == 0.99 else 0 < solved.sum() < len(solved)
    for k in range(len(solved)):
        if solved[k]:
            tau = data.tau_free[k] + data.torque_map[k] @ quadprog_solution(data, k)
            assert np.allclose(dist.tau[k], tau, atol=1e-6), k
        else:
            with pytest.raises(ValueError, match="inconsistent"):
                quadprog_solution(data, k)


def test_a_solver_result_that_fails_the_checks_is_never_reported_solved(
    system, solution, tmp_path, monkeypatch
):
    """Instants rejected by the fast pass are solved again; a solve that returns a point
    breaking the limits (simulated here) leaves the instant "failed" with NaN forces."""
    unlimited = distribute(system, solution)
    effort = 0.99 * np.abs(unlimited.tau[:, [2, 5]]).max()
    limited_system = with_wrist_effort(system, effort, tmp_path)
    monkeypatch.setattr(
        distribution.instants,  # where the retry policy looks it up
        "_from_feasible_point",
        lambda data, k, start: (np.zeros(6), np.zeros(3), np.zeros(data.C.shape[1]), 0),
    )
    dist = distribute(limited_system, solution)
    failed = dist.status_per_instant == "failed"
    assert failed.any() and dist.summary()["failed"] == failed.sum()
    assert np.all(np.isnan(dist.tau[failed]))
    assert np.abs(dist.tau[~failed][:, [2, 5]]).max() <= effort + 1e-8
    assert {item["cause"] for item in dist.infeasible_instants} == {
        "ProxSuite did not converge on a feasible QP"
    }


def test_status_of_every_instant_agrees_with_quadprog_on_slippery_random_instants(system):
    """mu = 0.03 and large accelerations: about 7 % of the instants are infeasible, and a few
    are feasible only on the boundary (the relaxed QP leaves a slack of 3e-8 to 1e-7 N there;
    they were reported infeasible before the `NEARLY_FEASIBLE` rule)."""
    rng = np.random.default_rng(42)
    count = 5000
    pose = np.column_stack(
        [
            rng.uniform(-0.1, 0.1, count),
            rng.uniform(0.4, 0.54, count),
            rng.uniform(-0.1, 0.1, count),
        ]
    )
    trajectory = Trajectory(
        np.arange(count) * 0.01,
        pose,
        rng.normal(scale=0.5, size=(count, 3)),
        rng.normal(scale=8, size=(count, 3)),
    )
    slippery = system.replace(mu=0.03)
    dist = distribute(slippery, trajectory, objective="min_fint")
    data = build_qps(slippery, trajectory, "min_fint")
    infeasible = 0
    for k in range(count):
        try:
            reference = quadprog_solution(data, k)
        except ValueError:
            infeasible += 1
            assert dist.status_per_instant[k] == "infeasible", k
            continue
        assert dist.status_per_instant[k] == "solved", k
        assert dist.forces.fint[k] == pytest.approx(reference[0] + reference[3], rel=1e-6)
    assert 0.03 * count < infeasible < 0.15 * count


def test_tiny_mu_reports_infeasible_instants(system, solution):
    dist = distribute(system.replace(mu=0.005), solution)
    assert np.all(dist.status_per_instant == "infeasible")
    assert all(item["missing_margin_N"] > 0 for item in dist.infeasible_instants)
    assert dist.summary()["infeasible"] == len(dist.t)


def test_normal_force_beyond_the_torque_limits_is_infeasible_whatever_the_friction(
    system, solution
):
    dist = distribute(system, solution, fn_min=500.0)  # a 500 N squeeze needs > 120 N m
    assert np.all(dist.status_per_instant == "infeasible")
    assert all(
        item["missing_margin_N"] is None and item["cause"].startswith("torque limits")
        for item in dist.infeasible_instants
    )
    assert np.all(np.isnan(dist.tau)) and dist.summary()["fint_N"]["min"] is None
    data = build_qps(system, as_trajectory(solution), fn_min=500.0)
    for k in (0, 50, 100):
        with pytest.raises(ValueError, match="inconsistent"):
            quadprog_solution(data, k)


@pytest.mark.parametrize(
    "options, message",
    [
        ({"objective": "min_energy"}, "objective must be one of"),
        ({"fn_min": -5.0}, "fn_min must be a finite number >= 0"),
        ({"fn_min": float("nan")}, "fn_min must be a finite number >= 0"),
        ({"objective": "min_torque_fint", "fint_weight": -1.0}, "fint_weight must be a finite"),
        ({"facets": 4.5}, "facets must be an integer >= 4"),
        ({"torque_weights": [1.0, 1.0, 1.0]}, "torque_weights must be 6 positive numbers"),
    ],
)
def test_bad_options_name_the_option(system, options, message):
    with pytest.raises(InputError, match=message):
        distribute(system, random_trajectory(2), **options)


def test_an_unreachable_instant_names_the_instant_and_the_arm(system):
    trajectory = random_trajectory(5)
    p = trajectory.p.copy()
    p[3] = [0.0, 0.9, 0.0]
    with pytest.raises(UnreachablePoseError, match=r"t = 0\.030 s \(instant 3\).*left arm"):
        distribute(system, Trajectory(trajectory.t, p, trajectory.pd, trajectory.pdd))


def test_compare_global_and_local(system, tmp_path):
    comparison = compare(system, Task.between_targets(2, 3), nodes=40, compile=False)
    summary = comparison.summary()
    assert summary["global_status"] == "solved" and summary["local_infeasible"] == 0
    assert summary["fint_rmse_N"] > 0
    # (no claim that the local torques cost more: they do not meet the global problem's end
    # conditions, so the global optimum is no lower bound for them)
    bm.save(comparison, tmp_path)  # its files and its figure
    assert json.loads((tmp_path / "compare.json").read_text())["fint_rmse_N"] == pytest.approx(
        summary["fint_rmse_N"]
    )
    assert (tmp_path / "compare.png").stat().st_size > 1000


def test_torque_change_cost_of_a_ramp():
    t = np.linspace(0, 2, 201)
    tau = np.outer(t, [1.0, 2.0, 0, 0, 0, 0])
    assert torque_change_cost(t, tau) == pytest.approx(0.5 * 5 * 2)


def test_distribute_command(tmp_path):
    def run(*args):
        return subprocess.run(
            [sys.executable, "-m", "bimanual.cli", *args], capture_output=True, text=True
        )

    result = run("solve", "4-1", "--nodes", "30", "--no-compile", "--out", str(tmp_path))
    assert result.returncode == 0, result.stderr
    result = run(
        "distribute", str(tmp_path), "--objective", "min_fint", "--json", str(tmp_path / "d.json")
    )
    assert result.returncode == 0, result.stderr
    summary = json.loads((tmp_path / "dist_summary.json").read_text())
    assert (
        summary["qps"] == 31
        and summary["infeasible"] == 0
        and summary["max_equality_residual_N"] < 1e-8
    )
    header = (tmp_path / "distribution.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "t" and "status" in header and "fint" in header and "tau_right_3" in header
    assert run("distribute", str(tmp_path / "nothing")).returncode == 2
    result = run("distribute", str(tmp_path), "--fn-min", "500", "--out", str(tmp_path / "squeeze"))
    assert result.returncode == 3
    assert "31 of 31 instants not solved: torque limits, fn_min" in result.stderr


def test_solved_means_optimal_dual_residual_and_gap(system, solution):
    """The KKT conditions checked independently of the module: stationarity from the QP data
    and multipliers recovered by least squares on the active rows."""
    dist = distribute(system, solution)
    summary = dist.summary()
    assert summary["max_dual_residual"] <= distribution.DUAL_TOLERANCE
    assert summary["max_duality_gap"] <= distribution.GAP_TOLERANCE
    data = build_qps(system, as_trajectory(solution))
    for k in range(0, len(dist.t), 25):
        z = np.array(
            [dist.forces.fn_left[k], dist.forces.ft_left[k], dist.forces.mz_left[k]]
            + [dist.forces.fn_right[k], dist.forces.ft_right[k], dist.forces.mz_right[k]]
        )
        values = data.C[k] @ z
        active = (np.abs(values - data.u[k]) < 1e-7) | (np.abs(values - data.l[k]) < 1e-7)
        rows = np.vstack([data.A[k], data.C[k][active]])
        gradient = data.H[k] @ z + data.g[k]
        multipliers, *_ = np.linalg.lstsq(rows.T, -gradient, rcond=None)
        assert np.abs(rows.T @ multipliers + gradient).max() < 1e-6  # stationarity holds


def test_bm_compare_stays_the_function_after_its_module_is_imported():
    """Importing the module ``bimanual.comparison`` (as this file does) must not shadow the
    function ``bm.compare`` (fresh interpreter: the import order is the point)."""
    import subprocess
    import sys

    code = (
        "from bimanual.comparison import torque_change_cost\n"
        "import bimanual as bm\n"
        "assert callable(bm.compare) and bm.compare.__module__ == 'bimanual.api'\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
