"""The robot registry: every shipped robot loads, its symbolic dynamics matches Pinocchio's
numerics, its arms reach the targets, and bad input is a clear error."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from bimanual.errors import FrameNotFound, InputError, ModelError, UnreachablePoseError
from bimanual.robots import ROBOTS, load_arm, reduce_to_chain
from bimanual.spatial import SpatialSystem
from bimanual.task import target_pose

ARMS = [(name, side) for name in sorted(ROBOTS) for side in ("left", "right")]


@pytest.fixture(scope="module")
def systems():
    return {name: SpatialSystem.from_robot(name) for name in sorted(ROBOTS)}


@pytest.mark.parametrize("name,side", ARMS)
def test_symbolic_dynamics_matches_pinocchio(systems, name, side):
    """RNEA, frame placement, Jacobian and drift of the CasADi layer against Pinocchio."""
    arm = systems[name].arms[side]
    model, data = arm.model, arm.model.createData()
    rng = np.random.default_rng(3)
    q, qd, qdd = (rng.uniform(-1, 1, arm.nq) for _ in range(3))
    sym_q, sym_v, sym_a = (ca.SX.sym(k, arm.nq) for k in "qva")
    rnea = ca.Function("rnea", [sym_q, sym_v, sym_a], [arm.symbolic.rnea(sym_q, sym_v, sym_a)])
    assert np.allclose(
        np.array(rnea(q, qd, qdd)).ravel(), pin.rnea(model, data, q, qd, qdd), atol=1e-9
    )
    rotation, position, jacobian = (np.array(v) for v in arm.kinematics(q))
    pin.framesForwardKinematics(model, data, q)
    assert np.allclose(position.ravel(), data.oMf[arm.palm_id].translation, atol=1e-12)
    assert np.allclose(rotation, data.oMf[arm.palm_id].rotation, atol=1e-12)
    assert np.allclose(jacobian, arm.jacobian(q), atol=1e-12)
    mass_matrix, bias, drift = (np.array(v) for v in arm.dynamics_terms(q, qd))
    assert np.allclose(mass_matrix, pin.crba(model, data, q), atol=1e-9)
    assert np.allclose(bias.ravel(), pin.nle(model, data, q, qd), atol=1e-9)
    pin.forwardKinematics(model, data, q, qd, np.zeros(arm.nq))
    pin.updateFramePlacements(model, data)
    frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    reference = pin.getFrameClassicalAcceleration(model, data, arm.palm_id, frame).vector
    assert np.allclose(drift.ravel(), reference, atol=1e-9)


@pytest.mark.parametrize("name,side", ARMS)
def test_arms_reach_every_target(systems, name, side):
    """The IK puts the palm exactly on the handle's side plate at targets 1-4 (checked by
    Pinocchio's forward kinematics), inside the joint limits."""
    system = systems[name]
    arm = system.arms[side]
    assert arm.nq == 7 and arm.active_rows == [0, 1, 2, 3, 4, 5]
    for target in "1234":
        goal = system.palm_target_se3(target_pose(target), side)
        q = arm.ik(goal)
        reached = arm.palm_placement(q)
        assert np.abs(reached.translation - goal.translation).max() < 1e-7
        assert np.abs(reached.rotation - goal.rotation).max() < 1e-7
        assert np.all(q >= arm.lower - 1e-9) and np.all(q <= arm.upper + 1e-9)
        # contact frame: x the inward normal, z up
        normal = np.array([1.0, 0, 0]) if side == "left" else np.array([-1.0, 0, 0])
        assert np.allclose(reached.rotation[:, 0], normal, atol=1e-7)
        assert np.allclose(reached.rotation[:, 2], [0, 0, 1], atol=1e-7)


