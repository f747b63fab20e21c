"""Fuzzing the edge: argument lists drawn from the parser's own option table, hostile values in.

Property: whatever the arguments, every sub-command either refuses them (exit 2, one line, no
traceback) or starts its work. The work itself is not run here (a solve, a sweep, figures):
the functions that do it are replaced by one that raises `WorkStarted`, so that each example
takes milliseconds and the test is bounded in time; the hostile table (``tests/hostile.py``)
holds the cases that go through the work. The Python API gets the same treatment: an option or
an input of the wrong type or range is an `InputError` naming it.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import bimanual as bm
from bimanual.cli import build_parser, main
from bimanual.errors import InputError
from bimanual.options import OPTION_NAMES, PLANAR, SPATIAL, OcpOptions

HOSTILE_NUMBERS = ["0", "-1", "nan", "inf", "-inf", "1e308", "-1e308", "", "x", "1,2", "0x10", " "]
"""Values for an option that takes a number, or a string that should hold numbers."""


class WorkStarted(BaseException):
    """Raised in place of the work: the arguments passed every check at the edge."""


def _work(*args, **kwargs):
    raise WorkStarted


WORK = (
    "bimanual.api.solve",
    "bimanual.api.compare",
    "bimanual.api.distribute",
    "bimanual.fit.predict_trial",
    "bimanual.identification.identify",
    "bimanual.sweeps.run.sweep",
    "bimanual.scorecards.run.scorecard",
    "bimanual.scorecards.fit.fit_scorecard",
    "bimanual.figures.save",
    "bimanual.figures.plot",
)


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


COMMANDS = _subparsers()


def _paths(scratch) -> list[str]:
    """Files and folders for an argument that names one: good ones and hostile ones."""
    return [
        scratch["trial"],
        scratch["trials"],
        scratch["binary"],
        scratch["empty"],
        scratch["folder"],
        str(scratch["tmp"] / "missing.csv"),
        str(scratch["tmp"] / "run[1].csv"),
        "/proc/bimanual-out",
        "",
    ]


def _valid(action: argparse.Action, scratch) -> list[str]:
    """Values the option takes: its choices, its default, the ends of its range, a good path."""
    pool = [str(c) for c in action.choices or ()]
    if action.default not in (None, False, argparse.SUPPRESS):
        pool.append(str(action.default))
    bounds = getattr(action.type, "range", None)
    if bounds is not None:
        pool += [f"{v:g}" for v in (bounds.low, bounds.high) if math.isfinite(v)]
    if action.dest in ("files", "trials"):
        pool += [scratch["trial"], scratch["trials"]]
    if action.dest in ("out", "json"):
        pool.append(str(scratch["tmp"] / "out" / action.dest))
    if action.dest == "motion":
        pool += ["1-3", "2-4"]
    if action.dest == "robot":
        pool += ["human", "panda,panda"]
    if action.dest == "result_dir":
        pool.append(scratch["result"])
    return pool


def _hostile(action: argparse.Action, scratch) -> list[str]:
    """Values no option should take, or that name something that is not what it needs."""
    pool = list(HOSTILE_NUMBERS)
    if action.type is None or action.dest in ("files", "spec", "result_dir", "out", "json"):
        pool += _paths(scratch)
    if action.dest == "motion":
        pool += ["1-1", "5-6", "13", "-", "1-3-2"]
    if action.dest == "robot":
        pool += ["nope", ",", "human,human,human"]
    return pool


def _values(action: argparse.Action, scratch, valid_odds: int) -> st.SearchStrategy[str]:
    """A value for one option: a valid one ``valid_odds`` times in ``valid_odds + 1``."""
    valid, hostile = _valid(action, scratch), _hostile(action, scratch)
    if not valid:
        return st.sampled_from(hostile)
    return st.integers(0, valid_odds).flatmap(
        lambda k: st.sampled_from(hostile if k == 0 else valid)
    )


@st.composite
def argument_lists(draw, command: str, scratch) -> list[str]:
    parser = COMMANDS[command]
    actions = [a for a in parser._actions if a.dest != "help"]
    positional = [a for a in actions if not a.option_strings]
    optional = [a for a in actions if a.option_strings]
    args = [command]
    for action in positional:
        if action.nargs == "?" and draw(st.booleans()):
            continue
        count = draw(st.integers(1, 3)) if action.nargs == "+" else 1
        args += [draw(_values(action, scratch, valid_odds=4)) for _ in range(count)]
    required = [a for a in optional if a.required]
    chosen = draw(st.lists(st.sampled_from(optional), max_size=4, unique_by=id))
    for action in required + [a for a in chosen if not a.required]:
        flag = action.option_strings[-1]
        if action.nargs == 0:
            args.append(flag)
        else:
            args.append(f"{flag}={draw(_values(action, scratch, valid_odds=2))}")
    return args


@pytest.fixture(scope="module")
def scratch(tmp_path_factory, trials_source):
    import shutil

    tmp = tmp_path_factory.mktemp("fuzz")
    shutil.copytree(trials_source, tmp / "trials")
    (tmp / "binary.bin").write_bytes(b"\x89PNG\r\n\x1a\n\x00\xff" * 20)
    (tmp / "empty.csv").write_text("")
    (tmp / "folder").mkdir()
    solve = ["solve", "1-3", "--nodes", "10", "--no-compile", "--no-figures"]
    assert main([*solve, "--out", str(tmp / "result")]) == 0
    return {
        "result": str(tmp / "result"),
        "tmp": tmp,
        "trials": str(tmp / "trials"),
        "trial": str(tmp / "trials" / "trial_001.csv"),
        "binary": str(tmp / "binary.bin"),
        "empty": str(tmp / "empty.csv"),
        "folder": str(tmp / "folder"),
    }


def _run(args: list[str]) -> tuple[int | str, str]:
    """``main(args)`` in this process: the exit status (or ``"work"``) and standard error."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            status = main(args)
        except SystemExit as exit_:
            status = exit_.code if isinstance(exit_.code, int) else 2
        except WorkStarted:
            status = "work"
    return status, err.getvalue()


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_every_argument_list_is_refused_in_one_line_or_starts_the_work(
    command, scratch, monkeypatch, tmp_path
):
    for target in WORK:
        monkeypatch.setattr(target, _work)
    monkeypatch.chdir(tmp_path)  # default output folders land here

    @settings(
        max_examples=40,
        deadline=None,
        database=None,
        suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    )
    @given(args=argument_lists(command, scratch))
    def check(args):
        status, stderr = _run(args)
        event(f"status {status}")
        assert status in (0, 2, 3, 130, "work"), (args, status, stderr)
        assert "Traceback" not in stderr, (args, stderr)
        if status == 2:
            lines = [line for line in stderr.splitlines() if line.startswith("bimanual: error")]
            assert len(lines) == 1, (args, stderr)

    check()


