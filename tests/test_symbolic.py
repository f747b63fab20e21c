"""The symbolic layer against Pinocchio's numeric algorithms, at 100 random states per model."""

from __future__ import annotations

import casadi as ca
import example_robot_data
import numpy as np
import pinocchio as pin
import pytest

from bimanual.arm import load_urdf_model
from bimanual.errors import FrameNotFound, ModelError
from bimanual.resources import urdf_path
from bimanual.symbolic import SymbolicModel

TOLERANCE = 1e-9


def _models():
    yield "left_arm", load_urdf_model(urdf_path("left_arm.urdf"), "left")
    yield "right_arm", load_urdf_model(urdf_path("right_arm.urdf"), "right")
    yield "manipulandum", load_urdf_model(urdf_path("manipulandum.urdf"), "manipulandum")
    for name in ("ur5", "panda"):
        yield name, example_robot_data.load(name).model


def max_errors(model: pin.Model, frame: str, states: int = 100, seed: int = 0) -> dict[str, float]:
    """Largest absolute difference of each algorithm over random states."""
    symbolic = SymbolicModel(model)
    frame_id = symbolic.frame_id(frame)
    q, v, a = (ca.SX.sym(n, model.nv) for n in "qva")
    rotation, translation = symbolic.frame_placement(q, frame_id)
    evaluate = ca.Function(
        "all",
        [q, v, a],
        [
            symbolic.rnea(q, v, a),
            symbolic.mass_matrix(q),
            symbolic.nonlinear_effects(q, v),
            symbolic.frame_jacobian(q, frame_id),
            symbolic.frame_classical_acceleration(q, v, a, frame_id),
            rotation,
            translation,
        ],
    )
    data = model.createData()
    rng = np.random.default_rng(seed)
    errors = dict.fromkeys(("rnea", "crba", "nle", "jacobian", "acceleration", "placement"), 0.0)
    lower = np.maximum(model.lowerPositionLimit, -np.pi)
    upper = np.minimum(model.upperPositionLimit, np.pi)
    for _ in range(states):
        qn = rng.uniform(lower, upper)
        vn, an = rng.normal(size=model.nv), rng.normal(size=model.nv)
        tau, mass, nle, jac, acc, rot, trans = (np.array(x) for x in evaluate(qn, vn, an))
        crba = pin.crba(model, data, qn)
        crba = np.triu(crba) + np.triu(crba, 1).T  # pin.crba fills the upper triangle only
        pin.forwardKinematics(model, data, qn, vn, an)
        pin.updateFramePlacements(model, data)
        reference_acc = pin.getFrameClassicalAcceleration(
            model, data, frame_id, pin.LOCAL_WORLD_ALIGNED
        ).vector
        reference_jac = pin.computeFrameJacobian(model, data, qn, frame_id, pin.LOCAL_WORLD_ALIGNED)
        placement = data.oMf[frame_id]
        pairs = {
            "rnea": (tau.ravel(), pin.rnea(model, data, qn, vn, an)),
            "crba": (mass, crba),
            "nle": (nle.ravel(), pin.nonLinearEffects(model, data, qn, vn)),
            "jacobian": (jac, reference_jac),
            "acceleration": (acc.ravel(), reference_acc),
            "placement": (
                np.hstack([rot, trans]),
                np.hstack([placement.rotation, placement.translation[:, None]]),
            ),
        }
        for key, (mine, reference) in pairs.items():
            errors[key] = max(errors[key], float(np.abs(mine - reference).max()))
    return errors


@pytest.mark.parametrize(
    "name, model", list(_models()), ids=lambda x: x if isinstance(x, str) else ""
)
def test_symbolic_matches_pinocchio(name, model):
    frame = {"left_arm": "palm", "right_arm": "palm", "manipulandum": "handle"}.get(
        name, model.frames[model.nframes - 1].name
    )
    errors = max_errors(model, frame)
    assert max(errors.values()) <= TOLERANCE, errors


def test_unsupported_joint_is_named():
    model = pin.buildSampleModelHumanoidRandom()  # free-flyer root joint
    with pytest.raises(ModelError, match="root_joint|JointModelFreeFlyer"):
        SymbolicModel(model)


def test_missing_frame_lists_existing_frames():
    symbolic = SymbolicModel(load_urdf_model(urdf_path("left_arm.urdf"), "left"))
    with pytest.raises(FrameNotFound, match="frames that exist: .*palm"):
        symbolic.frame_id("thumb")
