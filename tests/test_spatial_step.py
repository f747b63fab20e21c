"""The closed-chain solution and the derivatives by the implicit function theorem
(`bimanual.spatial.step`) against Pinocchio's numerics, finite differences and CasADi's AD of
the explicit ODE."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

import bimanual as bm
from bimanual.spatial import SpatialSystem
from bimanual.spatial.kernels import compiled
from bimanual.spatial.ocp import (
    SpatialOptions,
    SpatialProblem,
    end_wrenches,
    initial_guess,
    null_directions,
)
from bimanual.spatial.step import closed_chain_solution, rk4_step


@pytest.fixture(scope="module")
def human():
    return SpatialSystem.from_robot("human")


def random_state(system: SpatialSystem, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A state with the handle at target 1 turning, arms inside their limits, any rates and
    torques (the equations hold for any state: closure enters at the acceleration level)."""
    rng = np.random.default_rng(seed)
    parts = [np.array([0.02, 0.4, 0.1])]
    for side in ("left", "right"):
        arm = system.arms[side]
        parts.append(rng.uniform(np.maximum(arm.lower, -2), np.minimum(arm.upper, 2)))
    parts.append(np.array([0.1, -0.2, 0.5]))
    parts += [rng.uniform(-1, 1, n) for n in system.sizes]
    parts += [rng.uniform(-5, 5, n) for n in system.sizes]
    return np.concatenate(parts), rng.uniform(-10, 10, system.nu)


