"""The full-coordinate (3-D) problem: the planar model is its special case, its checks are
Pinocchio's, and the rectangular palm's wrench cone is the corner-cone set."""

from __future__ import annotations

import numpy as np
import pytest

import bimanual as bm
from bimanual.spatial import SpatialSystem
from bimanual.spatial import solve as solve_spatial
from bimanual.spatial.contact import cone_certificate, corner_map


@pytest.fixture(scope="module")
def planar_pair():
    """The planar optimum (reduced model) and the 3-D formulation's, N = 30, task 1-3."""
    planar = bm.BimanualSystem.default()
    task = bm.Task.between_targets(1, 3)
    reduced = bm.solve(planar, task, nodes=30, compile=False)
    spatial = bm.solve(SpatialSystem.from_planar(planar), task, nodes=30)
    return reduced, spatial


def test_planar_model_is_the_special_case(planar_pair):
    """Given today's planar arms, the full-coordinate problem (joint coordinates as states,
    closure as constraints) reaches the reduced model's optimum: objective within 1e-6
    relative, path within 1e-6 m, same torques and palm forces."""
    reduced, spatial = planar_pair
    assert reduced.status == "solved", reduced.message
    assert spatial.status == "solved", spatial.message
    assert abs(spatial.objective - reduced.objective) <= 1e-6 * reduced.objective
    assert np.abs(spatial.p - reduced.p).max() < 1e-6
    tau = np.hstack([spatial.tau["left"], spatial.tau["right"]])
    assert np.abs(tau - reduced.tau).max() < 1e-4
    assert np.abs(spatial.fint - reduced.forces.fint).max() < 1e-4
    # the cost recomputed from the controls is the objective IPOPT reports
    assert spatial.torque_change_cost == pytest.approx(spatial.objective, rel=1e-12)


def test_checks_are_pinocchio_numerics(planar_pair):
    """Every check holds, and a corrupted solution fails the one it breaks."""
    _, spatial = planar_pair
    assert not spatial.failed_checks()
    names = {c.name for c in spatial.checks}
    assert {"closure_position", "equation_of_motion", "dynamics_residual", "wrench_cone"} <= names
    spatial.q["left"][5, 0] += 1e-3  # move one joint off the closure at node 5
    spatial.check()
    failed = {c.name for c in spatial.failed_checks()}
    spatial.q["left"][5, 0] -= 1e-3
    assert "closure_position" in failed and "equation_of_motion" in failed
    spatial.check()
    assert not spatial.failed_checks()


def test_corner_cones_give_the_rectangle_limits():
    """Closed forms of the rectangle's cone: a normal force fn admits |mz| = a fn, |my| = b fn
    (centre of pressure on an edge) and no more; shear up to mu fn; pure torsion up to
    mu fn sqrt(a^2 + b^2) (every corner's friction force at right angles to its lever)."""
    mu, a, b, fn = 0.8, 0.04, 0.03, 10.0
    edge = np.array([fn, 0, 0, 0, 0, a * fn])  # CoP on the palm's edge in y
    assert cone_certificate(edge, mu, a, b)[0] >= -1e-7
    beyond = np.array([fn, 0, 0, 0, 0, 1.05 * a * fn])
    assert cone_certificate(beyond, mu, a, b)[0] < 0
    tilt = np.array([fn, 0, 0, 0, 1.05 * b * fn, 0])
    assert cone_certificate(tilt, mu, a, b)[0] < 0
    shear = np.array([fn, 0.7 * mu * fn, 0.7 * mu * fn, 0, 0, 0])  # |(ft, fz)| = 0.99 mu fn
    assert cone_certificate(shear, mu, a, b)[0] >= -1e-7
    slip = np.array([fn, 0.72 * mu * fn, 0.72 * mu * fn, 0, 0, 0])
    assert cone_certificate(slip, mu, a, b)[0] < 0
    # pure torsion: the largest is mu fn times the corners' distance (all four at sqrt(a^2+b^2))
    limit = mu * fn * np.hypot(a, b)
    assert cone_certificate(np.array([fn, 0, 0, 0.99 * limit, 0, 0]), mu, a, b)[0] >= -1e-7
    assert cone_certificate(np.array([fn, 0, 0, 1.02 * limit, 0, 0]), mu, a, b)[0] < 0
    # the map: four equal normal forces give the total normal force and no moment
    g = corner_map(a, b)
    assert np.allclose(g @ np.tile([fn / 4, 0, 0], 4), [fn, 0, 0, 0, 0, 0])


def test_spatial_input_errors():
    system = SpatialSystem.from_planar(bm.BimanualSystem.default())
    with pytest.raises(bm.InputError, match="torque_change"):
        solve_spatial(system, bm.Task.between_targets(1, 3), cost="min_jerk")
    with pytest.raises(bm.InputError, match="given at both ends"):
        solve_spatial(system, bm.Task.between_targets(1, 3, fint=(10.0, None)))


def test_end_grip_outside_the_cone_is_refused_before_any_solve():
    """fn >= sqrt(2) fz / mu per palm for the inscribed pyramids: with the 0.85 kg handle and
    mu = 1, fint = 10 N (5 N a palm for 4.17 N of weight each) is refused, naming 11.79 N."""
    system = bm.BimanualSystem.from_robot("human")
    with pytest.raises(bm.InfeasibleProblemError, match=r"needs fint >= 11\.79 N"):
        solve_spatial(system, bm.Task.between_targets(1, 3))