# -- the Python API ---------------------------------------------------------------------------

HOSTILE_PYTHON = [
    "1",
    "",
    [],
    [1.0],
    {},
    math.nan,
    math.inf,
    -1,
    -1.0,
    0,
    10**9,
    True,
    1.5,
    np.array([1.0, 2.0]),
    object(),
]


@settings(max_examples=200, deadline=None, database=None)
@given(name=st.sampled_from(OPTION_NAMES), value=st.sampled_from(HOSTILE_PYTHON))
def test_an_option_of_any_type_is_accepted_or_refused_by_name(name, value):
    """`OcpOptions` and each model's `resolve` take a value or raise an `InputError` naming
    the option; never another exception."""
    try:
        options = OcpOptions(**{name: value})
        for model in (PLANAR, SPATIAL):
            with contextlib.suppress(InputError):
                model.resolve(options)
    except InputError as error:
        assert name in str(error)


POSES = [
    [[0.0, 0.45, 0.0]],
    np.zeros((3, 1)),
    (True, False, True),
    "0,0,0",
    None,
    (0.0, 0.45),
    (0.0, 0.45, 0.0, 1.0),
    (math.nan, 0.45, 0.0),
    {"x": 0.0},
    (0.0, "0.45", 0.0),
]


@settings(max_examples=60, deadline=None, database=None)
@given(
    field=st.sampled_from(["start", "goal", "start_velocity", "goal_acceleration"]),
    value=st.sampled_from(POSES),
)
def test_a_pose_that_is_not_three_numbers_is_refused_by_name(field, value):
    values = {"start": (0.0, 0.45, 0.0), "goal": (0.2, 0.45, 0.0), field: value}
    with pytest.raises(InputError, match=field):
        bm.Task(**values)


@settings(max_examples=40, deadline=None, database=None)
@given(value=st.sampled_from(HOSTILE_PYTHON + [None]))
def test_inputs_of_the_wrong_type_are_refused_by_name(value):
    """A motion, a handle mass, a trajectory of the wrong type: an `InputError` naming it."""
    with pytest.raises(InputError, match="motion"):
        bm.Task.parse_motion(value)
    real = isinstance(value, (int, float)) and not isinstance(value, bool)
    if not (real and math.isfinite(value) and value > 0):
        with pytest.raises(InputError, match="mass"):
            bm.Handle().with_mass(value)
    with pytest.raises(InputError, match="trajectory"):
        bm.distribute(bm.BimanualSystem.default(), value)
