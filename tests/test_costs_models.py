"""The per-arm costs and the manipulandum's drag (issue 23 items 2-5): the commanded torque change,
arm weights, the handle's viscous drag and the regularised minimum-torque cost, each against a
value derived here by hand (finite differences of the IK, sums of the controls, Newton's law)."""

from __future__ import annotations

import numpy as np
import pytest

import bimanual as bm
from bimanual.costs import TORQUE_REGULARIZATION
from bimanual.errors import InputError, OptionError

NODES = 30
C = 20.0  # manipulandum drag for the tests [N s/m]


@pytest.fixture(scope="module")
def system():
    return bm.BimanualSystem.default()


@pytest.fixture(scope="module")
def task():
    return bm.Task.parse_motion("1-3")


@pytest.fixture(scope="module")
def reference(system, task):
    """The paper's minimum torque change, N = 30."""
    solution = bm.solve(system, task, nodes=NODES)
    assert solution.status == "solved", solution.message
    return solution


def _joint_accelerations_by_ik(system, p, pd, pdd, step=1e-3):
    """``qdd`` of both arms by central differences of the IK along ``p + pd t + pdd t^2 / 2``
    (no Jacobian, no drift term: independent of the closure's Gamma and a)."""
    path = [np.asarray(p) + pd * t + 0.5 * pdd * t**2 for t in (-step, 0.0, step)]
    q = [np.concatenate(system.ik(point)) for point in path]
    return (q[0] - 2 * q[1] + q[2]) / step**2


def _controls(solution):
    return np.hstack([solution.taudot["left"], solution.taudot["right"]])[: solution.nodes]


def test_joint_accelerations_are_the_second_derivative_of_the_ik(system):
    """``qdd_i = Gamma_i^-1 (pdd - a_i)`` of `joint_accelerations` against finite differences
    of the closed-form IK along a path with the same ``p, pd, pdd``."""
    import casadi as ca

    from bimanual.system_functions import joint_accelerations

    p, pd, pdd = np.array([0.03, 0.42, 0.1]), np.array([0.2, -0.3, 0.5]), np.array([1.0, 2.0, -3])
    symbols = [ca.SX.sym(name, 3) for name in ("p", "pd", "pdd")]
    theta = ca.SX.sym("theta", system.theta.size)
    qdd = ca.Function("qdd", [*symbols, theta], [joint_accelerations(system, *symbols, theta)])
    by_closure = np.array(qdd(p, pd, pdd, system.theta)).ravel()
    by_ik = _joint_accelerations_by_ik(system, p, pd, pdd)
    assert np.abs(by_closure - by_ik).max() < 1e-4 * max(1.0, np.abs(by_ik).max())


def test_commanded_torque_change_without_viscosity_is_torque_change(system, task, reference):
    """With B = 0, 1/2 |taudot + B qdd|^2 is 1/2 |taudot|^2: the same optimum (the commanded
    cost by the midpoint rule, the torque change exactly: equal for a constant control)."""
    commanded = bm.solve(system, task, nodes=NODES, cost="commanded_torque_change")
    assert commanded.status == "solved", commanded.message
    assert commanded.objective == pytest.approx(reference.objective, rel=1e-10, abs=0)


def test_commanded_torque_change_with_viscosity_is_its_integral(system, task, reference):
    """With B = (0.5, 0.8) N m s/rad the objective is 1/2 integral |taudot + B qdd|^2 dt,
    recomputed here by the trapezoid rule over the nodes with qdd from the IK's finite
    differences (O(h^2): 1 % at N = 30), and larger than without viscosity."""
    viscosity = (0.5, 0.8)
    solution = bm.solve(
        system, task, nodes=NODES, cost="commanded_torque_change", viscosity=viscosity
    )
    assert solution.status == "solved", solution.message
    assert solution.options["viscosity"] == viscosity
    nq = system.arms["left"].nq
    b = np.r_[np.full(nq, viscosity[0]), np.full(system.arms["right"].nq, viscosity[1])]
    qdd = np.array(
        [
            _joint_accelerations_by_ik(system, solution.p[k], solution.pd[k], solution.pdd[k])
            for k in range(solution.nodes + 1)
        ]
    )
    u, h = _controls(solution), solution.t[1] - solution.t[0]
    integrand_start = 0.5 * np.sum((u + b * qdd[:-1]) ** 2, axis=1)
    integrand_end = 0.5 * np.sum((u + b * qdd[1:]) ** 2, axis=1)
    by_hand = float(np.sum(h / 2 * (integrand_start + integrand_end)))
    assert solution.objective == pytest.approx(by_hand, rel=1e-2)
    assert solution.objective > 1.2 * reference.objective