def test_locked_joints_keep_their_configuration():
    """Baxter's left arm keeps exactly the 7 arm joints; the fingers and head are locked, and
    the reduced model's palm is where the full model puts it."""
    arm = load_arm("baxter", "left")
    names = [arm.model.names[j] for j in range(1, arm.model.njoints)]
    assert names == ["left_s0", "left_s1", "left_e0", "left_e1", "left_w0", "left_w1", "left_w2"]
    import example_robot_data

    full = example_robot_data.load("baxter").model
    q_full = pin.neutral(full)
    q_arm = np.linspace(-0.3, 0.3, 7)
    for name, value in zip(names, q_arm):
        q_full[full.joints[full.getJointId(name)].idx_q] = value
    data_full = full.createData()
    pin.framesForwardKinematics(full, data_full, q_full)
    hand_full = data_full.oMf[full.getFrameId("left_hand_link")]
    reduced = reduce_to_chain(full, "left_s0", "left_hand_link", pin.neutral(full), "baxter")
    data = reduced.createData()
    pin.framesForwardKinematics(reduced, data, q_arm)
    assert np.allclose(
        data.oMf[reduced.getFrameId("left_hand_link")].homogeneous, hand_full.homogeneous
    )


def test_bad_input_is_a_clear_error():
    with pytest.raises(InputError, match="known robots: baxter, human, panda"):
        SpatialSystem.from_robot("r2d2")
    import example_robot_data

    full = example_robot_data.load("panda").model
    with pytest.raises(FrameNotFound, match="not found"):
        reduce_to_chain(full, "panda_joint1", "palm_of_no_one", pin.neutral(full), "panda")
    human = example_robot_data.load("human").model
    with pytest.raises(ModelError, match="JointModelFreeFlyer"):
        from bimanual.symbolic import joint_kinds

        joint_kinds(human)
    with pytest.raises(InputError, match="four finite numbers"):
        SpatialSystem.from_robots("panda", "panda", bases=[(0, 0, 0), (1, 0, 0, 0)])
    far = SpatialSystem.from_robots("panda", "panda", bases=[(-1.6, 0.3, -0.2, 0.0), None])
    with pytest.raises(UnreachablePoseError, match="left arm") as error:
        far.arms["left"].ik(far.palm_target_se3(target_pose(1), "left"))
    assert error.value.arm == "left" and error.value.distance_m > 0.05


def test_human_arms_move_the_handle_and_pass_every_check(tmp_path):
    """The human model's 7-joint arms, 1-3, N = 25: solved, and every Pinocchio check holds
    (closure, equations of motion, re-integration, exact wrench cone, hold, limits)."""
    import bimanual as bm

    system = bm.from_robot("human")
    task = bm.Task.between_targets(1, 3, fint=15.0)
    solution = bm.solve(system, task, nodes=25)
    assert solution.status == "solved", solution.message
    assert not solution.failed_checks()
    assert np.abs(solution.p[0] - task.start).max() < 1e-9
    assert np.abs(solution.p[-1] - task.goal).max() < 1e-9
    solution.save(tmp_path / "human")
    assert (tmp_path / "human" / "solution.csv").is_file()


def test_human_model_resized_to_a_subject():
    """``from_robot("human", subject=...)``: segment lengths, masses and centres of mass of de
    Leva's Table 4 (male, reference stature 1.741 m; values typed here from the paper) for a
    1.62 m, 58 kg subject, measured on the Pinocchio model; shoulders 0.2 of stature apart."""
    from bimanual.anthropometry import Subject

    subject = Subject(height_m=1.62, mass_kg=58.0, name="small")
    system = SpatialSystem.from_robot("human", subject=subject)
    scale = 1.62 / 1.741
    expected = {  # length [m], mass [kg], centre of mass from the proximal joint [m]
        "upper_arm": (0.2817 * scale, 0.0271 * 58, 0.5772 * 0.2817 * scale),
        "forearm": (0.2689 * scale, 0.0162 * 58, 0.4574 * 0.2689 * scale),
    }
    shoulders = []
    for side in ("left", "right"):
        model = system.arms[side].model
        data = model.createData()
        pin.forwardKinematics(model, data, np.zeros(model.nq))
        joint = {
            name: model.getJointId(f"{side}_{name}")
            for name in ("shoulder_Z", "shoulder_Y", "elbow_Z", "elbow_Y", "wrist_Z", "wrist_X")
        }
        origins = {name: data.oMi[j].translation for name, j in joint.items()}
        for segment, (proximal, body, distal) in {
            "upper_arm": ("shoulder_Z", "shoulder_Y", "elbow_Z"),
            "forearm": ("elbow_Z", "elbow_Y", "wrist_Z"),
        }.items():
            length, mass, com = expected[segment]
            assert np.linalg.norm(origins[distal] - origins[proximal]) == pytest.approx(length)
            inertia = model.inertias[joint[body]]
            assert inertia.mass == pytest.approx(mass)
            centre = data.oMi[joint[body]].act(inertia.lever)
            assert np.linalg.norm(centre - origins[proximal]) == pytest.approx(com)
        assert pin.computeTotalMass(model) == pytest.approx((0.0271 + 0.0162 + 0.0061) * 58)
        shoulders.append(origins["shoulder_Z"])
        for target in "1234":  # still reaches every target
            system.arms[side].ik(system.palm_target_se3(target_pose(target), side))
    assert np.linalg.norm(shoulders[1] - shoulders[0]) == pytest.approx(0.2 * 1.62)
    with pytest.raises(InputError, match="human model only"):
        SpatialSystem.from_robot("baxter", subject=subject)


