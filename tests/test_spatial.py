"""The full-coordinate (3-D) problem: the planar model is its special case, its checks are
Pinocchio's, and the rectangular palm's wrench cone is the corner-cone set."""

from __future__ import annotations

import math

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
    assert np.abs(tau - np.hstack([reduced.tau["left"], reduced.tau["right"]])).max() < 1e-4
    assert np.abs(spatial.fint - reduced.forces.fint).max() < 1e-4
    # the cost recomputed from the controls is the objective IPOPT reports
    assert spatial.torque_change_cost == pytest.approx(spatial.objective, rel=1e-12)


def test_checks_are_pinocchio_numerics(planar_pair):
    """Every check holds, and a corrupted solution fails the one it breaks."""
    _, spatial = planar_pair
    assert not spatial.failed_checks()
    names = {c.name for c in spatial.checks.values()}
    assert {"closure_position", "equation_of_motion", "dynamics_residual", "wrench_cone"} <= names
    spatial.q["left"][5, 0] += 1e-3  # move one joint off the closure at node 5
    spatial.check()
    failed = {c.name for c in spatial.failed_checks()}
    spatial.q["left"][5, 0] -= 1e-3
    assert "closure_position" in failed and "equation_of_motion" in failed
    spatial.check()
    assert not spatial.failed_checks()


def test_certificates_of_many_wrenches_are_each_wrench_s_own():
    """`cone_certificates` solves its wrenches' programs as one block-diagonal LP: each margin
    is the one the wrench's own program gives (`cone_certificate`, one LP), to 1e-9 N, and a
    wrench no corner forces within the bounds can make (a torsion of 1e6 N m) is ``-inf``
    alone, leaving the others'."""
    from bimanual.spatial.contact import cone_certificates

    mu, a, b, fn = 0.8, 0.04, 0.03, 10.0
    rng = np.random.default_rng(3)
    wrenches = np.c_[
        rng.uniform(5, 15, 12), rng.uniform(-6, 6, (12, 2)), rng.uniform(-0.3, 0.3, (12, 3))
    ]
    alone = np.array([cone_certificate(w, mu, a, b)[0] for w in wrenches])
    margins, forces = cone_certificates(wrenches, mu, a, b)
    assert np.abs(margins - alone).max() < 1e-9 and (alone < 0).any() and (alone > 0).any()
    assert np.allclose(forces @ corner_map(a, b).T, wrenches, atol=1e-9)  # G f = w
    impossible = np.array([fn, 0, 0, 1e6, 0, 0])
    mixed, _ = cone_certificates(np.vstack([wrenches[:2], impossible, wrenches[2:4]]), mu, a, b)
    assert mixed[2] == -np.inf and cone_certificate(impossible, mu, a, b)[0] == -np.inf
    assert np.abs(np.delete(mixed, 2) - alone[:4]).max() < 1e-9


