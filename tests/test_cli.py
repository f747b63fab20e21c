"""The command line: its exit status, its messages and its files.

``run`` is the command as a user runs it (a subprocess): ``--help``/``--version``, Ctrl-C,
``--json -`` and one real run per command. The other cases, above all the input errors, call
`bimanual.cli.main` in the test's process (the ``cli`` fixture, `cli_helpers`).
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from cli_helpers import run_subprocess as run


def test_help_and_version():
    assert run("--help").returncode == 0
    result = run("--version")
    assert result.returncode == 0 and result.stdout.startswith("bimanual ")
    for command in ("inspect", "urdf", "solve"):
        assert run(command, "--help").returncode == 0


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


# -- hostile input: a table of argument lists and exit codes, all failing before any solve --------

_URDF_LINK = '<link name="{name}"><inertial><mass value="{mass}"/>'
_INERTIA = '<inertia ixx="{a}" ixy="0" ixz="0" iyy="{b}" iyz="0" izz="{c}"/>'


def _system_with(tmp_path, change=None, urdf_change=None, raw=None):
    """A copy of the default system.json with one change; returns its path."""
    from bimanual.system import BimanualSystem

    folder = tmp_path / "sys"
    path = BimanualSystem.default().save(folder)
    if raw is not None:
        path.write_bytes(raw)
        return path
    if change:
        description = json.loads(path.read_text())
        change(description)
        path.write_text(json.dumps(description))
    if urdf_change:
        urdf = folder / "left_arm.urdf"
        urdf.write_text(urdf_change(urdf.read_text()))
    return path


def _bad_link(mass="1.0", a="0.01", b="0.01", c="0.01"):
    """Replace the upper arm's inertial by one with these values."""
    import re

    def change(text):
        return re.sub(
            r"<inertial>.*?</inertial>",
            f'<inertial><origin xyz="0.1 0 0"/><mass value="{mass}"/>'
            + _INERTIA.format(a=a, b=b, c=c)
            + "</inertial>",
            text,
            count=1,
            flags=re.S,
        )

    return change


def _subject(tmp_path, **values):
    path = tmp_path / "subject.toml"
    lines = {"height_m": 1.75, "mass_kg": 70.0, **values}
    path.write_text("".join(f"{k} = {v}\n" for k, v in lines.items()))
    return str(path)


def _result_dir(tmp_path, solution_csv=None, summary=None):
    """A result folder with the default system, and the given solution.csv and summary.json."""
    from bimanual.solution import CSV_COLUMNS

    path = _system_with(tmp_path)
    folder = path.parent
    header = ",".join(CSV_COLUMNS) + "\n"
    (folder / "solution.csv").write_text(header if solution_csv is None else solution_csv)
    if summary is not None:
        (folder / "summary.json").write_text(summary)
    return str(folder)


def _two_rows():
    from bimanual.solution import CSV_COLUMNS

    rows = [[0.0] * len(CSV_COLUMNS), [1.0] + [0.0] * (len(CSV_COLUMNS) - 1)]
    return ",".join(CSV_COLUMNS) + "\n" + "".join(",".join(map(str, r)) + "\n" for r in rows)


def _thesis(tmp_path):
    folder = tmp_path / "thesis"
    folder.mkdir()
    (folder / "chapter1.tex").write_text("years of work")
    return str(folder)


def _a_file(tmp_path):
    (tmp_path / "a_file").write_text("x")
    return str(tmp_path / "a_file")


