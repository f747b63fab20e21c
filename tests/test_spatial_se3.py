"""The handle free in SE(3): its kinematics against finite differences of its rotation, its
Newton-Euler equation against Pinocchio's RNEA of a free flyer, and a solve of the human arms
that lifts and tilts it, passes every check and does at least as well as the level handle."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import bimanual as bm
from bimanual.handle import Handle
from bimanual.spatial import SpatialSystem
from bimanual.spatial.motion import handle_model


@pytest.fixture(scope="module")
def human_se3():
    return SpatialSystem.from_robot("human", object_motion="se3")


def _random_motion(seed: int):
    rng = np.random.default_rng(seed)
    p = np.r_[rng.normal(size=3) * [0.1, 0.1, 0.5], rng.normal(size=3) * [0.05, 0.3, 0.3]]
    return p, rng.normal(size=6), rng.normal(size=6)


def test_free_handle_kinematics_by_finite_differences(human_se3):
    """``omega`` from the rate of ``R(p(t))`` (``log3(R(t + e) R(t - e)^T) / 2e``) and the
    centre's acceleration ``[a_P; alpha]`` from central differences of the twist along
    ``p(t) = p + t pd + t^2/2 pdd``."""
    motion = human_se3.function("handle_motion")
    for seed in range(3):
        p, pd, pdd = _random_motion(seed)
        twist, acceleration, *_ = (np.array(v) for v in motion(p, pd, pdd))
        e = 1e-6

        def at(t, p=p, pd=pd, pdd=pdd):
            return p + t * pd + t**2 / 2 * pdd, pd + t * pdd

        rotation = {s: np.array(motion(*at(s * e), pdd)[2]) for s in (-1, 1)}
        omega = pin.log3(rotation[1] @ rotation[-1].T) / (2 * e)
        centre = {s: np.array(motion(*at(s * e), pdd)[3]).ravel() for s in (-1, 1)}
        assert np.allclose(twist[3:].ravel(), omega, atol=1e-7)
        assert np.allclose(twist[:3].ravel(), (centre[1] - centre[-1]) / (2 * e), atol=1e-7)
        twists = {s: np.array(motion(*at(s * e), pdd)[0]).ravel() for s in (-1, 1)}
        assert np.allclose(acceleration.ravel(), (twists[1] - twists[-1]) / (2 * e), atol=1e-6)


def test_free_handle_dynamics_is_pinocchio_rnea(human_se3):
    """``M(p) pdd + bias(p, pd)`` equals ``A_P^T`` times the wrench about ``P`` (world axes) that
    Pinocchio's RNEA of the handle as a free flyer needs, gravity included."""
    model = handle_model(human_se3.handle, human_se3.gravity)
    data = model.createData()
    kinematics = human_se3.function("handle_kinematics")
    motion = human_se3.function("handle_motion")
    for seed in range(3):
        p, pd, pdd = _random_motion(seed)
        *_, mass, bias = (np.array(v) for v in kinematics(p, pd))
        twist, acceleration, rotation, centre = (np.array(v) for v in motion(p, pd, pdd))
        twist, acceleration, centre = twist.ravel(), acceleration.ravel(), centre.ravel()
        v = np.r_[rotation.T @ twist[:3], rotation.T @ twist[3:]]
        a = np.r_[
            rotation.T @ acceleration[:3] - np.cross(v[3:], v[:3]), rotation.T @ acceleration[3:]
        ]
        q = np.r_[centre, pin.Quaternion(rotation).coeffs()]
        local = pin.rnea(model, data, q, v, a)
        world = np.r_[rotation @ local[:3], rotation @ local[3:]]
        a_p = np.zeros((6, 6))  # A_P: the twist of P from pd, by columns
        for j in range(6):
            a_p[:, j] = np.array(motion(p, np.eye(6)[j], np.zeros(6))[0]).ravel()
        assert np.allclose(mass @ pdd + bias.ravel(), a_p.T @ world, atol=1e-10)
    # at rest the generalized force is the weight on the lift coordinate only
    *_, mass, bias = (np.array(v) for v in kinematics(np.zeros(6), np.zeros(6)))
    weight = human_se3.handle.mass * human_se3.gravity
    assert np.allclose(bias.ravel(), [0, 0, 0, weight, 0, 0])


def test_free_handle_needs_spatial_arms_and_its_inertias():
    planar = SpatialSystem.from_planar(bm.BimanualSystem.default())
    with pytest.raises(bm.InputError, match="needs spatial arms"):
        SpatialSystem(planar.arms["left"], planar.arms["right"], object_motion="se3")
    flat = Handle(inertia_xx=None, inertia_yy=None, name="flat")
    with pytest.raises(bm.InputError, match="inertia_xx and inertia_yy"):
        SpatialSystem.from_robot("human", handle=flat, object_motion="se3")
    with pytest.raises(bm.InputError, match="object_motion must be one of"):
        SpatialSystem.from_robot("human", object_motion="free")
    free = SpatialSystem.from_robot("human", object_motion="se3")
    with pytest.raises(bm.InputError, match="got 3 numbers"):
        free.palm_target([0.0, 0.35, 0.0], "left")