@pytest.mark.parametrize("name,side", ARMS)
def test_the_projections_find_ipopt_s_nearest_closure(systems, name, side, monkeypatch):
    """Along the minimum-jerk path 1-3, each node from the previous node's joints: the nearest
    exact closure by projections (`SpatialArm._nearest_closure`) is what ``ik`` found before by
    IPOPT's two NLPs (``reach``, then ``close``; the projections switched off) to 1e-10 rad,
    Pinocchio's forward kinematics put the palm on the plate, and ``ik`` calls no IPOPT."""
    from bimanual.spatial import arm as arm_module
    from bimanual.task import Task

    system = systems[name]
    arm = system.arms[side]
    task = Task.between_targets(1, 3)
    path, _, _ = task.minimum_jerk(np.linspace(0.0, task.duration, 13))
    goals = [system.palm_target_se3(system.motion.embed(pose), side) for pose in path]
    first = arm.ik(goals[0])
    calls = []
    real = arm_module.locked_call
    monkeypatch.setattr(arm_module, "locked_call", lambda *a, **k: calls.append(1) or real(*a, **k))
    fast, previous = [], first
    for goal in goals[1:]:
        previous = arm.ik(goal, previous)
        fast.append(previous)
        reached = arm.palm_placement(previous)
        assert np.abs(reached.translation - goal.translation).max() < 1e-12
        assert np.abs(reached.rotation - goal.rotation).max() < 1e-12
    assert calls == []
    monkeypatch.setattr(arm, "_nearest_closure", lambda *a: None)  # IPOPT's way, as before
    previous = first
    for goal, q in zip(goals[1:], fast):
        previous = arm.ik(goal, previous)
        assert np.abs(q - previous).max() < 1e-10
    assert len(calls) >= 2 * len(fast)


def test_a_farther_closure_of_the_projections_is_left_to_ipopt(systems, monkeypatch):
    """A start 0.6 rad from the target's joints, where the projections converge to another of
    the Panda arm's closures, 1.01 rad away (found by review): it is not local, so ``ik``
    returns IPOPT's, 0.715 rad away, the one it found before."""
    arm = systems["panda"].arms["left"]
    start = np.array([-1.47, 1.476, 0.805, -1.194, 0.763, 0.805, 1.733])
    goal = arm.palm_placement(np.array([-1.378, 1.231, 0.612, -0.652, 0.755, 1.128, 1.511]))
    target = np.r_[goal.rotation.ravel(order="F"), goal.translation, start]
    assert arm._nearest_closure(target, start, arm.lower, arm.upper) is None
    q = arm.ik(goal, start)
    monkeypatch.setattr(arm, "_nearest_closure", lambda *a: None)
    assert np.abs(q - arm.ik(goal, start)).max() < 1e-9
    assert np.linalg.norm(q - start) == pytest.approx(0.7151, abs=1e-4)


def test_projections_that_cannot_close_leave_it_to_ipopt(systems):
    """A target beyond reach: the projections give up (``None``) and ``ik`` with a start still
    raises `UnreachablePoseError` naming the arm, as IPOPT's way finds."""
    system = systems["panda"]
    arm = system.arms["left"]
    goal = system.palm_target_se3(target_pose(1), "left")
    start = arm.ik(goal)
    far = pin.SE3(goal.rotation, goal.translation + np.array([0.0, 2.0, 0.0]))
    target = np.r_[far.rotation.ravel(order="F"), far.translation, start]
    assert arm._nearest_closure(target, start, arm.lower, arm.upper) is None
    with pytest.raises(UnreachablePoseError, match="left arm"):
        arm.ik(far, start)
