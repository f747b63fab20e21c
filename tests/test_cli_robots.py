"""``--robot`` on the command line: exit status, messages, files.

The 3-D solve, distribute and compare run as a user runs them (``run``, a subprocess); the other
cases call `bimanual.cli.main` in the test's process (the ``cli`` fixture, `cli_helpers`).
"""

from __future__ import annotations

from pathlib import Path

import pytest
from cli_helpers import run_subprocess


def run(*args):
    return run_subprocess(*args, timeout=900)


def test_inspect_robot_lists_joints_and_reach(cli):
    result = cli("inspect", "--robot", "baxter")
    assert result.returncode == 0, result.stderr
    assert "left arm: baxter" in result.stdout and "right_w2" in result.stdout
    for target in "1234":
        line = next(s for s in result.stdout.splitlines() if s.startswith(f"  {target} ("))
        assert line.count("reaches it") == 2


@pytest.mark.parametrize(
    "args,message",
    [
        (("--robot", "r2d2"), "unknown robot 'r2d2'; known robots: baxter, human, panda"),
        (("--robot", "panda", "--bases", "1,2,3"), "--bases must be"),
        (("--robot", "panda,panda", "--bases=1,2,3,4;1,2,3"), "--bases needs 4"),
        (("--robot", "baxter", "--bases=0,0,0,0;1,0,0,0"), "bases cannot be given"),
        (("--bases=0,0,0,0;1,0,0,0",), "--bases needs --robot"),
        (("--object-motion", "se3"), "--object-motion needs --robot"),
        (("--robot", "panda,panda", "--bases=-3,0.3,-0.2,0;0.55,0.25,-0.2,3.1416"), "left arm"),
        (("--robot", "baxter", "--subject", "models/subjects/default.toml"), "human model only"),
    ],
)
def test_bad_robot_input_is_exit_2_without_traceback(args, message, cli):
    result = cli("solve", "1-3", *args)
    assert result.returncode == 2, result.stderr
    assert message in result.stderr and "Traceback" not in result.stderr


def test_inspect_human_resized_to_a_subject(tmp_path, cli):
    """``--robot human --subject FILE``: the shoulders are the subject's shoulder distance apart
    (0.2 of 1.62 m) and the arms still reach every target."""
    subject = tmp_path / "small.toml"
    subject.write_text('name = "small"\nheight_m = 1.62\nmass_kg = 58.0\n')
    out = tmp_path / "inspected"
    result = cli("inspect", "--robot", "human", "--subject", str(subject), "--out", str(out))
    assert result.returncode == 0, result.stderr
    for target in "1234":
        line = next(s for s in result.stdout.splitlines() if s.startswith(f"  {target} ("))
        assert line.count("reaches it") == 2
    import json

    described = json.loads((out / "system.json").read_text())
    assert described["source"]["robots"]["left"]["subject"]["height_m"] == 1.62


def test_distribute_and_compare_a_3d_result(tmp_path, cli):
    """``solve --robot --object-motion se3`` writes the lift and tilt coordinates (level at
    z = 0 at both ends), figures and a reloadable result; ``distribute RESULT_DIR`` on it finds,
    at every node, torques no larger than the movement's own (its wrenches are feasible for
    each per-instant QP); ``compare --robot`` writes both sides and the comparison."""
    import json

    import numpy as np

    result = tmp_path / "human"
    args = ("solve", "1-3", "--robot", "human", "--object-motion", "se3", "--nodes", "12")
    solved = run(*args, "--out", str(result))
    assert solved.returncode == 0, solved.stderr
    for name in ("path.png", "joints.png", "wrenches.png", "handle_pose.png", "nodes.npz"):
        assert (result / name).is_file()
    table = np.genfromtxt(result / "solution.csv", delimiter=",", names=True)
    for name in ("x", "y", "phi", "z", "pitch", "roll"):
        assert name in table.dtype.names
    assert max(abs(table[name][[0, -1]]).max() for name in ("z", "pitch", "roll")) < 1e-6
    assert json.loads((result / "system.json").read_text())["object_motion"] == "se3"
    distributed = run("distribute", str(result))
    assert distributed.returncode == 0, distributed.stderr
    assert "13 QPs (min_torque, 3-D), 0 infeasible" in distributed.stdout
    table = np.genfromtxt(result / "distribution.csv", delimiter=",", names=True, dtype=None)
    solution = np.genfromtxt(result / "solution.csv", delimiter=",", names=True)
    torque = lambda t: sum(t[n] ** 2 for n in t.dtype.names if n.startswith("tau_"))  # noqa: E731
    assert np.all(torque(table) <= torque(solution) * (1 + 1e-6) + 1e-9)
    assert json.loads((result / "dist_summary.json").read_text())["kind"] == "spatial"
    compared = tmp_path / "compare"
    shifted = Path(__file__).parent / "data" / "targets-shifted.toml"  # target 3: x = 0.12 m
    args = ("compare", "1-3", "--robot", "human", "--nodes", "12", "--targets", shifted)
    args = (*args, "--out", str(compared))
    result = run(*args)
    assert result.returncode == 0, result.stderr
    summary = json.loads((compared / "compare.json").read_text())
    assert summary["global_status"] == "solved" and summary["local_infeasible"] == 0
    for name in ("compare.png", "global/nodes.npz", "local/distribution.csv"):
        assert (compared / name).is_file()
    assert json.loads((compared / "targets.json").read_text())["targets"]["3"] == [0.12, 0.45, 0.0]
    assert json.loads((compared / "global" / "summary.json").read_text())["task"]["goal"][0] == 0.12
    bad = cli("distribute", str(tmp_path / "human"), "--objective", "min_fint")
    assert bad.returncode == 2 and "min_torque only" in bad.stderr
