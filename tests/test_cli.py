"""The command line as a user runs it: a subprocess, its exit status and its files."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest


def run(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "bimanual.cli", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=600,
    )


def test_help_and_version():
    assert run("--help").returncode == 0
    result = run("--version")
    assert result.returncode == 0 and result.stdout.startswith("bimanual ")
    for command in ("inspect", "urdf", "solve"):
        assert run(command, "--help").returncode == 0


def test_inspect_prints_and_writes_the_system(tmp_path):
    result = run("inspect", "--out", str(tmp_path / "sys"))
    assert result.returncode == 0, result.stderr
    assert "shoulder at (-0.175" in result.stdout and "target 4" in result.stdout
    description = json.loads((tmp_path / "sys" / "system.json").read_text())
    assert description["object"]["mass"] == 0.85
    assert (tmp_path / "sys" / "left_arm.urdf").is_file()


def test_urdf_command_writes_both_arms(tmp_path):
    result = run(
        "urdf", "--height", "1.62", "--mass", "58", "--sex", "female", "--out", str(tmp_path)
    )
    assert result.returncode == 0, result.stderr
    assert "de Leva" in (tmp_path / "left_arm.urdf").read_text()
    assert (tmp_path / "right_arm.urdf").is_file()


def test_solve_writes_the_contract_files(tmp_path):
    out = tmp_path / "run"
    result = run(
        "solve",
        "1-3",
        "--nodes",
        "30",
        "--no-compile",
        "--out",
        str(out),
        "--json",
        str(tmp_path / "s.json"),
    )
    assert result.returncode == 0, result.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "solved" and summary["nodes"] == 30
    for key in (
        "max_dynamics_residual",
        "min_friction_margin_N",
        "radius_of_curvature_m",
        "fint_N",
    ):
        assert key in summary
    header = (out / "solution.csv").read_text().splitlines()[0].split(",")
    assert header[:4] == ["t", "x", "y", "phi"] and header[-1] == "fint"
    assert len((out / "solution.csv").read_text().splitlines()) == 32
    for figure in (
        "path.png",
        "velocity.png",
        "interaction_force.png",
        "palm_forces.png",
        "torques.png",
    ):
        assert (out / figure).stat().st_size > 1000
    assert json.loads((tmp_path / "s.json").read_text())["status"] == "solved"
    # the saved system reproduces the run
    again = run(
        "solve",
        "1-3",
        "--nodes",
        "30",
        "--no-compile",
        "--system",
        str(out / "system.json"),
        "--out",
        str(tmp_path / "again"),
    )
    assert again.returncode == 0, again.stderr
    assert json.loads((tmp_path / "again" / "summary.json").read_text())[
        "objective"
    ] == pytest.approx(summary["objective"])


@pytest.mark.parametrize(
    "args, message",
    [
        (["solve", "1-7"], "unknown target '7'"),
        (["solve", "--start", "0,0.45,0", "--goal", "0,0.9,0"], "out of reach of the"),
        (["solve", "1-3", "--duration", "-1"], "duration must be a positive"),
        (["solve", "1-3", "--nodes", "3"], "nodes must be an integer >= 10"),
        (["solve", "1-3", "--start", "0,0.4,0"], "not both"),
        (["solve", "1-3", "--mass", "nan"], "--mass must be a positive"),
        (["solve", "1-3", "--system", "missing.json"], "not found"),
        (["solve"], "is required"),
        (["solve", "1-3", "--fint", "a,b"], "--fint must be comma-separated numbers"),
        (["urdf", "--height", "1.7", "--out", "x"], "--height and --mass"),
    ],
)
def test_bad_input_exits_2_with_one_line(args, message, tmp_path):
    result = run(*args, cwd=tmp_path)
    assert result.returncode == 2, (result.stdout, result.stderr)
    assert message in result.stderr
    assert "Traceback" not in result.stderr


def test_friction_too_low_exits_3_naming_friction(tmp_path):
    result = run("solve", "1-3", "--mu", "0.3", "--no-compile", "--out", str(tmp_path / "r"))
    assert result.returncode == 3
    assert "friction constraint" in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / "r").exists()
