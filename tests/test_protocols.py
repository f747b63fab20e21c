"""Both models offer one interface: systems, results, files and the entry points that take either.

The oracle of each check is the other model: the same member, the same shape, the same file
format, the same dispatch, whatever the model.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import bimanual as bm
from bimanual.checks import Check
from bimanual.protocols import Result, System, stacked


@pytest.fixture(scope="module")
def planar_solution(system):
    return bm.solve(system, bm.Task.between_targets(1, 3), nodes=20, compile=False)


def test_both_systems_implement_the_system_protocol(system, human):
    for each in (system, human):
        assert isinstance(each, System)
        assert each.describe()["kind"] == each.model
        assert each.weight == pytest.approx(each.handle.mass * each.gravity)


def test_both_solutions_have_the_same_shapes(planar_solution, human_solution):
    for solution, joints in ((planar_solution, 3), (human_solution, 7)):
        assert isinstance(solution, Result) and solution.status == "solved"
        assert isinstance(solution.checks, dict) and solution.checks
        assert all(isinstance(c, Check) and c.name == name for name, c in solution.checks.items())
        assert solution.failed_checks() == []
        for per_arm in (solution.joint_positions, solution.joint_torques, solution.tau, solution.q):
            assert set(per_arm) == {"left", "right"}
            assert all(v.shape == (solution.nodes + 1, joints) for v in per_arm.values())
        assert stacked(solution.tau).shape == (solution.nodes + 1, 2 * joints)
        summary = solution.summary()
        assert summary["status"] == "solved" and isinstance(summary["checks"], dict)
        assert set(summary["checks"]) == set(solution.checks)


def test_planar_torques_by_arm_are_the_state_columns(planar_solution):
    """The mapping is the same numbers as the state's six torque columns (left 1-3, right 1-3),
    whose forward dynamics give the solution's accelerations."""
    system, k = planar_solution.system, 7
    tau = np.r_[planar_solution.tau["left"][k], planar_solution.tau["right"][k]]
    pdd = system.forward_dynamics(planar_solution.p[k], planar_solution.pd[k], tau)
    assert np.allclose(pdd, planar_solution.pdd[k], atol=1e-9)


def test_results_reload_by_their_kind_and_write_valid_json(
    tmp_path, planar_solution, human_solution
):
    """bm.load_solution reads either model's folder; NaN is written as null, never as NaN."""
    human_solution.checks["dynamics_residual"].value = math.nan  # as a diverged iterate gives
    try:
        for name, solution in (("planar", planar_solution), ("human", human_solution)):
            folder = solution.save(tmp_path / name)
            text = (folder / "summary.json").read_text()
            assert "NaN" not in text and "Infinity" not in text, name
            json.loads(text)
            loaded = bm.load_solution(folder)
            assert type(loaded) is type(solution) and loaded.status == solution.status
            assert list(loaded.checks) == list(solution.checks)
            assert np.allclose(stacked(loaded.tau), stacked(solution.tau), atol=1e-9)
    finally:
        human_solution.check()
    assert math.isnan(bm.load_solution(tmp_path / "human").checks["dynamics_residual"].value)


def test_load_solution_names_a_folder_that_is_not_a_result(tmp_path):
    with pytest.raises(bm.InputError, match="system.json not found"):
        bm.load_solution(tmp_path)
    (tmp_path / "system.json").write_text('{"kind": "tensegrity"}')
    with pytest.raises(bm.InputError, match="unknown system kind 'tensegrity'"):
        bm.load_solution(tmp_path)


def test_the_3d_model_keeps_the_options_the_planar_one_does(human):
    """fn_min and torque_limit bound the 3-D solve as they do the planar one; its summary records
    them and its checks hold them (normal force, torque limit margin)."""
    task = bm.Task.between_targets(1, 3)
    solution = bm.solve(human, task, nodes=12, fn_min=4.0, torque_limit=30.0)
    assert solution.status == "solved", solution.message
    assert solution.options["fn_min"] == 4.0 and solution.options["torque_limit"] == 30.0
    fn = np.minimum(solution.wrench["left"][:, 0], solution.wrench["right"][:, 0])
    assert fn.min() >= 4.0 - 1e-6
    assert np.abs(stacked(solution.tau)).max() <= 30.0 + 1e-6
    assert solution.checks["normal_force"].passed and solution.checks["torque_limit_margin"].passed


def test_a_3d_warm_start_resolves_from_the_previous_movement(human, human_solution):
    """A warm start of the same task at another N converges to the same optimum as a cold
    start, in fewer iterations."""
    task = bm.Task.between_targets(1, 3)
    cold = bm.solve(human, task, nodes=16)
    warm = bm.solve(human, task, nodes=16, warm_start=human_solution)
    assert warm.status == cold.status == "solved"
    assert warm.objective == pytest.approx(cold.objective, rel=1e-6)
    assert warm.iterations < cold.iterations
    assert warm.options["warm_start"] == "primal" and cold.options["warm_start"] == "cold"


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda h: bm.solve(h, bm.Task.between_targets(1, 3), solver="fatrop"), "solver='fatrop'"),
        (lambda h: bm.solve(h, bm.Task.between_targets(1, 3), cop_limit=False), "cop_limit=False"),
        (lambda h: bm.solve(h, bm.Task.between_targets(1, 3), warm_start=3), "warm_start must be"),
        (
            lambda h: bm.compare(h, bm.Task.between_targets(1, 3), objective="min_fint"),
            "min_torque",
        ),
        (
            lambda h: bm.compare(
                h, bm.Task.between_targets(1, 3), distribution_options={"facets": 8}
            ),
            "option facets=8 is not supported by the 3-D model's distribute",
        ),
    ],
)
def test_what_the_3d_model_does_not_support_is_refused_by_name(human, call, message):
    with pytest.raises(bm.InputError) as error:
        call(human)
    assert message in str(error.value) and "3-D" in str(error.value) or message in str(error.value)


def test_planar_modules_do_not_know_the_3d_package():
    """No planar module imports bimanual.spatial: the dispatch is bimanual.models' table."""
    from pathlib import Path

    package = Path(bm.__file__).parent
    offenders = []
    for path in package.glob("*.py"):
        if path.name in ("api.py", "models.py", "__init__.py"):  # the top layers
            continue
        text = path.read_text()
        if "from .spatial" in text or "import bimanual.spatial" in text:
            offenders.append(path.name)
    assert offenders == []
