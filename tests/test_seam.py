"""The seam between the models on the command line: every flag of ``solve`` and ``compare``
with ``--robot`` either changes what it should (the files record it) or exits 2 naming it.

The table below lists every option string of both commands' parsers (the first test makes sure
none is missing): a flag is *recorded* (the run's summary or system.json holds its value),
*refused* (exit 2, one line naming the flag), or a flag of the command itself (``--out``,
``--json``, ``--no-figures``: their files are checked). The recorded ones share a few real 3-D
solves (human arms, N = 10) in this process.
"""

from __future__ import annotations

import json

import pytest

from bimanual.anthropometry import Subject
from bimanual.cli import build_parser

ROBOT = ("--robot", "human")

REFUSED_BY_SOLVE = {
    "--solver": (("--solver", "fatrop"), "--solver fatrop is not supported by the 3-D model"),
    "--no-cop-limit": (("--no-cop-limit",), "--no-cop-limit is not supported by the 3-D model"),
    "--cost": (
        ("--cost", "min_jerk"),
        "--cost min_jerk is not supported by the 3-D model (it minimises the torque change",
    ),
    "--start-velocity": (
        ("--start-velocity", "0.1,0,0"),
        "--start-velocity 0.1,0,0 is not supported by the 3-D model",
    ),
    "--goal-velocity": (
        ("--goal-velocity", "0,0.1,0"),
        "--goal-velocity 0,0.1,0 is not supported by the 3-D model",
    ),
    "--start-acceleration": (
        ("--start-acceleration=0.5,0,0",),
        "--start-acceleration 0.5,0,0 is not supported by the 3-D model",
    ),
    "--goal-acceleration": (
        ("--goal-acceleration=0,0.5,0",),
        "--goal-acceleration 0,0.5,0 is not supported by the 3-D model",
    ),
    "--system": (("--system", "system.json"), "give --robot or --system, not both"),
    "--bases": (("--bases=0,0,0,0;1,0,0,0",), "bases cannot be given"),
    "--viscosity": (
        ("--viscosity", "0.5"),
        "--viscosity 0.5,0.5 is not supported by the cost 'torque_change'",
    ),
    # a grip model's parameter without its grip model (the default coulomb)
    **{
        flag: (
            (flag, value),
            f"{flag} {value} is not supported by the 3-D model with grip='coulomb' "
            f"({flag[2:].replace('-', '_')} is a parameter of grip=",
        )
        for flag, value in (
            ("--reaction-time", "0.2"),
            ("--slip-probability", "0.05"),
            ("--noise-cv", "0.2"),
            ("--timing-error", "0.1"),
            ("--grip-offset", "3"),
            ("--grip-gain", "1.5"),
        )
    },
}
REFUSED_BY_COMPARE = {
    **REFUSED_BY_SOLVE,
    "--objective": (
        ("--objective", "min_fint"),
        "--objective min_fint is not supported by the 3-D",
    ),
    "--facets": (("--facets", "8"), "--facets 8 is not supported by the 3-D model"),
    "--fint-weight": (("--fint-weight", "0.1"), "--fint-weight 0.1 is not supported by the 3-D"),
}
# recorded: flag -> (arguments, file, key path, expected value)
RECORDED_IN_SOLVE = {
    "motion": ((), "summary.json", ("task", "name"), "1-3"),
    "--nodes": (("--nodes", "10"), "summary.json", ("nodes",), 10),
    "--duration": (("--duration", "0.9"), "summary.json", ("task", "duration"), 0.9),
    "--fint": (("--fint", "12"), "summary.json", ("task", "fint"), [12.0, 12.0]),
    "--fn-min": (("--fn-min", "2"), "summary.json", ("options", "fn_min"), 2.0),
    "--torque-limit": (("--torque-limit", "80"), "summary.json", ("options", "torque_limit"), 80.0),
    "--no-compile": (("--no-compile",), "summary.json", ("options", "compile"), False),
    "--mass": (("--mass", "1.0"), "system.json", ("object", "mass"), 1.0),
    "--mu": (("--mu", "1.2"), "system.json", ("mu",), 1.2),
    "--robot": (ROBOT, "system.json", ("kind",), "spatial"),
    "--grip": (("--grip", "margin"), "summary.json", ("options", "grip"), "margin"),
    "--targets": (  # the shipped set with target 3 moved 2 cm to the right
        ("--targets", "tests/data/targets-shifted.toml"),
        "summary.json",
        ("task", "goal"),
        [0.12, 0.45, 0.0],
    ),
    "--safety-margin": (
        ("--safety-margin", "0.2"),
        "summary.json",
        ("options", "safety_margin"),
        0.2,
    ),
}
RECORDED_IN_SECOND_SOLVE = {
    "--start": (("--start", "0,0.35,0"), "summary.json", ("task", "start"), [0.0, 0.35, 0.0]),
    "--goal": (("--goal", "0.1,0.45,0"), "summary.json", ("task", "goal"), [0.1, 0.45, 0.0]),
    "--hessian": (
        ("--hessian", "limited-memory"),
        "summary.json",
        ("options", "hessian"),
        "limited-memory",
    ),
    "--subject": (
        ("--subject", "models/subjects/default.toml"),
        "system.json",
        ("source", "robots", "left", "subject"),
        lambda: Subject.from_toml("models/subjects/default.toml").to_dict(),
    ),
    "--object-motion": (("--object-motion", "se3"), "summary.json", ("object_motion",), "se3"),
    "--arm-weights": (
        ("--arm-weights", "2,1"),
        "summary.json",
        ("options", "arm_weights"),
        [2.0, 1.0],
    ),
    "--object-damping": (
        ("--object-damping", "3"),
        "system.json",
        ("object", "object_damping"),
        3.0,
    ),
}
OF_THE_COMMAND = {"--out", "--json", "--no-figures", "-h", "--help"}


