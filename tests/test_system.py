"""Reduced object dynamics and contact forces against a full-coordinate closed-chain solve."""

from __future__ import annotations

import json
import math

import numpy as np
import pinocchio as pin
import pytest
from gantry import write_gantry_system

from bimanual.errors import InputError, ModelError, UnreachablePoseError
from bimanual.system import SIDES, BimanualSystem

TOLERANCE = 1e-8


def random_states(count: int, seed: int = 1):
    """Reachable poses around the targets, with velocities and torques."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        p = np.array([rng.uniform(-0.1, 0.1), rng.uniform(0.38, 0.53), rng.uniform(-0.08, 0.08)])
        yield p, rng.normal(scale=[0.4, 0.4, 1.0]), rng.normal(scale=3.0, size=6)


def full_coordinate_solve(system: BimanualSystem, p, pd, tau):
    """Solve both arms plus the object with the palm closure as constraints (a KKT system).

    Unknowns: ``qdd_left, qdd_right`` (3 each), ``pdd`` (3), and the planar palm wrenches
    ``lambda_i = [f_x, f_y, m]`` exerted by each arm on the object at its palm (3 each):

    - ``M_i qdd_i + h_i = tau_i - J_i^T lambda_i``       (Pinocchio crba, nonLinearEffects, J)
    - ``M_obj pdd = sum_i X_i lambda_i``                   (wrench moved from the palm to P)
    - ``J_i qdd_i + Jdot_i qd_i = palm acceleration of the rigid object``
    """
    q = system.ik(p)
    phi, omega = p[2], pd[2]
    width = system.handle.width
    blocks = []
    rows = [0, 1, 5]
    unknowns = 15
    matrix, rhs = np.zeros((15, unknowns)), np.zeros(15)
    mass_object = np.diag([system.handle.mass, system.handle.mass, system.handle.inertia_zz])
    matrix[6:9, 6:9] = mass_object
    for k, side in enumerate(SIDES):
        arm = system.arms[side]
        model, data = arm.model, arm.model.createData()
        sign = -1.0 if side == "left" else 1.0
        r = sign * width / 2 * np.array([np.cos(phi), np.sin(phi)])  # palm relative to P
        pin.framesForwardKinematics(model, data, q[k])
        jac = pin.computeFrameJacobian(model, data, q[k], arm.palm_id, pin.LOCAL_WORLD_ALIGNED)[
            rows
        ]
        # palm velocity of the rigid object: c_dot = Pd + omega x r
        palm_velocity = np.array([pd[0] - omega * r[1], pd[1] + omega * r[0], omega])
        qd = np.linalg.solve(jac, palm_velocity)
        mass = pin.crba(model, data, q[k])
        mass = np.triu(mass) + np.triu(mass, 1).T
        bias = pin.nonLinearEffects(model, data, q[k], qd)
        pin.forwardKinematics(model, data, q[k], qd, np.zeros(3))
        drift = pin.getFrameClassicalAcceleration(
            model, data, arm.palm_id, pin.LOCAL_WORLD_ALIGNED
        ).vector[rows]
        i_q, i_l = 3 * k, 9 + 3 * k
        matrix[i_q : i_q + 3, i_q : i_q + 3] = mass
        matrix[i_q : i_q + 3, i_l : i_l + 3] = jac.T
        rhs[i_q : i_q + 3] = tau[3 * k : 3 * k + 3] - bias
        # object: force moves unchanged, moment about P adds r x f
        mover = np.array([[1, 0, 0], [0, 1, 0], [-r[1], r[0], 1]])
        matrix[6:9, i_l : i_l + 3] -= mover
        blocks.append((jac, drift, r, i_q))
    # acceleration closure, rows 9..14: cdd = Pdd + alpha x r - omega^2 r
    for k, (jac, drift, r, i_q) in enumerate(blocks):
        row = 9 + 3 * k
        matrix[row : row + 3, i_q : i_q + 3] = jac
        matrix[row : row + 3, 6:9] = -np.array([[1, 0, -r[1]], [0, 1, r[0]], [0, 0, 1]])
        rhs[row : row + 3] = -drift + np.array([-(omega**2) * r[0], -(omega**2) * r[1], 0.0])
    solution = np.linalg.solve(matrix, rhs)
    pdd = solution[6:9]
    palm_wrenches = [solution[9:12], solution[12:15]]
    # palm components straight from DESIGN.md, not through the package's palm_components: fn
    # along the palm frame's x axis as Pinocchio places it (the inward normal), ft along the
    # object's y axis, mz the moment about the contact centre (the palm frame's origin)
    e_y = np.array([-np.sin(phi), np.cos(phi)])
    columns = []
    for k, side in enumerate(SIDES):
        arm = system.arms[side]
        data = arm.model.createData()
        pin.framesForwardKinematics(arm.model, data, q[k])
        normal = data.oMf[arm.palm_id].rotation[:2, 0]
        f = palm_wrenches[k]
        columns += [f[:2] @ normal, f[:2] @ e_y, system.fz[k], f[2]]
    palm = np.array(columns + [columns[0] + columns[4]])
    return pdd, palm


def test_reduced_dynamics_match_full_coordinates(system):
    worst_pdd, worst_palm = 0.0, 0.0
    for p, pd, tau in random_states(100):
        pdd_full, palm_full = full_coordinate_solve(system, p, pd, tau)
        pdd = system.forward_dynamics(p, pd, tau)
        forces = system.contact_forces(p, pd, tau)
        palm = np.array([forces.columns()[name] for name in forces.columns()])
        worst_pdd = max(worst_pdd, np.abs(pdd - pdd_full).max())
        worst_palm = max(worst_palm, np.abs(palm - palm_full).max())
    assert worst_pdd <= TOLERANCE and worst_palm <= TOLERANCE, (worst_pdd, worst_palm)


def test_ik_places_both_palms(system):
    for p, _, _ in random_states(50, seed=3):
        for side, q in zip(SIDES, system.ik(p)):
            arm = system.arms[side]
            data = arm.model.createData()
            pin.framesForwardKinematics(arm.model, data, q)
            palm = data.oMf[arm.palm_id]
            expected = np.array(system.palm_pose(p, side)).ravel()
            assert np.allclose(palm.translation[:2], expected[:2], atol=1e-12)
            normal = palm.rotation[:2, 0]
            assert np.allclose(normal, [np.cos(expected[2]), np.sin(expected[2])], atol=1e-12)


def test_anatomical_elbow_branch(system):
    q_left, q_right = system.ik([0.0, 0.45, 0.0])
    assert q_left[1] < 0 < q_right[1]  # elbows flexed outwards
    assert np.allclose(q_left, -q_right, atol=1e-12)  # mirror symmetry


def test_static_grip_holds_still_with_requested_force(system):
    for p, _, _ in random_states(20, seed=5):
        for fint, shear, twist in [(10.0, 0.0, 0.0), (14.0, 1.5, -0.2)]:
            tau = system.static_grip(p, fint, shear, twist)
            assert np.abs(system.forward_dynamics(p, np.zeros(3), tau)).max() < 1e-10
            forces = system.contact_forces(p, np.zeros(3), tau)
            assert forces.fint == pytest.approx(fint, abs=1e-9)
            assert forces.shear == pytest.approx(shear, abs=1e-9)
            assert forces.twist == pytest.approx(twist, abs=1e-9)


def test_massless_gantries_have_identity_gamma(tmp_path):
    system = BimanualSystem.from_json(write_gantry_system(tmp_path))
    assert system.arms["left"].ik_method.startswith("Newton")
    p, pd = np.array([0.05, 0.4, 0.2]), np.array([0.3, -0.2, 0.5])
    _, gamma_t_left, gamma_t_right = system.functions.inverse_dynamics(p, pd, np.zeros(3))
    assert np.allclose(np.array(gamma_t_left), np.eye(3), atol=1e-12)
    assert np.allclose(np.array(gamma_t_right), np.eye(3), atol=1e-12)
    tau = np.array([1.0, 2.0, 0.1, 0.5, -1.0, 0.02])
    pdd = system.forward_dynamics(p, pd, tau)
    mass = np.array([0.85, 0.85, 0.0068])
    assert np.allclose(pdd, (tau[:3] + tau[3:]) / mass, atol=1e-12)


def test_system_json_round_trip(system, tmp_path):
    path = system.save(tmp_path / "run")
    again = BimanualSystem.from_json(path)
    assert again.describe({"left": "l", "right": "r"}) == system.describe(
        {"left": "l", "right": "r"}
    )
    p, pd, tau = next(random_states(1))
    assert np.allclose(again.forward_dynamics(p, pd, tau), system.forward_dynamics(p, pd, tau))
    description = json.loads(path.read_text())
    assert description["arms"]["left"]["urdf"] == "left_arm.urdf"


def test_unreachable_pose_names_arm_and_distance(system):
    with pytest.raises(
        UnreachablePoseError, match=r"out of reach of the (left|right) arm.*m beyond"
    ):
        system.ik([0.0, 0.9, 0.0])


def test_joint_limit_is_reported(system):
    with pytest.raises(UnreachablePoseError, match="joint 'wrist'"):
        system.ik([0.0, 0.45, 1.2])


def test_nan_pose_is_rejected(system):
    with pytest.raises(InputError, match="NaN"):
        system.ik([np.nan, 0.45, 0.0])


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda d: d["arms"]["left"].update(palm_frame="thumb"), "frame 'thumb' not found"),
        (lambda d: d["arms"]["left"].update(urdf="missing.urdf"), "not found"),
        (lambda d: d["object"].update(mass=-1.0), "object.mass must be a positive"),
        (lambda d: d["object"].update(width=0.0), "object.width must be a positive"),
        (lambda d: d.update(mu=-0.5), "mu must be"),
        (lambda d: d["arms"]["right"].pop("base"), "missing key 'base'"),
    ],
)
def test_bad_system_files(system, tmp_path, change, message):
    path = system.save(tmp_path)
    description = json.loads(path.read_text())
    change(description)
    path.write_text(json.dumps(description))
    with pytest.raises(InputError, match=message):
        BimanualSystem.from_json(path)


def test_malformed_urdf(system, tmp_path):
    path = system.save(tmp_path)
    (tmp_path / "left_arm.urdf").write_text("<robot name='x'><link name='a'>")
    with pytest.raises(ModelError, match="cannot read URDF"):
        BimanualSystem.from_json(path)


def test_non_planar_chain_is_rejected(system, tmp_path):
    path = system.save(tmp_path)
    urdf = tmp_path / "left_arm.urdf"
    urdf.write_text(
        urdf.read_text().replace('<axis xyz="0.0 0.0 1.0"/>', '<axis xyz="1.0 0.0 0.0"/>', 1)
    )
    with pytest.raises(ModelError, match="horizontal plane"):
        BimanualSystem.from_json(path)


def test_minimum_interaction_force_by_hand(system):
    """fz = m g / 2 = 4.169 N per palm, mu = 1: friction needs fint >= 2 sqrt(ft^2 + fz^2)."""
    fz = 0.85 * 9.81 / 2
    assert system.minimum_interaction_force() == pytest.approx(2 * fz)
    # shear 6 N: ft = 3 N per palm -> friction 2 sqrt(9 + fz^2) = 10.27 N; the pair of shear
    # forces w = 0.30 m apart needs mz = (w / 2) shear / 2 = 0.45 N m per palm -> 2 mz / a = 22.5 N
    assert 2 * math.hypot(3.0, fz) < 22.5
    assert system.minimum_interaction_force(6.0) == pytest.approx(22.5)
    # twist 0.5 N m: mz = +-0.25 N m per palm, a = 0.04 m -> the palm needs fint >= 12.5 N
    assert system.minimum_interaction_force(0.0, 0.5) == pytest.approx(2 * 0.25 / 0.04)


def test_from_subject_leaves_no_temporary_folder(tmp_path, monkeypatch):
    import tempfile

    from bimanual.anthropometry import Subject

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    system = BimanualSystem.from_subject(Subject(height_m=1.62, mass_kg=58.0))
    assert list(tmp_path.iterdir()) == []
    path = system.save(tmp_path / "saved")  # the URDF text was kept
    again = BimanualSystem.from_json(path)
    assert again.arms["left"].urdf_text == system.arms["left"].urdf_text


def test_importing_the_plots_keeps_the_users_backend():
    import subprocess
    import sys

    code = (
        "import matplotlib; matplotlib.use('svg'); import bimanual.plots, "
        "bimanual.experiment.figures; print(matplotlib.get_backend())"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.stdout.strip() == "svg", result.stderr


def test_handle_defaults_are_those_of_models_handles_toml():
    import tomllib

    from bimanual.handle import Handle
    from bimanual.resources import model_path

    light = tomllib.loads(model_path("handles.toml").read_text())["light"]
    handle = Handle()
    assert (handle.mass, handle.inertia_zz, handle.width, handle.palm_half_width) == (
        light["mass_kg"],
        light["inertia_zz_kgm2"],
        light["width_m"],
        light["palm_half_width_m"],
    )
    assert list(handle.sensor_left) == light["sensor_left_m"]


def test_ik_method_is_an_enum(system):
    from bimanual.choices import IkMethod

    assert system.arms["left"].ik_method is IkMethod.CLOSED_FORM_3R
    assert str(system.arms["left"].ik_method) == "closed-form planar 3R"


def test_newton_ik_of_an_rpr_chain_reaches_sampled_poses(tmp_path):
    """Unrolled Newton (code-generable) reaches the palm pose of random configurations over the
    whole joint range, checked by Pinocchio's forward kinematics."""
    from gantry import rpr_robot

    from bimanual.arm import Arm
    from bimanual.urdf_writer import write_urdf

    arm = Arm("left", write_urdf(rpr_robot(), tmp_path / "rpr.urdf"), (0.0, 0.0, 0.0))
    assert str(arm.ik_method).startswith("Newton") and 2 < arm.newton_steps <= 30
    rng = np.random.default_rng(7)
    data = arm.model.createData()
    for q in rng.uniform([-1.4, 0.0, -1.4], [1.4, 0.4, 1.4], (200, 3)):
        pin.framesForwardKinematics(arm.model, data, q)
        palm = data.oMf[arm.palm_id]
        pose = [*palm.translation[:2], math.atan2(palm.rotation[1, 0], palm.rotation[0, 0])]
        solved = arm.ik(pose, check_limits=False)  # a chain can have several solutions
        pin.framesForwardKinematics(arm.model, data, solved)
        reached = data.oMf[arm.palm_id]
        assert np.allclose(reached.translation[:2], pose[:2], atol=1e-9)
        assert abs(math.remainder(
            math.atan2(reached.rotation[1, 0], reached.rotation[0, 0]) - pose[2], 2 * math.pi
        )) < 1e-9  # fmt: skip


def test_palm_poses_at_many_instants_by_hand(system):
    """The contact centres ``P -+ (w/2) e_x(phi)`` of the palms at many poses at once, with
    the palms' normals along ``+-e_x(phi)`` (left inward along +e_x, DESIGN's convention)."""
    from bimanual.system_functions import palm_poses

    poses = np.array([p for p, _, _ in random_states(20, seed=4)])
    width = system.handle.width
    along = np.column_stack([np.cos(poses[:, 2]), np.sin(poses[:, 2])])
    for side, sign in (("left", 1.0), ("right", -1.0)):
        many = palm_poses(poses, side, width)
        assert many.shape == (20, 3)
        assert np.allclose(many[:, :2], poses[:, :2] - sign * width / 2 * along, atol=1e-14)
        normals = np.column_stack([np.cos(many[:, 2]), np.sin(many[:, 2])])
        assert np.allclose(normals, sign * along, atol=1e-12)