def test_the_re_integration_is_within_1e_12_of_a_tighter_one(human_solution):
    """The check's DOP853 at `REINTEGRATION_TOLERANCE` (1e-10) against DOP853 at 1e-13 on the
    same Pinocchio dynamics, N = 12: the residuals agree to 1e-10, a ten-thousandth of the
    check's bound 1e-6 (measured 7e-12 of a residual of 2.5e-7)."""
    from scipy.integrate import solve_ivp

    from bimanual.spatial import checks

    solution = human_solution
    states = solution.state_matrix()
    controls = np.hstack([solution.taudot["left"], solution.taudot["right"]])
    tight = 0.0
    for k in range(solution.nodes):
        end = solve_ivp(
            lambda _t, x, u=controls[k]: checks.closed_chain_rhs(solution.system, x, u),
            (solution.t[k], solution.t[k + 1]),
            states[k],
            method="DOP853",
            rtol=1e-13,
            atol=1e-13,
        ).y[:, -1]
        tight = max(tight, float(np.abs(end - states[k + 1]).max()))
    assert checks.REINTEGRATION_TOLERANCE == 1e-10
    assert abs(checks.dynamics_residual(solution) - tight) < 1e-10 and tight > 0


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
    """A level static grip loads each palm's corners with ``fn / 4`` and ``fz / 4`` (vertical).
    The default 8-gon pyramids have a vertex on the vertical, so they hold it iff
    ``fz <= mu fn``: with the 0.85 kg handle, mu = 1 and the weight shared, ``fint >= m g`` =
    8.34 N. Caron's pyramids of ``mu / sqrt(2)`` need ``fn >= sqrt(2) fz``: 11.79 N."""
    system = bm.from_robot("human")
    needed = 0.85 * 9.81
    with pytest.raises(bm.InfeasibleProblemError, match=rf"needs fint >= {needed:.2f} N"):
        solve_spatial(system, bm.Task.between_targets(1, 3, fint=8.0))
    with pytest.raises(
        bm.InfeasibleProblemError, match=rf"needs fint >= {math.sqrt(2) * needed:.2f} N"
    ):
        solve_spatial(system, bm.Task.between_targets(1, 3), contact="closed-form")


@pytest.mark.parametrize("facets", [4, 8])
def test_polyhedral_cone_face_form_is_its_span_form(facets):
    """The face form by Qhull against membership in the span form ``{V l : l >= 0}`` by
    non-negative least squares (SciPy's NNLS, independent of Qhull), on random wrenches; and
    every pyramid edge lies on the cone's boundary."""
    from scipy.optimize import nnls

    from bimanual.spatial.contact import (
        polyhedral_wrench_cone,
        pyramid_rays,
    )

    mu, a, b = 0.8, 0.04, 0.03
    faces, rays = polyhedral_wrench_cone(mu, a, b, facets), pyramid_rays(mu, a, b, facets)
    rng = np.random.default_rng(facets)
    wrenches = rng.normal(size=(3000, 6)) * [1, 0.6, 0.6, 0.03, 0.03, 0.03]
    wrenches[:, 0] = np.abs(wrenches[:, 0]) + 0.5
    inside_faces = (wrenches @ faces.T).min(axis=1) >= -1e-10
    inside_span = np.array([nnls(rays, w)[1] < 1e-9 for w in wrenches])
    assert 0.1 < inside_faces.mean() < 0.9  # the sample straddles the boundary
    assert np.array_equal(inside_faces, inside_span)
    # every edge of the pyramids lies on the cone: some face is tight on each
    assert np.allclose((faces @ rays).min(axis=0), 0.0, atol=1e-12)


def test_caron_closed_form_is_the_span_of_the_square_pyramids():
    """Caron et al.'s 16 rows against the cone spanned by the edges of the square pyramids of
    ``mu / sqrt(2)`` at the four corners (NNLS membership, random wrenches)."""
    from scipy.optimize import nnls

    from bimanual.spatial.contact import closed_form_cone_matrix

    mu, a, b = 0.8, 0.04, 0.03
    caron = closed_form_cone_matrix(mu / math.sqrt(2), a, b)
    square = np.c_[np.ones(4), np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]]) * mu / math.sqrt(2)]
    rays = corner_map(a, b) @ np.kron(np.eye(4), square.T)  # 6 x 16 edges
    assert caron.shape == (16, 6) and (caron @ rays).min() >= -1e-12
    rng = np.random.default_rng(4)
    wrenches = rng.normal(size=(3000, 6)) * [1, 0.5, 0.5, 0.03, 0.03, 0.03]
    wrenches[:, 0] = np.abs(wrenches[:, 0]) + 0.5
    inside_faces = (wrenches @ caron.T).min(axis=1) >= -1e-10
    inside_span = np.array([nnls(rays, w)[1] < 1e-9 for w in wrenches])
    assert 0.1 < inside_faces.mean() < 0.9
    assert np.array_equal(inside_faces, inside_span)