def test_closed_chain_solution_satisfies_pinocchio_dynamics(human):
    """``z(x)`` solves each arm's equation of motion by `pin.rnea`, the palms' acceleration
    closure by Pinocchio's classical frame acceleration, and the handle's Newton-Euler equation
    (``A``, ``b`` written out by hand here); it equals the explicit ODE's accelerations."""
    x, _ = random_state(human)
    z = np.array(closed_chain_solution(human)(x)).ravel()
    p, q_l, q_r, pd, qd_l, qd_r, tau_l, tau_r = human.split(x)
    nl, nr = human.sizes
    pdd, qdd = z[:3], {"left": z[3 : 3 + nl], "right": z[3 + nl : 3 + nl + nr]}
    lam = {"left": z[3 + nl + nr : 9 + nl + nr], "right": z[9 + nl + nr :]}
    states = {"left": (q_l, qd_l, tau_l), "right": (q_r, qd_r, tau_r)}
    handle = human.handle
    force_on_handle = np.diag([handle.mass, handle.mass, handle.inertia_zz]) @ pdd
    for side, sign in (("left", -1.0), ("right", 1.0)):
        arm, (q, qd, tau) = human.arms[side], states[side]
        model, data = arm.model, arm.model.createData()
        jacobian = pin.computeFrameJacobian(
            model, data, q, arm.palm_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
        residual = pin.rnea(model, data, q, qd, qdd[side]) - tau + jacobian.T @ lam[side]
        assert np.abs(residual).max() < 1e-9
        # the contact centre sits at -+ w/2 along the handle's x axis: its twist is A pd
        lever = sign * handle.width / 2
        rx, ry = lever * np.cos(p[2]), lever * np.sin(p[2])
        a = np.zeros((6, 3))
        a[0] = [1, 0, -ry]
        a[1] = [0, 1, rx]
        a[5] = [0, 0, 1]
        b = -(pd[2] ** 2) * np.array([rx, ry, 0, 0, 0, 0])
        pin.forwardKinematics(model, data, q, qd, qdd[side])
        pin.updateFramePlacements(model, data)
        palm = pin.getFrameClassicalAcceleration(
            model, data, arm.palm_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        ).vector
        assert np.abs(palm - (a @ pdd + b)).max() < 1e-9
        force_on_handle -= a.T @ lam[side]
    assert np.abs(force_on_handle).max() < 1e-9
    explicit = [np.array(v).ravel() for v in human.function("accelerations")(x)]
    for ours, theirs in zip((pdd, qdd["left"], qdd["right"]), explicit):
        assert np.abs(ours - theirs).max() < 1e-8 * np.abs(theirs).max()  # two roundings of
        # an ill-conditioned solve (qdd up to 2600 rad/s^2 at this random state)


def test_step_jacobian_matches_ad_and_finite_differences(human):
    """The RK4 step's Jacobian by the implicit function theorem equals CasADi's AD of the RK4
    step of the explicit ODE (symbolic ``M^-1``) and central finite differences; with the
    compiled kernels it is the same."""
    x, u = random_state(human, seed=1)
    h, substeps = 0.02, 2
    step = rk4_step(human, substeps)
    jacobian = [np.array(j) for j in step.jacobian()(x, u, h, step(x, u, h))]
    xs, us, hs = ca.SX.sym("x", human.nx), ca.SX.sym("u", human.nu), ca.SX.sym("h")
    ode, y, s = human.function("ode"), xs, hs / substeps
    for _ in range(substeps):
        k1 = ode(y, us)
        k2 = ode(y + s / 2 * k1, us)
        k3 = ode(y + s / 2 * k2, us)
        k4 = ode(y + s * k3, us)
        y = y + s / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert (
        np.abs(
            np.array(ca.Function("f", [xs, us, hs], [y])(x, u, h)).ravel()
            - np.array(step(x, u, h)).ravel()
        ).max()
        < 1e-12
    )
    reference = ca.Function("j", [xs, us, hs], [ca.jacobian(y, ca.vertcat(xs, us, hs))])
    ad = np.array(reference(x, u, h))
    ours = np.hstack(jacobian)
    assert np.abs(ours - ad).max() < 1e-9 * max(1.0, np.abs(ad).max())
    rng = np.random.default_rng(2)
    for _ in range(3):
        direction = rng.standard_normal(human.nx + human.nu + 1)
        eps = 1e-6

        def value(t, direction=direction):
            w = np.r_[x, u, h] + t * direction
            return np.array(step(w[: human.nx], w[human.nx : -1], w[-1])).ravel()

        central = (value(eps) - value(-eps)) / (2 * eps)
        assert np.abs(central - ours @ direction).max() < 1e-5 * max(1.0, np.abs(central).max())
    kernels = compiled(human.closed_chain())
    assert kernels is not None, "no C compiler: the kernels were not compiled"
    fast = rk4_step(human, substeps, kernels)
    fast_jacobian = np.hstack([np.array(j) for j in fast.jacobian()(x, u, h, fast(x, u, h))])
    assert np.abs(fast_jacobian - ours).max() < 1e-12 * max(1.0, np.abs(ours).max())


def test_constraint_jacobian_equals_ad_of_the_nlp():
    """IPOPT's constraint Jacobian assembled from the steps and nodes equals CasADi's AD of the
    same NLP written with the explicit ODE (Panda pair, N = 10, at the initial guess); the
    implicit one evaluates the compiled step and path kernels."""
    system = bm.from_robots("panda", "panda")
    task = bm.Task.between_targets(1, 3, fint=15.0)
    problems = {
        kind: SpatialProblem(system, SpatialOptions(nodes=10, derivatives=kind).with_substeps(1.0))
        for kind in ("implicit", "ad")
    }
    assert problems["implicit"].compiled, "no C compiler: the kernels were not compiled"
    states, controls, corners = initial_guess(system, problems["ad"], task)
    w_start, w_goal = end_wrenches(system, task)
    arm_weights = [1.0, 1.0]  # the NLP's w: the arms' weights of the torque change
    params = np.r_[0.1, arm_weights, w_start, w_goal, null_directions(system, states)]
    point = problems["ad"].pack(states, controls, corners)
    (g_ad, j_ad), (g_new, j_new) = (
        problems[kind].solver.get_function("nlp_jac_g")(point, params)
        for kind in ("ad", "implicit")
    )
    assert np.abs(np.array(g_ad) - np.array(g_new)).max() < 1e-10
    j_ad, j_new = np.array(ca.densify(j_ad)), np.array(ca.densify(j_new))
    assert np.abs(j_ad - j_new).max() < 1e-9 * np.abs(j_ad).max()


def test_options_refuse_the_exact_hessian_with_implicit_derivatives():
    from bimanual.errors import InputError

    with pytest.raises(InputError, match="derivatives='ad'"):
        SpatialOptions(hessian="exact", derivatives="implicit")
    assert SpatialOptions(hessian="exact").derivatives == "ad"
    assert SpatialOptions().derivatives == "implicit"
    with pytest.raises(InputError, match="derivatives"):
        SpatialOptions(derivatives="numeric")


def test_per_instant_distribution_in_3d(human):
    """`bm.distribute` on a 3-D solution: every instant solved; the optimal control's own palm
    wrenches satisfy the same handle and hold equations (an independent feasible point), so the
    per-instant optimum has no more joint torque than they give (`pin.rnea` + ``J^T w``)."""
    from bimanual.spatial.distribution import _handle_rows

    solution = bm.solve(human, bm.Task.between_targets(1, 3, fint=15.0), nodes=12)
    distribution = bm.distribute(human, solution)
    assert distribution.solved and distribution.equality_residual.max() < 1e-8
    assert distribution.cone_margin.min() > -1e-7
    handle = human.handle
    ocp_torque = np.zeros(len(solution.t))
    for i in range(len(solution.t)):
        rows, rhs = _handle_rows(human, solution.p[i])
        rhs[:3] = np.diag([handle.mass, handle.mass, handle.inertia_zz]) @ solution.pdd[i]
        z = np.r_[solution.wrench_world["left"][i], solution.wrench_world["right"][i]]
        assert np.abs(rows @ z - rhs).max() < 1e-8
        for side in ("left", "right"):
            arm = human.arms[side]
            model, data = arm.model, arm.model.createData()
            q, qd, qdd = solution.q[side][i], solution.qd[side][i], solution.qdd[side][i]
            jacobian = pin.computeFrameJacobian(
                model, data, q, arm.palm_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            )
            w = solution.wrench_world[side][i]
            ocp_torque[i] += np.sum((pin.rnea(model, data, q, qd, qdd) + jacobian.T @ w) ** 2)
    assert np.all(distribution.torque_squared() <= ocp_torque * (1 + 1e-9))
    with pytest.raises(bm.errors.InputError, match="min_torque"):
        bm.distribute(human, solution, objective="min_fint")


def test_compare_in_3d_costs_by_hand(human):
    """`bm.compare` on a 3-D system: the global torque-change cost by forward differences of the
    torque states equals the optimiser's objective (the controls are those differences divided
    by h, exactly, since tau is integrated exactly by RK4 with piecewise-constant taudot)."""
    comparison = bm.compare(human, bm.Task.between_targets(1, 3, fint=15.0), nodes=12)
    summary = comparison.summary()
    assert summary["local_infeasible"] == 0
    assert summary["torque_change_cost_global"] == pytest.approx(
        comparison.global_solution.objective, rel=1e-9
    )
    assert summary["torque_change_cost_local"] > 0
