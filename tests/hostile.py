"""The hostile table: inputs a careless or hostile user gives, and what the toolkit must answer.

Each command-line case is ``Case(id, build, status, message)``: ``build(scratch)`` returns the
argument list (its files made in ``scratch``, a `Scratch`), and the command must exit with
``status`` (2: bad input, 3: the problem fails) and one line holding ``message``, with no
traceback and without starting the work the input would spoil. Each API case is
``ApiCase(id, call, message)``: ``call()`` must raise `bimanual.InputError` holding ``message``.

The table is data so that a case found by a user, a review or the fuzz test of
``tests/test_fuzz.py`` is one more line here.
"""

from __future__ import annotations

import json
import re
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass
class Scratch:
    """A test's own folder, with a copy of four synthetic 1→3 trials made once per session."""

    tmp: Path
    trials_source: Path
    spatial_source: Path | None = None

    @property
    def trials(self) -> str:
        """The folder of the trials (``trial_001.csv`` … ``trial_004.csv``, ``system.json``)."""
        folder = self.tmp / "trials"
        if not folder.exists():
            shutil.copytree(self.trials_source, folder)
        return str(folder)

    @property
    def trial(self) -> str:
        return str(Path(self.trials) / "trial_001.csv")

    @property
    def trial_files(self) -> list[str]:
        return sorted(str(p) for p in Path(self.trials).glob("trial_*.csv"))

    def file(self, name: str, content: str | bytes = "x") -> str:
        path = self.tmp / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content)
        return str(path)

    def folder(self, name: str) -> str:
        path = self.tmp / name
        path.mkdir(parents=True, exist_ok=True)
        return str(path)

    def thesis(self) -> str:
        """A folder of the user's that the toolkit did not write (with a system.json in it)."""
        self.file("thesis/chapter1.tex", "years of work")
        self.file("thesis/system.json", '{"mine": true}')
        return str(self.tmp / "thesis")

    def subject(self, text: str | bytes) -> str:
        return self.file("subject.toml", text)

    def trial_with(self, name: str, change: Callable[[str], str]) -> str:
        """A copy of trial 1 with its text changed by ``change``."""
        return self.file(name, change(Path(self.trial).read_text()))

    def sweep_spec(self, huge: bool = False) -> str:
        """A sweep spec of one case (N = 10), or of 1,008,000 cases."""
        if not huge:
            return self.file("spec.toml", 'nodes = 10\n[grid]\nmotion = ["1-3"]\n')
        mu = [round(0.5 + 0.001 * i, 4) for i in range(1000)]
        durations = [round(0.5 + 0.01 * i, 3) for i in range(84)]
        grid = f'motion = ["all"]\nmu = {mu}\nduration = {durations}\n'
        return self.file("huge.toml", f"nodes = 10\n[grid]\n{grid}")

    def spatial_result(self, change: Callable[[Path], None]) -> str:
        """A copy of a 3-D result folder (human pair, N = 10) with one change."""
        folder = self.tmp / "spatial"
        shutil.copytree(self.spatial_source, folder)
        change(folder)
        return str(folder)


@dataclass(frozen=True)
class Case:
    id: str
    build: Callable[[Scratch], list[str]]
    status: int
    message: str


def _milliseconds(text: str) -> str:
    """A trial whose time column is in milliseconds."""
    lines = text.splitlines()
    header = lines[0].split(",")
    column = header.index("t")
    rows = []
    for line in lines[1:]:
        fields = line.split(",")
        fields[column] = repr(1000 * float(fields[column]))
        rows.append(",".join(fields))
    return "\n".join([lines[0], *rows]) + "\n"