def test_arm_weights_scale_each_arms_share(system, task, reference):
    """(1, 1) changes nothing; (2, 2) doubles the objective at the same optimum; (3, 1) gives
    3 J_left + J_right with J_arm = 1/2 sum_k h |u_k,arm|^2 (torque change: exact)."""
    ones = bm.solve(system, task, nodes=NODES, arm_weights=(1.0, 1.0))
    assert ones.objective == reference.objective and ones.iterations == reference.iterations
    doubled = bm.solve(system, task, nodes=NODES, arm_weights=(2.0, 2.0))
    assert doubled.status == "solved", doubled.message
    assert doubled.objective == pytest.approx(2 * reference.objective, rel=1e-9)
    assert np.abs(doubled.p - reference.p).max() < 1e-6
    weighted = bm.solve(system, task, nodes=NODES, arm_weights=(3.0, 1.0))
    assert weighted.status == "solved", weighted.message
    u, h = _controls(weighted), weighted.t[1] - weighted.t[0]
    nq = system.arms["left"].nq
    by_hand = 3 * 0.5 * h * np.sum(u[:, :nq] ** 2) + 0.5 * h * np.sum(u[:, nq:] ** 2)
    assert weighted.objective == pytest.approx(by_hand, rel=1e-10)
    # the heavier-weighted left arm changes its torques less than the equal-weight optimum
    assert np.sum(u[:, :nq] ** 2) < np.sum(_controls(reference)[:, :nq] ** 2)


def test_drag_is_minus_c_v_in_the_object_equation(system):
    """Newton's law by hand, ``M_obj pdd = F_left + F_right - c [v; 0]``, with the palm wrenches
    of the dynamics; at rest (v = 0) the drag is none; the grip torques for a constant
    velocity (accelerating wrenches of sum c v, `bimanual.grips`) give pdd = 0 exactly."""
    damped = system.replace(handle=system.handle.with_object_damping(C))
    p, pd = np.array([0.02, 0.42, 0.05]), np.array([0.3, -0.2, 0.4])
    tau = damped.static_grip(p)
    pdd = damped.forward_dynamics(p, pd, tau)
    _, _, left, right = damped.functions.motion(p, pd, tau)
    mass = np.diag([damped.handle.mass, damped.handle.mass, damped.handle.inertia_zz])
    net = np.array(left).ravel() + np.array(right).ravel()
    assert np.abs(mass @ pdd - (net - C * np.r_[pd[:2], 0.0])).max() < 1e-12
    assert np.abs(pdd - system.forward_dynamics(p, pd, tau)).max() > 1.0  # the drag is felt
    rest = np.zeros(3)
    at_rest = damped.forward_dynamics(p, rest, tau)
    assert np.array_equal(at_rest, system.forward_dynamics(p, rest, tau))
    cruise = damped.grip(p, pd, np.zeros(3), fint=10.0)  # constant velocity
    assert np.abs(damped.forward_dynamics(p, pd, cruise)).max() < 1e-10
    _, _, left, right = damped.functions.motion(p, pd, cruise)
    net = np.array(left).ravel() + np.array(right).ravel()
    assert np.abs(net - C * np.r_[pd[:2], 0.0]).max() < 1e-10


