"""System numbers as NLP parameters: one NLP serves every system of a structure, and computes
each system's own dynamics (checked against Pinocchio's algorithms on that system's models)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from bimanual import ocp
from bimanual.anthropometry import Subject
from bimanual.handle import Handle
from bimanual.ocp import solve
from bimanual.parameters import ParameterTable
from bimanual.system import SIDES, BimanualSystem
from bimanual.task import Task


@pytest.fixture
def problems(monkeypatch):
    """An empty in-process cache of built NLPs for the test."""
    monkeypatch.setattr(ocp, "_PROBLEMS", ocp.OrderedDict())
    return ocp._PROBLEMS


@pytest.fixture(scope="module")
def other() -> BimanualSystem:
    """Another subject, the heavy handle, another mu, gravity and weight share."""
    subject = Subject(name="tall", height_m=1.92, mass_kg=88.0)
    system = BimanualSystem.from_subject(subject, handle=Handle.named("heavy"), mu=0.8)
    return system.replace(gravity=9.79, weight_share=0.45)


def pinocchio_motion(system: BimanualSystem, p, pd, tau):
    """``pdd`` and both wrenches from Pinocchio's algorithms on the system's own arm models.

    Per arm: the joint angles from the toolkit's IK, checked by Pinocchio's forward kinematics;
    ``Gamma`` from Pinocchio's frame Jacobian shifted to ``P``; the drift from its classical
    frame acceleration at ``qdd = 0``; ``M`` and ``h`` from CRBA and NLE. Then the linear system
    ``pdd + Gamma M^-1 Gamma^T F_i = Gamma M^-1 (tau_i - h_i) + drift_i`` (each arm) and
    ``M_obj pdd = F_left + F_right``, for ``pdd, F_left, F_right``.
    """
    handle = system.handle
    matrix, rhs = np.zeros((9, 9)), np.zeros(9)
    matrix[6:, :3] = np.diag([handle.mass, handle.mass, handle.inertia_zz])
    for k, side in enumerate(SIDES):
        arm = system.arms[side]
        model, data = arm.model, arm.model.createData()
        palm_pose = np.array(system.palm_pose(p, side)).ravel()
        q = system.ik(p)[k]
        pin.framesForwardKinematics(model, data, q)
        placement = data.oMf[arm.palm_id]
        assert np.allclose(placement.translation[:2], palm_pose[:2], atol=1e-9)
        yaw = np.arctan2(placement.rotation[1, 0], placement.rotation[0, 0])
        assert abs(np.remainder(yaw - palm_pose[2] + np.pi, 2 * np.pi) - np.pi) < 1e-9
        r = np.asarray(p[:2]) - placement.translation[:2]  # P relative to the contact centre
        jacobian = pin.computeFrameJacobian(model, data, q, arm.palm_id, pin.LOCAL_WORLD_ALIGNED)
        shift = np.array([[1.0, 0.0, -r[1]], [0.0, 1.0, r[0]], [0.0, 0.0, 1.0]])
        gamma = shift @ jacobian[[0, 1, 5], :]
        qd = np.linalg.solve(gamma, pd)
        pin.forwardKinematics(model, data, q, qd, np.zeros(arm.nq))
        pin.updateFramePlacements(model, data)
        acc = pin.getFrameClassicalAcceleration(model, data, arm.palm_id, pin.LOCAL_WORLD_ALIGNED)
        alpha, omega = acc.angular[2], pd[2]
        drift = np.r_[acc.linear[:2] + alpha * np.array([-r[1], r[0]]) - omega**2 * r, alpha]
        mass = pin.crba(model, data, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        bias = pin.nle(model, data, q, qd)
        mobility = gamma @ np.linalg.inv(mass)
        rows = slice(3 * k, 3 * k + 3)
        matrix[rows, :3] = np.eye(3)
        matrix[rows, 3 + 3 * k : 6 + 3 * k] = mobility @ gamma.T
        rhs[rows] = mobility @ (tau[3 * k : 3 * k + 3] - bias) + drift
        matrix[6:, 3 + 3 * k : 6 + 3 * k] = -np.eye(3)
    solution = np.linalg.solve(matrix, rhs)
    return solution[:3], solution[3:6], solution[6:]


def test_the_structure_key_ignores_the_numbers_and_theta_holds_them(system, other):
    assert other.structure_key == system.structure_key
    assert other.theta.size == system.theta.size and not np.allclose(other.theta, system.theta)
    for changed in (system.replace(mu=0.5), system.replace(handle=system.handle.with_mass(1.95))):
        assert changed.structure_key == system.structure_key


def test_a_new_subject_mass_mu_and_duration_reuse_the_nlp_and_solve_its_own_dynamics(
    system, other, problems
):
    def task(duration: float = 1.0) -> Task:
        return Task.between_targets(1, 3, duration=duration, fint=35.0)

    solve(system, task(), nodes=30, compile=False)
    (problem,) = problems.values()
    solver = problem.solver
    for duration in (1.0, 0.95):  # both 4 RK4 steps per interval (N = 30): the same graph
        sol = solve(other, task(duration), nodes=30, compile=False)
        assert sol.status == "solved", sol.message
        assert sol.options["warm_build"] and list(problems.values()) == [problem]
        assert problem.solver is solver  # no new solver, no new graph
    # the NLP built for the default system computes the other system's dynamics at its nodes
    theta = other.theta
    for k in range(0, 31, 6):
        p, pd, tau = sol.p[k], sol.pd[k], np.r_[sol.tau["left"][k], sol.tau["right"][k]]
        pdd, palm, wrench_left, wrench_right = (
            np.array(v).ravel() for v in problem.system.parametric.motion(p, pd, tau, theta)
        )
        reference = pinocchio_motion(other, p, pd, tau)
        scale = 1 + np.abs(reference[0]).max()
        assert np.abs(pdd - reference[0]).max() < 1e-8 * scale
        assert np.allclose(wrench_left, reference[1], atol=1e-7)
        assert np.allclose(wrench_right, reference[2], atol=1e-7)
        weight = other.handle.mass * other.gravity
        assert palm[2] == pytest.approx(0.45 * weight) and palm[6] == pytest.approx(0.55 * weight)
    # and the optimum is the one of an NLP built for the other system from scratch
    problems.clear()
    fresh = solve(other, task(0.95), nodes=30, compile=False)
    assert not fresh.options["warm_build"]
    assert fresh.objective == pytest.approx(sol.objective, rel=1e-9)
    assert fresh.iterations == sol.iterations


def test_zeros_and_quarter_turns_are_structure_the_rest_symbols():
    table = ParameterTable("t")
    rotation = table.add("r", [[0.0, -1.0, 0.0], [1.0, 6e-17, 0.0], [0.0, 0.0, 1.0]], rotation=True)
    vector = table.add("v", [0.0, 0.3])
    assert len(table) == 2 and table.values.tolist() == [0.0, 0.3]
    assert ca.symvar(rotation) == [] and float(rotation[0, 1]) == -1.0
    assert float(rotation[1, 1]) == 0.0 and vector[0].is_symbolic()