def _truncate(name: str) -> Callable[[Path], None]:
    def change(folder: Path) -> None:
        data = (folder / name).read_bytes()
        (folder / name).write_bytes(data[: len(data) // 2])

    return change


NOT_WRITABLE = "/proc/bimanual-out"  # a folder no one can create, root included

PREDICT = ["predict", "--nodes", "10", "--no-compile"]
IDENTIFY = ["identify", "--nodes", "10", "--no-compile", "--resolution", "2", "--bootstrap", "2"]
SIMULATE = ["simulate-trials", "1-3", "--nodes", "10", "--no-compile"]
SOLVE = ["solve", "1-3", "--nodes", "10", "--no-compile"]

# -- the earlier commands' table (argument builders from the test's folder) ----------------------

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


def _result_dir(tmp_path, solution_csv=None, summary="{}"):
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


EARLIER = [  # (id, argument builder from the test folder, exit status, message)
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
    ("nodes-0", lambda t: ["solve", "1-3", "--nodes", "0"], 2, "argument --nodes: must be"),
    # the grip models (issue 23): a parameter of another model, out of range, unsatisfiable
    ("grip-unknown", lambda t: [*SOLVE, "--grip", "velcro"], 2, "invalid choice: 'velcro'"),
    (
        "grip-stray-parameter",
        lambda t: [*SOLVE, "--grip", "margin", "--reaction-time", "0.1"],
        2,
        "--reaction-time 0.1 is not supported by the planar model with grip='margin'",
    ),
    ("grip-margin-range", lambda t: [*SOLVE, "--safety-margin", "-1"], 2, "in [0, 2]"),
    ("grip-noise-range", lambda t: [*SOLVE, "--noise-cv", "1"], 2, "in [0, 1)"),
    (
        "grip-chance-unsatisfiable",
        lambda t: [*SOLVE, "--grip", "chance", "--noise-cv", "0.6"],
        2,
        "z k = 1.4 >= 1",
    ),
    (
        "grip-end-below",
        lambda t: [*SOLVE, "--grip", "margin", "--fint", "10"],
        3,
        "needs fint >= 10.84 N",
    ),
    (
        "grip-reaction-zero",
        lambda t: [*SOLVE, "--grip", "stop", "--reaction-time", "0"],
        2,
        "(0, 2]",
    ),
    (
        "scorecard-evaluations-without-fit",
        lambda t: ["scorecard", "--evaluations", "3", "--out", "sc"],
        2,
        "--evaluations goes with --fit",
    ),
    (
        "scorecard-fit-and-spec",
        lambda t: ["scorecard", "spec.toml", "--fit", "--out", "sc"],
        2,
        "not both",
    ),
    ("nodes-huge", lambda t: ["solve", "1-3", "--nodes", "100000"], 2, "[10, 2000]"),
    ("duration-huge", lambda t: ["solve", "1-3", "--duration", "1e6"], 2, "--duration"),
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
        "not a system.json file",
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
        "argument --seed: must be an integer in [0, ",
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


CASES = [
    *[
        Case(id_, lambda s, b=build: b(s.tmp), status, message)
        for id_, build, status, message in EARLIER
    ],
    # counts and physical numbers of the newer commands
    *[
        Case(
            f"{cmd}-cutoff-{value}",
            lambda s, p=pre, v=value: [
                *p,
                *s.trial_files,
                "--cutoff",
                v,
                "--out",
                str(s.tmp / "o"),
            ],
            2,
            "--cutoff",
        )
        for cmd, pre in (("predict", PREDICT), ("identify", IDENTIFY))
        for value in ("0", "-3", "nan", "inf")
    ],
    Case(
        "predict-cutoff-above-nyquist",
        lambda s: [*PREDICT, s.trial, "--cutoff", "150", "--out", str(s.tmp / "o")],
        2,
        "Nyquist",
    ),
    Case(
        "identify-cutoff-above-nyquist",
        lambda s: [*IDENTIFY, *s.trial_files, "--cutoff", "150", "--out", str(s.tmp / "o")],
        2,
        "Nyquist",
    ),
    Case(
        "predict-milliseconds",
        lambda s: [*PREDICT, s.trial_with("ms.csv", _milliseconds), "--out", str(s.tmp / "o")],
        2,
        "milliseconds",
    ),
    Case(
        "identify-milliseconds",
        lambda s: [
            *IDENTIFY,
            s.trial_with("ms.csv", _milliseconds),
            *s.trial_files,
            "--out",
            str(s.tmp / "o"),
        ],
        2,
        "milliseconds",
    ),
    Case(
        "predict-nodes-0",
        lambda s: ["predict", s.trial, "--nodes", "0", "--out", str(s.tmp / "o")],
        2,
        "--nodes",
    ),
    Case(
        "identify-nodes-0",
        lambda s: ["identify", *s.trial_files, "--nodes", "0", "--out", str(s.tmp / "o")],
        2,
        "--nodes",
    ),
    Case(
        "identify-bootstrap-0",
        lambda s: [*IDENTIFY[:-1], "0", *s.trial_files, "--out", str(s.tmp / "o")],
        2,
        "--bootstrap",
    ),
    Case(
        "identify-bootstrap-negative",
        lambda s: [*IDENTIFY[:-1], "-1", *s.trial_files, "--out", str(s.tmp / "o")],
        2,
        "--bootstrap",
    ),
    Case(
        "identify-bootstrap-huge",
        lambda s: [*IDENTIFY[:-1], "1000000000", *s.trial_files, "--out", str(s.tmp / "o")],
        2,
        "--bootstrap",
    ),
    Case(
        "identify-seed-negative",
        lambda s: [*IDENTIFY, "--seed", "-1", *s.trial_files, "--out", str(s.tmp / "o")],
        2,
        "--seed",
    ),
    Case(
        "identify-resolution-0",
        lambda s: [*IDENTIFY[:4], "--resolution", "0", *s.trial_files, "--out", str(s.tmp / "o")],
        2,
        "--resolution",
    ),
    Case(
        "predict-seed-negative",
        lambda s: [
            *PREDICT,
            "--pick",
            "random",
            "--seed",
            "-1",
            s.trial,
            "--out",
            str(s.tmp / "o"),
        ],
        2,
        "--seed",
    ),
    Case(
        "simulate-trials-huge",
        lambda s: [*SIMULATE, "--trials", "100000000", "--out", str(s.tmp / "o")],
        2,
        "--trials",
    ),
    Case(
        "simulate-trials-0",
        lambda s: [*SIMULATE, "--trials", "0", "--out", str(s.tmp / "o")],
        2,
        "--trials",
    ),
    Case(
        "simulate-seed-negative",
        lambda s: [*SIMULATE, "--seed", "-1", "--out", str(s.tmp / "o")],
        2,
        "--seed",
    ),
    Case("solve-nodes-0", lambda s: ["solve", "1-3", "--nodes", "0"], 2, "--nodes"),
    Case("solve-nodes-string", lambda s: ["solve", "1-3", "--nodes", "many"], 2, "--nodes"),
    Case("solve-mass-nan", lambda s: [*SOLVE, "--mass", "nan"], 2, "--mass"),
    Case("solve-mu-inf", lambda s: [*SOLVE, "--mu", "inf"], 2, "--mu"),
    Case("solve-torque-limit-0", lambda s: [*SOLVE, "--torque-limit", "0"], 2, "--torque-limit"),
    Case("solve-fn-min-negative", lambda s: [*SOLVE, "--fn-min", "-1"], 2, "--fn-min"),
    Case(
        "distribute-facets-0",
        lambda s: ["distribute", s.folder("r"), "--facets", "0"],
        2,
        "--facets",
    ),
    Case(
        "analyze-tolerance-inf",
        lambda s: ["analyze", s.trials, "--motion-tolerance", "inf", "--out", str(s.tmp / "o")],
        2,
        "--motion-tolerance",
    ),
    Case(
        "analyze-cutoff-0",
        lambda s: ["analyze", s.trials, "--cutoff", "0", "--out", str(s.tmp / "o")],
        2,
        "--cutoff",
    ),
    # every option means what it says on every model
    *[
        Case(f"{name}-robot", lambda s, b=build: [*b(s), "--robot", "human"], 2, "--robot")
        for name, build in (
            ("predict", lambda s: [*PREDICT, s.trial, "--out", str(s.tmp / "o")]),
            ("identify", lambda s: [*IDENTIFY, *s.trial_files, "--out", str(s.tmp / "o")]),
            ("simulate-trials", lambda s: [*SIMULATE, "--out", str(s.tmp / "o")]),
        )
    ],
    # outputs checked before the work
    *[
        Case(f"{name}-out-{kind}", lambda s, b=build, o=out: [*b(s), "--out", o(s)], 2, message)
        for name, build in (
            ("predict", lambda s: [*PREDICT, s.trial]),
            ("identify", lambda s: [*IDENTIFY, *s.trial_files]),
            ("analyze", lambda s: ["analyze", s.trials]),
            ("simulate-trials", lambda s: SIMULATE),
            ("solve", lambda s: SOLVE),
        )
        for kind, out, message in (
            ("thesis", lambda s: s.thesis(), "not written by bimanual"),
            ("file", lambda s: s.file("a_file"), "existing file"),
            ("not-writable", lambda s: NOT_WRITABLE, "cannot be created"),
            ("empty", lambda s: "", "needs a folder name"),
        )
    ],
    *[
        Case(f"sweep-{name}", lambda s, b=build: ["sweep", *b(s)], 2, message)
        for name, build, message in (
            (
                "spec-binary",
                lambda s: [s.file("b.toml", b"\x00\xff"), "--out", str(s.tmp / "o")],
                "not a TOML text file",
            ),
            ("out-file", lambda s: [s.sweep_spec(), "--out", s.file("a_file")], "existing file"),
            ("out-thesis", lambda s: [s.sweep_spec(), "--out", s.thesis()], "not written by"),
            (
                "out-not-writable",
                lambda s: [s.sweep_spec(), "--out", NOT_WRITABLE],
                "cannot be created",
            ),
            (
                "huge",
                lambda s: [s.sweep_spec(huge=True), "--out", str(s.tmp / "o")],
                "1,008,000 cases",
            ),
            (
                "scheduler-nobody",
                lambda s: [
                    s.sweep_spec(),
                    "--out",
                    str(s.tmp / "o"),
                    "--scheduler",
                    "tcp://127.0.0.1:9",
                ],
                "nothing listens there",
            ),
            (
                "workers-0",
                lambda s: [s.sweep_spec(), "--out", str(s.tmp / "o"), "--workers", "0"],
                "--workers",
            ),
        )
    ],
    *[
        Case(
            f"{name}-into-trials",
            lambda s, b=build: [*b(s), "--out", s.trials],
            2,
            "holds the result of bimanual simulate-trials",
        )
        for name, build in (
            ("solve", lambda s: SOLVE),
            ("analyze", lambda s: ["analyze", s.trial]),
            ("predict", lambda s: [*PREDICT, s.trial]),
            ("compare", lambda s: ["compare", "1-3", "--nodes", "10", "--no-compile"]),
            ("inspect", lambda s: ["inspect"]),
            ("urdf", lambda s: ["urdf", "--height", "1.7", "--mass", "70"]),
        )
    ],
    Case(
        "identify-out-user-system",
        lambda s: [
            *IDENTIFY,
            *s.trial_files,
            "--out",
            str(Path(s.file("mine/system.json", '{"mine": 1}')).parent),
        ],
        2,
        "not written by",
    ),
    Case("robot-empty", lambda s: [*SOLVE, "--robot", ""], 2, "--robot must be"),
    Case("out-name-too-long", lambda s: [*SOLVE, "--out", "o/" + "a" * 300], 2, "at most 200"),
    Case("json-name-too-long", lambda s: [*SOLVE, "--json", "b" * 300 + ".json"], 2, "at most 200"),
    Case(
        "solve-out-sweep",
        lambda s: [*SOLVE, "--out", str(Path(s.file("sweep/sweep.json", "{}")).parent)],
        2,
        "holds a sweep",
    ),
    Case(
        "analyze-json-folder",
        lambda s: ["analyze", s.trials, "--out", str(s.tmp / "o"), "--json", s.folder("j")],
        2,
        "is a folder",
    ),
    Case(
        "analyze-json-missing-folder",
        lambda s: [
            "analyze",
            s.trials,
            "--out",
            str(s.tmp / "o"),
            "--json",
            str(s.tmp / "no" / "s.json"),
        ],
        2,
        "does not exist",
    ),
    Case(
        "solve-json-not-writable",
        lambda s: [*SOLVE, "--out", str(s.tmp / "o"), "--json", NOT_WRITABLE + "/s.json"],
        2,
        "does not exist",
    ),
    # files the toolkit reads
    *[
        Case(
            f"{name}-subject-binary",
            lambda s, b=build: [*b(s), "--subject", s.subject(b"\x89PNG\r\n\x1a\n\xff\xfe\x00")],
            2,
            "not a TOML text file",
        )
        for name, build in (
            ("inspect", lambda s: ["inspect"]),
            ("solve", lambda s: SOLVE),
            ("robot-human", lambda s: [*SOLVE, "--robot", "human"]),
        )
    ],
    Case(
        "urdf-subject-binary",
        lambda s: ["urdf", "--subject", s.subject(b"\xff\xfe\x00"), "--out", str(s.tmp / "o")],
        2,
        "not a TOML text file",
    ),
    Case(
        "subject-height-string",
        lambda s: ["inspect", "--subject", s.subject('height_m = "tall"\nmass_kg = 70\n')],
        2,
        "height_m must be a positive number",
    ),
    Case(
        "subject-height-true",
        lambda s: ["inspect", "--subject", s.subject("height_m = true\nmass_kg = 70\n")],
        2,
        "height_m must be a positive number",
    ),
    Case(
        "subject-mass-list",
        lambda s: ["inspect", "--subject", s.subject("height_m = 1.7\nmass_kg = [70]\n")],
        2,
        "mass_kg must be a positive number",
    ),
    Case(
        "subject-malformed",
        lambda s: ["inspect", "--subject", s.subject("height_m = \n")],
        2,
        "malformed TOML",
    ),
    Case("subject-folder", lambda s: ["inspect", "--subject", s.folder("subj")], 2, "not a file"),
    Case("system-folder", lambda s: [*SOLVE, "--system", s.folder("sys")], 2, "not a file"),
    Case(
        "trial-binary",
        lambda s: [*PREDICT, s.file("bin.csv", b"\x00\xff\xfe" * 50), "--out", str(s.tmp / "o")],
        2,
        "bin.csv",
    ),
    Case(
        "distribute-no-summary", lambda s: ["distribute", s.folder("r")], 2, "not a result folder"
    ),
    Case(
        "spatial-nodes-truncated",
        lambda s: ["distribute", s.spatial_result(_truncate("nodes.npz"))],
        2,
        "nodes.npz",
    ),
    Case(
        "spatial-summary-truncated",
        lambda s: ["distribute", s.spatial_result(_truncate("summary.json"))],
        2,
        "summary.json",
    ),
    Case(
        "spatial-system-truncated",
        lambda s: ["distribute", s.spatial_result(_truncate("system.json"))],
        2,
        "system.json",
    ),
    Case(
        "spatial-nodes-missing-array",
        lambda s: [
            "distribute",
            s.spatial_result(lambda f: np.savez(f / "nodes.npz", states=np.zeros((3, 3)))),
        ],
        2,
        "nodes.npz",
    ),
    Case(
        "manifest-binary",
        lambda s: [
            "analyze",
            s.trials,
            "--manifest",
            s.file("m.csv", b"\xff\xfe\x00\x01"),
            "--out",
            str(s.tmp / "o"),
        ],
        2,
        "m.csv",
    ),
]
"""The command-line cases."""


@dataclass(frozen=True)
class ApiCase:
    id: str
    call: Callable[[], object]
    message: str


def _solve(**options):
    import bimanual as bm

    options = {"nodes": 10, "compile": False, **options}
    return bm.solve(bm.BimanualSystem.default(), bm.Task.parse_motion("1-3"), **options)


def _task(**values):
    import bimanual as bm

    return bm.Task(**{"start": (0.0, 0.45, 0.0), "goal": (0.2, 0.45, 0.0), **values})


def _distribute(trajectory):
    import bimanual as bm

    return bm.distribute(bm.BimanualSystem.default(), trajectory)


_TRAJECTORY = {
    "t": np.linspace(0, 1, 5),
    "p": np.zeros((5, 3)),
    "pd": np.zeros((5, 3)),
    "pdd": np.zeros((5, 3)),
}

API_CASES = [
    ApiCase(
        "grip-parameter-string", lambda: _solve(grip="stop", reaction_time="0.1"), "reaction_time"
    ),
    ApiCase("grip-not-a-name", lambda: _solve(grip=3), "grip must be one of"),
    ApiCase("fn_min-string", lambda: _solve(fn_min="1"), "fn_min"),
    ApiCase("fn_min-none-explicit", lambda: _solve(fn_min=[]), "fn_min"),
    ApiCase("torque_limit-string", lambda: _solve(torque_limit="5"), "torque_limit"),
    ApiCase("warm_start-string", lambda: _solve(warm_start="x"), "warm_start"),
    ApiCase("nodes-float", lambda: _solve(nodes=10.5), "nodes"),
    ApiCase("nodes-bool", lambda: _solve(nodes=True), "nodes"),
    ApiCase("compile-string", lambda: _solve(compile="yes"), "compile"),
    ApiCase("parse_motion-none", lambda: __import__("bimanual").Task.parse_motion(None), "motion"),
    ApiCase("parse_motion-int", lambda: __import__("bimanual").Task.parse_motion(13), "motion"),
    ApiCase("with_mass-string", lambda: __import__("bimanual").Handle().with_mass("1"), "mass"),
    ApiCase("with_mass-negative", lambda: __import__("bimanual").Handle().with_mass(-1), "mass"),
    ApiCase("distribute-none", lambda: _distribute(None), "trajectory"),
    ApiCase(
        "distribute-no-pd",
        lambda: _distribute({k: v for k, v in _TRAJECTORY.items() if k != "pd"}),
        "pd",
    ),
    ApiCase(
        "distribute-empty",
        lambda: _distribute({k: v[:0] for k, v in _TRAJECTORY.items()}),
        "trajectory",
    ),
    ApiCase("distribute-shapes", lambda: _distribute({**_TRAJECTORY, "p": np.zeros((4, 3))}), "p"),
    ApiCase("task-nested-pose", lambda: _task(start=[[0.0, 0.45, 0.0]]), "start"),
    ApiCase("task-column-pose", lambda: _task(start=np.zeros((3, 1))), "start"),
    ApiCase("task-bool-pose", lambda: _task(goal=(True, False, True)), "goal"),
    ApiCase("task-string-pose", lambda: _task(goal="0,0,0"), "goal"),
    ApiCase(
        "system-mu-string",
        lambda: __import__("bimanual").BimanualSystem.default().replace(mu="0.8"),
        "mu",
    ),
    ApiCase(
        "load_solution-missing",
        lambda: __import__("bimanual").load_solution("/nonexistent/result"),
        "/nonexistent/result",
    ),
]
"""The Python cases."""


def json_of(path: str | Path) -> dict:
    return json.loads(Path(path).read_text())


def no_traceback(stderr: str) -> bool:
    """Whether ``stderr`` holds no Python traceback nor a raw exception line."""
    return "Traceback" not in stderr and not re.search(r"^\w+(Error|Exception):", stderr, re.M)