SOLVE = ["solve", "1-3", "--nodes", "10", "--no-compile"]
HOSTILE = [  # (id, argument builder from tmp_path, exit status, message)
    ("out-thesis", lambda t: [*SOLVE, "--out", _thesis(t)], 2, "not written by bimanual"),
    ("out-parent", lambda t: [*SOLVE, "--out", ".."], 2, "working directory"),
    ("out-cwd", lambda t: [*SOLVE, "--out", "."], 2, "working directory"),
    ("out-file", lambda t: [*SOLVE, "--out", _a_file(t)], 2, "existing file"),
    ("out-under-file", lambda t: [*SOLVE, "--out", _a_file(t) + "/x"], 2, "is a file"),
    ("json-folder", lambda t: [*SOLVE, "--out", "r", "--json", str(t)], 2, "is a folder"),
    ("json-missing", lambda t: [*SOLVE, "--json", "no/such/s.json"], 2, "does not exist"),
    ("inspect-out-file", lambda t: ["inspect", "--out", _a_file(t)], 2, "existing file"),
    ("inspect-out-thesis", lambda t: ["inspect", "--out", _thesis(t)], 2, "not written by"),
    (
        "urdf-out-file",
        lambda t: ["urdf", "--height", "1.7", "--mass", "70", "--out", _a_file(t)],
        2,
        "existing file",
    ),
    ("nodes-0", lambda t: ["solve", "1-3", "--nodes", "0"], 2, "nodes must be an integer"),
    ("nodes-huge", lambda t: ["solve", "1-3", "--nodes", "100000"], 2, "<= 2000"),
    ("duration-huge", lambda t: ["solve", "1-3", "--duration", "1e6"], 2, "duration must lie"),
    ("duration-tiny", lambda t: ["solve", "1-3", "--duration", "1e-6"], 2, "duration must lie"),
    ("fint-huge", lambda t: ["solve", "1-3", "--fint", "1e6"], 2, "fint must be <="),
    (
        "start-is-goal",
        lambda t: ["solve", "--start", "0,0.45,0", "--goal", "0,0.45,0"],
        2,
        "same pose",
    ),
    ("cost-1.2.3", lambda t: ["solve", "1-3", "--cost", "1.2.3*torque_change"], 2, "cost term"),
    ("cost-1e400", lambda t: ["solve", "1-3", "--cost", "1e400*torque_change"], 2, "finite"),
    (
        "cost-1e+2",
        lambda t: [*SOLVE, "--cost", "torque_change+1e+2*nope"],
        2,
        "unknown cost 'nope'",
    ),
    (
        "mu-string",
        lambda t: ["solve", "1-3", "--system", str(_system_with(t, lambda d: d.update(mu="a")))],
        2,
        "mu must be a number",
    ),
    (
        "mu-null",
        lambda t: ["solve", "1-3", "--system", str(_system_with(t, lambda d: d.update(mu=None)))],
        2,
        "mu must be a number",
    ),
    (
        "gravity-string",
        lambda t: [
            "solve",
            "1-3",
            "--system",
            str(_system_with(t, lambda d: d.update(gravity="9.81"))),
        ],
        2,
        "gravity must be a number",
    ),
    (
        "system-binary",
        lambda t: ["solve", "1-3", "--system", str(_system_with(t, raw=b"\x89PNG\xff\xfe\x00"))],
        2,
        "malformed JSON",
    ),
    (
        "system-list",
        lambda t: ["solve", "1-3", "--system", str(_system_with(t, raw=b"[1, 2]"))],
        2,
        "expected a JSON object",
    ),
    (
        "urdf-not-xml",
        lambda t: [
            "inspect",
            "--system",
            str(_system_with(t, urdf_change=lambda s: "not xml at all")),
        ],
        2,
        "not XML",
    ),
    (
        "link-mass-negative",
        lambda t: ["inspect", "--system", str(_system_with(t, urdf_change=_bad_link(mass="-1.1")))],
        2,
        "mass -1.1 kg is negative",
    ),
    (
        "link-mass-zero",
        lambda t: ["inspect", "--system", str(_system_with(t, urdf_change=_bad_link(mass="0")))],
        2,
        "mass 0 kg with a non-zero inertia",
    ),
    (
        "link-inertia-nan",
        lambda t: ["inspect", "--system", str(_system_with(t, urdf_change=_bad_link(c="nan")))],
        2,
        "not a finite number",
    ),
    (
        "link-not-definite",
        lambda t: ["inspect", "--system", str(_system_with(t, urdf_change=_bad_link(a="-0.01")))],
        2,
        "not positive definite",
    ),
    (
        "link-triangle",
        lambda t: [
            "inspect",
            "--system",
            str(_system_with(t, urdf_change=_bad_link(a="0.01", b="0.01", c="0.05"))),
        ],
        2,
        "triangle inequality",
    ),
    ("subject-heavy", lambda t: ["inspect", "--subject", _subject(t, mass_kg=1e6)], 2, "mass_kg"),
    (
        "subject-shoulders",
        lambda t: ["inspect", "--subject", _subject(t, shoulder_distance_fraction=5.0)],
        2,
        "shoulder_distance_fraction",
    ),
    ("distribute-header-only", lambda t: ["distribute", _result_dir(t)], 2, "0 rows"),
    (
        "simulate-seed-negative",
        lambda t: ["simulate-trials", "1-3", "--seed", "-1", "--out", str(t / "sim")],
        2,
        "--seed must be an integer >= 0",
    ),
    (
        "simulate-out-thesis",
        lambda t: ["simulate-trials", "1-3", "--out", _thesis(t)],
        2,
        "not written by bimanual",
    ),
    ("analyze-out-thesis", lambda t: ["analyze", str(t), "--out", _thesis(t)], 2, "not written"),
    (
        "distribute-bad-summary",
        lambda t: ["distribute", _result_dir(t, _two_rows(), "{not json")],
        2,
        "malformed JSON",
    ),
]


@pytest.mark.parametrize(
    "build, status, message", [case[1:] for case in HOSTILE], ids=[case[0] for case in HOSTILE]
)
def test_hostile_input_exits_with_one_line(build, status, message, tmp_path, cli):
    work = tmp_path / "work"
    work.mkdir()
    result = cli(*build(tmp_path), cwd=work)
    assert result.returncode == status, (result.stdout, result.stderr)
    assert message in result.stderr
    assert "Traceback" not in result.stderr and "Error:" not in result.stderr.replace("error:", "")
    assert not (work / "r").exists() and list(tmp_path.glob("**/.*partial*")) == []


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
    assert result.returncode == 2 and "facets must be an integer >= 4 and <= 1024" in result.stderr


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
