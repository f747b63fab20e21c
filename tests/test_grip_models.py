"""The grip models (`bimanual.grip_models`) against values derived by hand, a Monte Carlo
estimate of the slip probability, and solves of both models checked independently."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

import bimanual as bm
from bimanual import grip_models
from bimanual.errors import InfeasibleProblemError, InputError
from bimanual.grip_models import grip_rows, parameter_vector, rest_interaction_force

MU, MASS, G = 1.0, 0.85, 9.81
FZ = (MASS * G / 2, MASS * G / 2)


def test_least_squeeze_at_rest_by_hand():
    # margin: 2 (1 + SM) fz / mu = 2 * 1.3 * 4.16925 N
    assert rest_interaction_force("margin", {"safety_margin": 0.3}, MU, FZ) == pytest.approx(
        10.84005, abs=1e-12
    )
    # stop at rest is the cone: 2 fz / mu
    assert rest_interaction_force("stop", {"reaction_time": 0.12}, MU, FZ) == pytest.approx(
        8.3385, abs=1e-12
    )
    # coupled: G0 + k m g = 2 + 1.2 * 8.3385 N
    coupled = {"grip_offset": 2.0, "grip_gain": 1.2}
    assert rest_interaction_force("coupled", coupled, MU, FZ) == pytest.approx(12.0062, abs=1e-12)
    # a small gain leaves the cone binding
    weak = {"grip_offset": 0.0, "grip_gain": 0.5}
    assert rest_interaction_force("coupled", weak, MU, FZ) == pytest.approx(8.3385, abs=1e-12)
    # fn_min binds when it asks more
    assert rest_interaction_force("stop", {"reaction_time": 0.1}, MU, FZ, fn_min=6.0) == 12.0


def test_chance_least_squeeze_is_the_root_of_its_row():
    values = {"slip_probability": 0.02, "noise_cv": 0.15, "timing_error": 0.0}
    numbers = parameter_vector("chance", values)

    def row(fint):  # left palm at rest: fn = fint / 2, ft = 0
        rows, _ = grip_rows("chance", {"left": (fint / 2, 0.0, FZ[0])}, MU, MASS, numbers)
        return rows[0]

    root = brentq(row, 8.0, 30.0, xtol=1e-13)
    assert rest_interaction_force("chance", values, MU, FZ) == pytest.approx(root, abs=1e-6)


def test_chance_row_zero_means_the_slip_probability_by_monte_carlo():
    p, k, tau = 0.05, 0.1, 0.03
    numbers = parameter_vector(
        "chance", {"slip_probability": p, "noise_cv": k, "timing_error": tau}
    )
    ft, fz, rate = 1.0, 4.0, 20.0  # N, N, N/s
    load = math.hypot(ft, fz)

    def row(fn):
        rows, _ = grip_rows(
            "chance", {"left": (fn, ft, fz)}, MU, MASS, numbers, load_rates={"left": rate}
        )
        return rows[0]

    fn = brentq(row, load, 10 * load, xtol=1e-12)
    rng = np.random.default_rng(1)
    e = rng.standard_normal((3, 400_000))
    grip = fn * (1 + k * e[0])
    carried = load * (1 + k * e[1]) + tau * rate * e[2]
    slip = np.mean(MU * grip - carried < 0)
    assert slip == pytest.approx(p, abs=0.002)  # 4 SD of the estimate


def test_stop_row_on_a_constant_velocity_segment_by_hand():
    delta, v = 0.12, 0.5  # s, m/s along the object's x axis (towards the right palm)
    fn, fz = 6.0, FZ[0]
    rows, names = grip_rows(
        "stop",
        {"left": (fn, 0.0, fz), "right": (fn, 0.0, fz)},
        MU,
        MASS,
        [delta],
        velocity=(v, 0.0, 0.0),
    )
    extra = MASS * v / delta / 2  # each palm's half of the stopping force m v / Delta
    # the stopping force points to -x: the left palm (normal +x) loses it, the right gains it
    assert names == ["grip_stop_left", "grip_stop_right"]
    assert rows[0] == pytest.approx(MU * (fn - extra) - fz, abs=1e-9)
    assert rows[1] == pytest.approx(MU * (fn + extra) - fz, abs=1e-9)
    # along y the stopping force is shear on both palms
    rows, _ = grip_rows("stop", {"left": (fn, 0.0, fz)}, MU, MASS, [delta], velocity=(0, v, 0))
    assert rows[0] == pytest.approx(MU * fn - math.hypot(extra, fz), abs=1e-9)


def test_margin_and_coupled_rows_by_hand():
    palms = {"left": (6.0, 1.0, 4.0), "right": (5.0, -1.0, 4.0)}
    rows, _ = grip_rows("margin", palms, 0.9, MASS, [0.25])
    assert rows == pytest.approx(
        [0.9 * 6 - 1.25 * math.hypot(1, 4), 0.9 * 5 - 1.25 * math.hypot(1, 4)]
    )
    rows, names = grip_rows("coupled", palms, 0.9, MASS, [2.0, 0.5])
    assert names == ["grip_coupling"]
    assert rows[0] == pytest.approx(11.0 - 2.0 - 0.5 * 2 * math.hypot(1, 4))
    assert grip_rows("coulomb", palms, 0.9, MASS, []) == ([], [])


def test_parameters_are_refused_by_name():
    system, task = bm.BimanualSystem.default(), bm.Task.parse_motion("1-3")
    with pytest.raises(InputError, match="safety_margin=0.2 is not supported .* grip='coulomb'"):
        bm.solve(system, task, safety_margin=0.2, nodes=20)
    with pytest.raises(InputError, match=r"reaction_time must be a number in \(0, 2\] s"):
        bm.OcpOptions(grip="stop", reaction_time=0.0)
    with pytest.raises(InputError, match="z k = .* >= 1"):
        bm.solve(system, task, grip="chance", noise_cv=0.6, nodes=20)
    with pytest.raises(InputError, match="grip must be one of"):
        bm.OcpOptions(grip="velcro")


def test_a_given_end_squeeze_below_the_model_is_infeasible_with_the_least():
    system = bm.BimanualSystem.default()
    with pytest.raises(InfeasibleProblemError, match=r"needs fint >= 10.84 N"):
        bm.solve(system, bm.Task.parse_motion("1-3", fint=10.0), grip="margin", nodes=20)


@pytest.mark.parametrize("grip", ["margin", "stop", "chance", "coupled"])
def test_each_grip_model_solves_the_planar_default_and_keeps_its_rows(grip):
    system, task = bm.BimanualSystem.default(), bm.Task.parse_motion("1-3")
    solution = bm.solve(system, task, grip=grip, nodes=20, compile=False)
    assert solution.status == "solved", solution.message
    assert "grip_margin" in solution.checks
    least = rest_interaction_force(
        grip, {p.name: p.default for p in grip_models.PARAMETERS[grip]}, system.mu, system.fz
    )
    # the ends held as lightly as the model allows at rest
    assert solution.forces.fint[0] == pytest.approx(least, abs=1e-6)
    assert solution.forces.fint[-1] == pytest.approx(least, abs=1e-6)
    # the cone is still kept, and the model's rows hold at the nodes (checked independently)
    assert solution.forces.min_friction_margin > -1e-6


def test_the_stop_model_raises_the_squeeze_with_speed():
    """With v = 0 at the ends the stop model holds at the cone; mid-motion it must carry
    m |v| / Delta more: fint rises with speed (the paper's finding the cones cannot give)."""
    system, task = bm.BimanualSystem.default(), bm.Task.parse_motion("1-3")
    solution = bm.solve(system, task, grip="stop", nodes=20, compile=False)
    speed = np.hypot(solution.pd[:, 0], solution.pd[:, 1])
    assert np.corrcoef(speed, solution.forces.fint)[0, 1] > 0.5


def test_the_3d_model_refuses_the_timing_error_and_solves_a_grip_model():
    system = bm.from_robot("human")
    task = bm.Task.parse_motion("1-3")
    with pytest.raises(InputError, match="timing_error=0.02 is not supported by the 3-D model"):
        bm.solve(system, task, grip="chance", timing_error=0.02, nodes=20)
    solution = bm.solve(system, task, grip="margin", nodes=20)
    assert solution.status == "solved", solution.message
    # checked by Pinocchio (closure, equations of motion) and against the rows
    assert solution.checks["equation_of_motion"].passed
    assert solution.checks["grip_margin"].value > -1e-6
    assert solution.fint[0] == pytest.approx(10.84005, abs=1e-6)


def test_a_sweep_spec_takes_a_grip_model_and_refuses_a_stray_parameter(tmp_path):
    from bimanual.sweeps.spec import SweepSpec
    from bimanual.sweeps.worker import solve_case

    path = tmp_path / "spec.toml"
    path.write_text('nodes = 20\ngrip = "stop"\nreaction_time = 0.2\n[grid]\nmotion = ["1-3"]\n')
    spec = SweepSpec.from_toml(path)
    settings = {**spec.settings(), "compile": False}
    assert settings["grip"] == "stop" and settings["reaction_time"] == 0.2
    assert settings["fint"] is None  # no fint: the ends at the model's least at rest
    case = spec.cases(["-"], 0.85, 1.0)[0]
    solution = solve_case(bm.BimanualSystem.default(), case, settings)
    assert solution.status == "solved" and solution.forces.fint[0] == pytest.approx(8.3385)
    path.write_text('grip = "margin"\nreaction_time = 0.2\n')
    with pytest.raises(InputError, match="sweep spec: option reaction_time=0.2"):
        SweepSpec.from_toml(path)


@pytest.mark.parametrize("grip", ["stop", "chance", "coupled"])
def test_the_other_grip_models_solve_a_3d_pair_checked_by_pinocchio(grip):
    system = bm.from_robot("human")
    solution = bm.solve(system, bm.Task.parse_motion("1-3"), grip=grip, nodes=20)
    assert solution.status == "solved", solution.message
    assert solution.checks["equation_of_motion"].passed  # pin.rnea + J^T w = tau
    assert solution.checks["grip_margin"].value > -1e-6
    values = {p.name: p.default for p in grip_models.PARAMETERS[grip]}
    values["timing_error"] = 0.0  # the 3-D model's (no load rate in its path constraints)
    least = rest_interaction_force(grip, values, system.mu, (system.weight / 2,) * 2)
    assert solution.fint[0] == pytest.approx(least, abs=1e-6)


def test_the_assembled_jacobian_with_control_in_the_path_equals_ad_of_the_nlp():
    """chance's rows read the node's control (``path(x, u, theta)``): the constraint Jacobian
    the transcription assembles from the kernels equals CasADi's AD of the NLP's own g, the
    control columns of the rows included (N = 12, 2 substeps, off the initial guess)."""
    import casadi as ca

    from bimanual.costs import parse_cost, with_regularization
    from bimanual.ocp import ShootingProblem, initial_guess
    from bimanual.options import PLANAR, OcpOptions

    system, task = bm.BimanualSystem.default(), bm.Task.between_targets(1, 3)
    weights = with_regularization(parse_cost("torque_change"))
    options = PLANAR.resolve(
        OcpOptions(nodes=12, substeps=2, compile=False, grip="chance", timing_error=0.5)
    )
    problem = ShootingProblem(system, weights, options)
    assert problem.kernels.path_control
    guess = problem._flatten(initial_guess(system, task, options.nodes))
    w = guess + 1e-3 * np.random.default_rng(1).standard_normal(guess.size)
    params = problem.parameters(task.duration, weights, system)
    constraints = problem.solver.get_function("nlp_g")
    x, p = ca.MX.sym("x", guess.size), ca.MX.sym("p", params.size)
    reference = ca.Function("reference", [x, p], [ca.jacobian(constraints(x, p), x)])
    g, jacobian = problem.constraint_jacobian(w, params)
    expected = reference(w, params).full()
    assert np.abs(g.full() - constraints(w, params).full()).max() < 1e-12
    assert np.abs(jacobian.full() - expected).max() < 1e-10 * np.abs(expected).max()
    # the rows of node 3 depend on its control u_3 (the timing term)
    layout, names = problem.stage_layout, problem.path_constraint_names()
    rows = [layout.stage_row(3) + problem.nx + i for i, n in enumerate(names) if "chance" in n]
    column = layout.state_offset(3) + problem.nx
    assert np.abs(expected[rows, column : column + problem.nu]).max() > 1e-9


def test_chance_check_agrees_with_the_nlp_at_a_long_timing_error():
    """The check's load rates (a central difference along the dynamics under each node's
    control) are the NLP's: a solve at the largest timing error passes its grip check."""
    system, task = bm.BimanualSystem.default(), bm.Task.parse_motion("1-3")
    solution = bm.solve(system, task, grip="chance", timing_error=0.5, nodes=20, compile=False)
    assert solution.status == "solved", solution.message
    assert abs(solution.checks["grip_margin"].value) < 1e-6  # active: the rows bind


def test_default_ends_away_from_rest_take_the_model_least_there():
    """With a shear or a start velocity the least squeeze is the root of the end's own rows,
    not the rest closed form (which those ends would violate)."""
    system = bm.BimanualSystem.default()
    sheared = bm.solve(
        system, bm.Task.parse_motion("1-3", shear=2.0), grip="margin", nodes=20, compile=False
    )
    assert sheared.status == "solved", sheared.message
    # margin with shear s: each palm carries ft = s / 2, so fn = (1 + SM) hypot(s / 2, fz) / mu
    expected = 2 * 1.3 * math.hypot(1.0, system.fz[0]) / system.mu
    assert sheared.forces.fint[0] == pytest.approx(expected, abs=1e-6)
    moving = bm.solve(
        system,
        bm.Task.parse_motion("1-3", start_velocity=(0.2, 0, 0)),
        grip="stop",
        nodes=20,
        compile=False,
    )
    assert moving.status == "solved", moving.message
    assert moving.forces.fint[0] > moving.forces.fint[-1] == pytest.approx(8.3385, abs=1e-6)


def test_the_identification_term_values_take_a_grip_model():
    """The identification integrates each cost term with the NLP's own quadrature; with a grip
    model its interval functions take the grip's numbers too, and the torque-change integral of
    a solution is its objective."""
    from bimanual.identification_grid import TermValues
    from bimanual.options import PLANAR, OcpOptions

    system, task = bm.BimanualSystem.default(), bm.Task.parse_motion("1-3")
    solution = bm.solve(system, task, grip="margin", nodes=20, compile=False)
    options = PLANAR.resolve(OcpOptions(nodes=20, substeps=1, compile=False, grip="margin"))
    values = TermValues(system, ["torque_change"], options)(solution)
    assert values["torque_change"] == pytest.approx(solution.objective, rel=1e-9)


PAPER_DEFAULT_OBJECTIVE = 3.439030341665918
"""The default 1-3 solve (N = 100) before the grip models existed (main at 7002b77)."""


def test_the_planar_default_is_unchanged_and_coulomb_given_is_the_default():
    system, task = bm.BimanualSystem.default(), bm.Task.parse_motion("1-3")
    default = bm.solve(system, task, compile=False)
    assert default.objective == pytest.approx(PAPER_DEFAULT_OBJECTIVE, rel=1e-12)
    assert default.iterations == 18
    given = bm.solve(system, task, compile=False, grip="coulomb")
    assert given.objective == default.objective and given.iterations == default.iterations


@pytest.mark.parametrize(
    "grip, limit",
    [
        ("margin", {"safety_margin": 0.0}),  # the cone itself
        ("chance", {"noise_cv": 0.0, "timing_error": 0.0}),  # no noise: the cone
        ("coupled", {"grip_offset": 0.0, "grip_gain": 0.0}),  # fint >= 0: always true
        ("stop", {"reaction_time": 2.0}),  # m |v| / (2 Delta) ~ 0.1 N: inside the slack
    ],
)
def test_each_grip_model_reduces_to_the_paper_in_its_limit(grip, limit):
    """With the same 10 N ends, each model's limit is the paper's problem (its rows are the
    cone or inactive): the same optimum, to the solver's tolerance."""
    system, task = bm.BimanualSystem.default(), bm.Task.parse_motion("1-3", fint=10.0)
    paper = bm.solve(system, task, nodes=30, compile=False)
    model = bm.solve(system, task, nodes=30, compile=False, grip=grip, **limit)
    assert model.status == "solved", model.message
    assert model.objective == pytest.approx(paper.objective, rel=1e-6)
    assert np.abs(model.p - paper.p).max() < 1e-6