def test_solve_with_drag_passes_checks_that_use_the_drag(system, task, reference, tmp_path):
    """A solve with c = 20 N s/m passes every check; re-checked without the drag its dynamics
    residual fails; system.json carries c, and the system read back is the same."""
    damped = system.replace(handle=system.handle.with_object_damping(C))
    solution = bm.solve(damped, task, nodes=NODES)
    assert solution.status == "solved", solution.message
    assert not solution.failed_checks()
    assert solution.objective > reference.objective  # pushing against the drag costs torque
    solution.system = system  # the same trajectory, the drag left out of the checks
    solution.check()
    assert "dynamics_residual" in {c.name for c in solution.failed_checks()}
    solution.system = damped
    read = bm.BimanualSystem.from_json(damped.save(tmp_path))
    assert read.handle.object_damping == C
    assert np.array_equal(read.theta, damped.theta)


def test_torque_cost_solves_with_its_regularisation(system, task):
    """Minimum torque alone put no price on torque jumps (IPOPT's iteration limit on every
    motion); with the tiny torque-change term it solves, and the summary says so."""
    solution = bm.solve(system, task, nodes=NODES, cost="torque")
    assert solution.status == "solved", solution.message
    assert solution.iterations < 100
    assert solution.cost == {"torque": 1.0, "torque_change": TORQUE_REGULARIZATION}


def test_options_without_their_terms_are_refused_by_name(system, task):
    with pytest.raises(OptionError, match="viscosity") as error:
        bm.solve(system, task, nodes=NODES, viscosity=(0.5, 0.5))
    assert error.value.option == "viscosity"
    with pytest.raises(OptionError, match="arm_weights") as error:
        bm.solve(system, task, nodes=NODES, cost="min_jerk", arm_weights=(2.0, 1.0))
    assert error.value.option == "arm_weights"
    # (1, 1) is the default, refused nowhere
    for value in (-1.0, 101.0, float("nan")):
        with pytest.raises(InputError, match="object_damping"):
            bm.Handle(object_damping=value)
    with pytest.raises(InputError, match="object_damping"):
        system.handle.with_object_damping(-1.0)


def test_spatial_model_drag_and_arm_weights_match_the_planar_model(system, task):
    """The 3-D formulation of the planar arms with c = 5 N s/m and arm weights (2, 1) reaches
    the reduced model's optimum (the 3-D model's drag is in the handle's bias, its arm weights
    scale its u residual), and its Pinocchio checks hold; commanded_torque_change and a
    viscosity are refused by name."""
    from bimanual.spatial import SpatialSystem

    damped = system.replace(handle=system.handle.with_object_damping(5.0))
    reduced = bm.solve(damped, task, nodes=NODES, arm_weights=(2.0, 1.0))
    spatial_system = SpatialSystem.from_planar(damped)
    with pytest.raises(OptionError, match="commanded_torque_change"):
        bm.solve(spatial_system, task, nodes=NODES, cost="commanded_torque_change")
    with pytest.raises(OptionError, match="viscosity"):
        bm.solve(spatial_system, task, nodes=NODES, viscosity=0.5)
    spatial = bm.solve(spatial_system, task, nodes=NODES, arm_weights=(2.0, 1.0))
    assert reduced.status == "solved", reduced.message
    assert spatial.status == "solved", spatial.message
    assert not spatial.failed_checks()
    assert spatial.objective == pytest.approx(reduced.objective, rel=1e-6)
    assert np.abs(spatial.p - reduced.p).max() < 1e-6


def test_sweep_spec_carries_the_cost_options_and_refuses_them_without_their_terms():
    """A sweep's viscosity and arm weights are settings every case shares (absent when not
    given, so that older sweeps resume); each cost of the grid is checked against them."""
    from bimanual.sweeps.spec import SweepSpec

    spec = SweepSpec(costs=("commanded_torque_change",), viscosity=(0.5, 0.3), arm_weights=2.0)
    assert spec.settings()["viscosity"] == [0.5, 0.3]
    assert spec.settings()["arm_weights"] == [2.0, 2.0]
    assert "viscosity" not in SweepSpec().settings()
    with pytest.raises(InputError, match="cost 'torque_change'.*viscosity"):
        SweepSpec(costs=("commanded_torque_change", "torque_change"), viscosity=0.5)
    with pytest.raises(InputError, match="arm_weights"):
        SweepSpec(costs=("min_jerk",), arm_weights=(2.0, 1.0))