@pytest.fixture(scope="module")
def free_solution(human_se3):
    return bm.solve(human_se3, bm.Task.between_targets(1, 3), nodes=12)


def test_free_handle_solve_lifts_tilts_and_does_no_worse_than_the_level_one(
    human_se3, free_solution
):
    """Every level movement held by the palms is a movement of the free handle, so the free
    optimum costs no more (both from the same initial guess). The solution passes every
    check, the handle's dynamics by Pinocchio's free flyer; the per-instant QPs on it find
    torques no larger than the movement's own (its wrenches are feasible for each QP)."""
    level = bm.solve(SpatialSystem.from_robot("human"), bm.Task.between_targets(1, 3), nodes=12)
    free = free_solution
    assert level.status == "solved" and free.status == "solved", free.message
    assert {c.name for c in free.checks.values()} >= {"handle_dynamics", "closure_position"}
    assert "hold_level" not in {c.name for c in free.checks.values()}
    assert free.objective <= level.objective * (1 + 1e-6)
    assert free.p.shape[1] == 6
    assert np.abs(free.p[[0, -1], 3:]).max() < 1e-6  # level and at z = 0 at both ends
    assert np.abs(free.p[:, 3:]).max() > 1e-4  # and not in between
    local = bm.distribute(human_se3, free)
    assert local.solved
    assert np.all(local.torque_squared() <= _torque_squared(free) * (1 + 1e-6) + 1e-9)


def _torque_squared(solution) -> np.ndarray:
    return np.sum(solution.tau["left"] ** 2, axis=1) + np.sum(solution.tau["right"] ** 2, axis=1)


def test_a_saved_3d_solution_reloads_exactly(free_solution, tmp_path):
    """``SpatialSolution.load`` rebuilds the system from ``system.json`` and the nodes from
    ``nodes.npz``: the same arrays and the same per-instant distribution as in memory."""
    from bimanual.spatial.solution import SpatialSolution

    free_solution.save(tmp_path / "result")
    loaded = SpatialSolution.load(tmp_path / "result")
    assert loaded.system.describe() == free_solution.system.describe()
    assert loaded.status == free_solution.status == "solved"
    for name in ("p", "pd", "pdd"):
        assert np.array_equal(getattr(loaded, name), getattr(free_solution, name))
    for side in ("left", "right"):
        assert np.array_equal(loaded.q[side], free_solution.q[side])
        assert np.array_equal(loaded.wrench[side], free_solution.wrench[side])
    assert loaded.objective == free_solution.objective
    assert list(loaded.checks) == list(free_solution.checks)
    again = bm.distribute(loaded.system, loaded)
    first = bm.distribute(free_solution.system, free_solution)
    assert np.allclose(again.fint, first.fint, atol=1e-9)


def test_a_resized_system_is_rebuilt_from_its_description():
    """The subject, friction and motion of ``system.json`` rebuild the same arms: every joint
    placement and body inertia of the rebuilt Pinocchio models equals the original's."""
    subject = bm.Subject(height_m=1.62, mass_kg=58.0, sex="female", name="small")
    system = SpatialSystem.from_robot("human", subject=subject, object_motion="se3", mu=0.9)
    rebuilt = SpatialSystem.from_description(system.describe())
    assert rebuilt.describe() == system.describe()
    for side in ("left", "right"):
        model, other = system.arms[side].model, rebuilt.arms[side].model
        for j in range(1, model.njoints):
            assert np.allclose(
                model.jointPlacements[j].homogeneous, other.jointPlacements[j].homogeneous
            )
            assert np.allclose(
                model.inertias[j].toDynamicParameters(), other.inertias[j].toDynamicParameters()
            )


def test_a_planar_system_from_a_relative_path_is_rebuilt_from_any_folder(tmp_path, monkeypatch):
    """``from_planar`` records absolute URDF paths: a system read as
    ``models/default_system.json`` (relative to the working folder) is rebuilt from its
    description in another folder, with the same arms."""
    from pathlib import Path

    root = Path(bm.__file__).resolve().parents[1]
    monkeypatch.chdir(root)
    planar = bm.BimanualSystem.from_json("models/default_system.json")
    system = SpatialSystem.from_planar(planar)
    monkeypatch.chdir(tmp_path)
    rebuilt = SpatialSystem.from_description(system.describe(), tmp_path)
    for side in ("left", "right"):
        model, other = system.arms[side].model, rebuilt.arms[side].model
        for j in range(1, model.njoints):
            assert np.allclose(
                model.jointPlacements[j].homogeneous, other.jointPlacements[j].homogeneous
            )
