"""The command line: its exit status, its messages and its files.

``run`` is the command as a user runs it (a subprocess): ``--help``/``--version``, Ctrl-C,
``--json -`` and one real run per command. The other cases, above all the input errors, call
`bimanual.cli.main` in the test's process (the ``cli`` fixture, `cli_helpers`).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from cli_helpers import run_subprocess as run


def test_help_and_version():
    assert run("--help").returncode == 0
    result = run("--version")
    assert result.returncode == 0 and result.stdout.startswith("bimanual ")
    for command in ("inspect", "urdf", "solve"):
        assert run(command, "--help").returncode == 0


def test_the_installed_executable_exits_with_the_commands_status(tmp_path):
    """``bimanual`` as pip installs it (``bimanual.cli:entry_point``), not only ``python -m``:
    0 with the version, 2 with the one-line message of a bad input, 0 for a real solve whose
    files are all there (the figure process ends as soon as it has answered)."""
    from importlib.metadata import entry_points

    (script,) = [e for e in entry_points(group="console_scripts") if e.name == "bimanual"]
    assert script.value == "bimanual.cli:entry_point"
    executable = [str(Path(sys.executable).with_name("bimanual"))]  # what pip installed
    assert Path(executable[0]).is_file(), f"no bimanual script beside {sys.executable}"
    version = subprocess.run([*executable, "--version"], capture_output=True, text=True)
    assert version.returncode == 0 and version.stdout.startswith("bimanual ")
    bad = subprocess.run([*executable, "solve", "1-9"], capture_output=True, text=True)
    assert bad.returncode == 2 and bad.stderr.startswith("bimanual: error:"), bad.stderr
    out = tmp_path / "run"
    args = ["solve", "1-3", "--nodes", "20", "--no-compile", "--out", str(out)]
    solved = subprocess.run([*executable, *args], capture_output=True, text=True, timeout=600)
    assert solved.returncode == 0, solved.stderr
    figures = ("path", "velocity", "interaction_force", "palm_forces", "torques")
    for name in [f"{figure}.png" for figure in figures] + ["motion.html", "summary.json"]:
        assert (out / name).stat().st_size > 0, name


def test_solve_hands_its_targets_to_the_figures(tmp_path, cli, monkeypatch):
    """``--targets FILE``: the figure data sent to the figure process carry that file's
    targets (the path figure draws them: ``tests/test_plots.py``)."""
    import bimanual.cli.solve as solve_command

    sent = []
    real = solve_command.figure_data
    monkeypatch.setattr(solve_command, "figure_data", lambda *a: sent.append(real(*a)) or sent[-1])
    out = tmp_path / "run"
    shifted = "tests/data/targets-shifted.toml"
    result = cli(
        "solve", "1-3", "--targets", shifted, "--nodes", "20", "--no-compile", "--out", str(out)
    )
    assert result.returncode == 0, result.stderr
    (data,) = sent
    assert data.targets["3"] == (0.12, 0.45, 0.0) and data.goal[0] == 0.12
    assert (out / "path.png").stat().st_size > 0
    # the folder records the set: its figures drawn again from it name the file's targets
    import bimanual as bm

    record = json.loads((out / "targets.json").read_text())
    assert record == {
        "targets": {"1": [0.0, 0.35, 0.0], "2": [-0.1, 0.45, 0.0], "3": [0.12, 0.45, 0.0],
                    "4": [0.0, 0.55, 0.0]},
        "duration_s": 1.0,
        "interaction_force_N": 10.0,
    }  # fmt: skip
    again = bm.plot(bm.load_solution(out), tmp_path / "again", targets=out / "targets.json")
    assert {t.get_text(): tuple(t.xy) for t in again["path.png"].axes[0].texts}["3"] == (0.12, 0.45)
    args = ["solve", "1-3", "--nodes", "20", "--no-compile", "--no-figures"]  # and --targets
    back = cli(*args, "--targets", out / "targets.json", "--out", tmp_path / "back")
    assert back.returncode == 0, back.stderr
    assert json.loads((tmp_path / "back" / "summary.json").read_text())["task"]["goal"][0] == 0.12
    plain = tmp_path / "plain"
    args = ["solve", "1-3", "--nodes", "20", "--no-compile", "--no-figures", "--out", plain]
    assert cli(*args).returncode == 0
    assert json.loads((plain / "targets.json").read_text())["targets"]["3"] == [0.1, 0.45, 0.0]


def test_compare_records_its_targets_and_draws_them(tmp_path, cli, monkeypatch):
    """``compare 1-3 --targets FILE``: the global solution's path figure draws that file's
    target 3 (at x = 0.12 m, the shipped one is at 0.10 m), and ``targets.json`` records the
    set, as ``solve`` does."""
    import bimanual.plots as plots

    labels = []
    real = plots.plot_solution

    def spy(*args, **kwargs):
        figures = real(*args, **kwargs)
        labels.append({t.get_text(): tuple(t.xy) for t in figures["path.png"].axes[0].texts})
        return figures

    monkeypatch.setattr(plots, "plot_solution", spy)
    out = tmp_path / "cmp"
    shifted = "tests/data/targets-shifted.toml"
    args = ["compare", "1-3", "--targets", shifted, "--nodes", "20", "--no-compile", "--out", out]
    result = cli(*args)
    assert result.returncode == 0, result.stderr
    assert labels[0]["3"] == (0.12, 0.45)
    assert json.loads((out / "targets.json").read_text())["targets"]["3"] == [0.12, 0.45, 0.0]
    assert json.loads((out / "global" / "summary.json").read_text())["task"]["goal"][0] == 0.12


def test_inspect_prints_and_writes_the_system(tmp_path, cli):
    result = cli("inspect", "--out", str(tmp_path / "sys"))
    assert result.returncode == 0, result.stderr
    assert "shoulder at (-0.175" in result.stdout and "target 4" in result.stdout
    description = json.loads((tmp_path / "sys" / "system.json").read_text())
    assert description["object"]["mass"] == 0.85
    assert (tmp_path / "sys" / "left_arm.urdf").is_file()


def test_urdf_command_writes_both_arms(tmp_path, cli):
    result = cli(
        "urdf", "--height", "1.62", "--mass", "58", "--sex", "female", "--out", str(tmp_path)
    )
    assert result.returncode == 0, result.stderr
    assert "de Leva" in (tmp_path / "left_arm.urdf").read_text()
    assert (tmp_path / "right_arm.urdf").is_file()


def test_solve_writes_the_contract_files(tmp_path, cli):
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
    again = cli(
        "solve",
        "1-3",
        "--nodes",
        "30",
        "--no-compile",
        "--system",
        str(out / "system.json"),
        "--no-figures",
        "--out",
        str(tmp_path / "again"),
    )
    assert again.returncode == 0, again.stderr
    assert json.loads((tmp_path / "again" / "summary.json").read_text())[
        "objective"
    ] == pytest.approx(summary["objective"])
    assert not list((tmp_path / "again").glob("*.png"))  # --no-figures: the data files only
    assert (tmp_path / "again" / "solution.csv").is_file()


@pytest.mark.parametrize(
    "args, message",
    [
        (["solve", "1-7"], "unknown target '7'"),
        (["solve", "--start", "0,0.45,0", "--goal", "0,0.9,0"], "out of reach of the"),
        (
            ["solve", "1-3", "--duration", "-1"],
            "argument --duration: must be a number in (0, 60] s",
        ),
        (["solve", "1-3", "--nodes", "3"], "argument --nodes: must be an integer in [10, 2000]"),
        (["solve", "1-3", "--start", "0,0.4,0"], "not both"),
        (["solve", "1-3", "--mass", "nan"], "argument --mass: must be a number in (0, 100] kg"),
        (["solve", "1-3", "--system", "missing.json"], "not found"),
        (["solve"], "is required"),
        (["solve", "1-3", "--fint", "a,b"], "--fint must be comma-separated numbers"),
        (["urdf", "--height", "1.7", "--out", "x"], "--height and --mass"),
    ],
)
def test_bad_input_exits_2_with_one_line(args, message, tmp_path, cli):
    result = cli(*args, cwd=tmp_path)
    assert result.returncode == 2, (result.stdout, result.stderr)
    assert message in result.stderr
    assert "Traceback" not in result.stderr


def test_friction_too_low_exits_3_naming_friction(tmp_path, cli):
    result = cli("solve", "1-3", "--mu", "0.3", "--no-compile", "--out", str(tmp_path / "r"))
    assert result.returncode == 3
    assert "friction constraint" in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / "r").exists()


SOLVE = ["solve", "1-3", "--nodes", "10", "--no-compile"]


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    """One small solve, written with ``--json -``: its folder and its standard output."""
    folder = tmp_path_factory.mktemp("solved")
    result = run(*SOLVE, "--out", str(folder / "run"), "--json", "-", cwd=folder)
    assert result.returncode == 0, result.stderr
    return folder / "run", result.stdout


def test_json_to_stdout_is_pure_json(solved):
    out, stdout = solved
    summary = json.loads(stdout)  # the table went to stderr
    assert summary["status"] == "solved" and summary["nodes"] == 10
    assert "NaN" not in (out / "summary.json").read_text()
    assert (out / ".bimanual-result").is_file()


def test_distribute_writes_json_to_stdout_and_refuses_bad_sizes(solved, tmp_path, cli):
    import shutil

    out, _ = solved
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    result = run("distribute", str(copy), "--json", "-")
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["qps"] == 11
    assert (copy / "distribution.csv").is_file() and (copy / "solution.csv").is_file()
    result = cli("distribute", str(copy), "--facets", "100000")
    assert (
        result.returncode == 2
        and "argument --facets: must be an integer in [4, 1024]" in result.stderr
    )


def test_distribute_on_a_failed_solve_says_so(solved, tmp_path, cli):
    import shutil

    out, _ = solved
    copy = tmp_path / "failed"
    shutil.copytree(out, copy)
    summary = json.loads((copy / "summary.json").read_text())
    summary.update(status="failed", message="ipopt: Maximum_Iterations_Exceeded")
    (copy / "summary.json").write_text(json.dumps(summary))
    result = cli("distribute", str(copy))
    assert result.returncode == 2
    assert "did not succeed (status failed: ipopt: Maximum_Iterations_Exceeded)" in result.stderr
    assert not (copy / "distribution.csv").exists()


def test_out_never_deletes_a_folder_it_did_not_write(tmp_path, cli):
    thesis = tmp_path / "thesis"
    thesis.mkdir()
    (thesis / "chapter1.tex").write_text("years of work")
    result = cli(*SOLVE, "--out", str(thesis), cwd=tmp_path)
    assert result.returncode == 2 and "not written by bimanual" in result.stderr
    assert "solving" not in result.stderr  # refused before the solve
    assert (thesis / "chapter1.tex").read_text() == "years of work"
    result = cli(*SOLVE, "--out", "..", cwd=thesis)
    assert result.returncode == 2 and (thesis / "chapter1.tex").is_file()


def test_ctrl_c_exits_130_and_keeps_the_earlier_result(solved, tmp_path):
    import shutil
    import signal
    import time

    out, _ = solved
    earlier = tmp_path / "earlier"
    shutil.copytree(out, earlier)
    before = (earlier / "summary.json").read_text()
    process = subprocess.Popen(
        [sys.executable, "-m", "bimanual.cli", "solve", "1-3", "--nodes", "1000", "--no-compile"]
        + ["--out", str(earlier)],
        stderr=subprocess.PIPE,
        text=True,
    )
    assert process.stderr.readline().startswith("solving")  # past the input checks
    time.sleep(1.5)  # building or in IPOPT (N = 1000 uncompiled: about 9 s of solve)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, stderr
    assert "bimanual: interrupted" in stderr and "Traceback" not in stderr
    assert (earlier / "summary.json").read_text() == before
    assert list(tmp_path.glob(".*")) == []


def test_simulate_trials_replaces_an_earlier_set_whole(tmp_path, cli):
    """Fewer trials into the same folder leave no stale trial of the earlier, larger set."""
    out = tmp_path / "sim"
    common = ["simulate-trials", "1-3", "--nodes", "10", "--no-compile", "--out", str(out)]
    assert run(*common, "--trials", "3").returncode == 0
    assert sorted(p.name for p in out.glob("trial_*.csv")) == [
        f"trial_00{k}.csv" for k in (1, 2, 3)
    ]
    result = cli(*common, "--trials", "2", "--seed", "5")
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in out.glob("trial_*.csv")) == ["trial_001.csv", "trial_002.csv"]
    assert list(tmp_path.glob(".*partial*")) == []


def test_a_failed_analysis_leaves_the_earlier_one_as_it_was(tmp_path, cli):
    trials, out, empty = tmp_path / "S1", tmp_path / "analysis", tmp_path / "empty"
    empty.mkdir()
    simulate = ["simulate-trials", "1-3", "--nodes", "10", "--no-compile", "--trials", "2"]
    assert cli(*simulate, "--out", str(trials)).returncode == 0
    assert run("analyze", str(trials), "--motion", "1-3", "--out", str(out)).returncode == 0
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    failed = cli("analyze", str(empty), "--out", str(out))
    assert failed.returncode == 2 and "Traceback" not in failed.stderr
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before


def test_the_command_line_imports_no_solver_and_no_plotting_library():
    """``import bimanual.cli`` (every command's parser) loads neither the solvers nor
    matplotlib, plotly or SciPy: a command imports what it needs when it runs."""
    heavy = ["casadi", "pinocchio", "scipy", "matplotlib", "plotly", "pandas", "proxsuite"]
    heavy += ["ezc3d", "dask", "example_robot_data", "yourdfpy"]
    code = f"import sys, bimanual.cli; print([m for m in {heavy!r} if m in sys.modules])"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"


def test_the_planar_solver_imports_no_scipy():
    """``import bimanual.ocp`` does not load SciPy (about 0.4 s); nor does a planar solve
    (``tests/test_interval_flow.py``)."""
    code = "import sys, bimanual.ocp; print('scipy' in sys.modules)"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "False"


def test_solve_leaves_the_figures_to_a_process_of_their_own(tmp_path):
    """The solving process never imports matplotlib; the figures are there when it ends."""
    out = tmp_path / "run"
    args = ["solve", "1-3", "--nodes", "10", "--no-compile", "--out", str(out)]
    code = (
        "import sys; from bimanual.cli import main; status = main(sys.argv[1:]); "
        "print('matplotlib' in sys.modules, status)"
    )
    done = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True)
    assert done.stdout.split()[-2:] == ["False", "0"], done.stderr
    for name in ("path.png", "velocity.png", "torques.png", "motion.html"):
        assert (out / name).stat().st_size > 0


def test_a_figure_failure_is_an_error_and_leaves_no_result(tmp_path):
    import os

    out = tmp_path / "run"
    env = {**os.environ, "MPLBACKEND": "no-such-backend"}
    done = subprocess.run(
        [sys.executable, "-m", "bimanual.cli", "solve", "1-3", "--nodes", "10", "--no-compile"]
        + ["--out", str(out)],
        capture_output=True,
        text=True,
        env=env,
    )
    assert done.returncode == 1
    assert "Traceback" not in done.stderr
    one_line = [line for line in done.stderr.splitlines() if line.startswith("bimanual: error:")]
    assert len(one_line) == 1 and "figure process" in one_line[0], done.stderr
    assert "no-such-backend" in one_line[0], done.stderr
    assert not out.exists() and list(tmp_path.iterdir()) == []