def _flags(command: str) -> set[str]:
    parser = build_parser()
    sub = parser._subparsers._group_actions[0].choices[command]  # noqa: SLF001 - argparse's table
    flags = set()
    for action in sub._actions:  # noqa: SLF001
        flags.update(action.option_strings or [action.dest])
    return flags


@pytest.mark.parametrize(
    "command, table",
    [
        ("solve", {**REFUSED_BY_SOLVE, **RECORDED_IN_SOLVE, **RECORDED_IN_SECOND_SOLVE}),
        ("compare", {**REFUSED_BY_COMPARE, **RECORDED_IN_SOLVE, **RECORDED_IN_SECOND_SOLVE}),
    ],
)
def test_the_table_covers_every_flag(command, table):
    missing = _flags(command) - set(table) - OF_THE_COMMAND
    assert missing == set(), f"{command}: flags without a row in the seam table: {missing}"


REFUSALS = [("solve", flag) for flag in sorted(REFUSED_BY_SOLVE)] + [
    ("compare", flag) for flag in sorted(REFUSED_BY_COMPARE)
]


@pytest.mark.parametrize("command, flag", REFUSALS)
def test_a_flag_the_3d_model_does_not_take_exits_2_naming_it(cli, tmp_path, command, flag):
    table = REFUSED_BY_SOLVE if command == "solve" else REFUSED_BY_COMPARE
    arguments, message = table[flag]
    (tmp_path / "system.json").write_text("{}")
    result = cli(command, "1-3", *ROBOT, "--nodes", "10", *arguments, "--out", "out", cwd=tmp_path)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert message in lines[-1] and lines[-1].startswith("bimanual: error: "), result.stderr
    assert "Traceback" not in result.stderr and not (tmp_path / "out").exists()


def _value(folder, file, path):
    value = json.loads((folder / file).read_text())
    for key in path:
        value = value[key]
    return value


def _check_recorded(folder, rows):
    for flag, (_, file, path, expected) in rows.items():
        expected = expected() if callable(expected) else expected
        got = _value(folder, file, path)
        assert got == pytest.approx(expected) if isinstance(expected, float) else got == expected, (
            flag,
            got,
            expected,
        )


def _arguments(rows):
    return [a for arguments, *_ in rows.values() for a in arguments]


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    """One 3-D solve with every flag of RECORDED_IN_SOLVE, as a user runs it."""
    from cli_helpers import run_subprocess

    folder = tmp_path_factory.mktemp("seam")
    result = run_subprocess(
        "solve",
        "1-3",
        *_arguments(RECORDED_IN_SOLVE),
        "--out",
        folder / "run",
        "--json",
        folder / "s.json",
        "--no-figures",
        timeout=900,
    )
    return folder, result


def test_the_flags_of_a_3d_solve_reach_its_files(solved):
    folder, result = solved
    assert result.returncode == 0, result.stderr
    _check_recorded(folder / "run", RECORDED_IN_SOLVE)
    summary = _value(folder / "run", "summary.json", ())
    assert summary["status"] == "solved" and summary["checks"]["normal_force"]["passed"]
    assert json.loads((folder / "s.json").read_text()) == summary  # --json
    assert not list((folder / "run").glob("*.png"))  # --no-figures


def test_the_other_flags_of_a_3d_solve_reach_its_files(cli, tmp_path):
    """--start/--goal, --hessian, --subject, --object-motion: recorded even if the solve does
    not converge (exit 3 writes the files too)."""
    arguments = _arguments(RECORDED_IN_SECOND_SOLVE)
    result = cli(
        "solve", *ROBOT, "--nodes", "10", *arguments, "--out", tmp_path / "run", "--no-figures"
    )
    assert result.returncode in (0, 3), result.stderr
    _check_recorded(tmp_path / "run", RECORDED_IN_SECOND_SOLVE)


def test_the_flags_of_a_3d_compare_reach_its_files(cli, tmp_path):
    """compare --robot: the optimal control's options in global/summary.json, the distribution's
    least normal force in local/, both the given ones."""
    arguments = _arguments({k: v for k, v in RECORDED_IN_SOLVE.items() if k != "--no-compile"})
    result = cli(
        "compare", "1-3", *arguments, "--objective", "min_torque", "--out", tmp_path / "cmp"
    )
    assert result.returncode in (0, 3), result.stderr
    rows = {k: v for k, v in RECORDED_IN_SOLVE.items() if v[1] == "summary.json"}
    _check_recorded(
        tmp_path / "cmp" / "global", {k: v for k, v in rows.items() if k != "--no-compile"}
    )
    local = json.loads((tmp_path / "cmp" / "local" / "dist_summary.json").read_text())
    assert local["settings"]["fn_min"] == 2.0 and local["objective"] == "min_torque"
