"""Own target sets (bimanual.targets, --targets, a sweep spec's targets key) and the manifest's
subject. The oracle is the target file itself: the poses a task starts and ends at, the motions
detected from recordings that start and end at them."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from c3d_twin import write_pose_trial
from cli_helpers import run_subprocess

import bimanual as bm
from bimanual.errors import InputError
from bimanual.experiment import detect_motion, load_session
from bimanual.targets import read_targets
from bimanual.task import Task

LAB = "duration_s = 0.9\n[targets.A]\npose = [-0.05, 0.40, 0.0]\n[targets.B]\npose = [0.08, 0.50, 0.1]\n"
START, GOAL = (-0.05, 0.40, 0.0), (0.08, 0.50, 0.1)


@pytest.fixture
def lab(tmp_path):
    path = tmp_path / "lab_targets.toml"
    path.write_text(LAB)
    return path


def test_a_target_file_gives_the_poses_motions_and_defaults(lab):
    targets = read_targets(lab)
    assert targets.motions() == ["A-B", "B-A"]
    task = Task.parse_motion("B-A", targets=lab)
    assert task.start == GOAL and task.goal == START and task.name == "B-A"
    assert task.duration == 0.9 and task.fint == (10.0, 10.0)  # the file's, the shipped default
    with pytest.raises(InputError, match="unknown target '1'.*lab_targets.toml"):
        Task.parse_motion("1-A", targets=lab)
    assert Task.parse_motion("1-3").start == (0.0, 0.35, 0.0)  # the shipped set, unchanged


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[targets.A]\npose = [0.0, 0.4, 0.0]\n", "1 target(s); a motion needs two"),
        (
            "[targets.A]\npose = [0.0, 0.4, 0.0]\n[targets.B]\npose = [0.0, 0.4, 0.5]\n",
            "targets A and B share the position (0, 0.4)",
        ),
        ("[targets.A]\npose = [0.0, 0.4]\n[targets.B]\npose = [0.1, 0.4, 0]\n", "target A: pose"),
        ("[targets.A]\nposition = 1\n", "[targets.A] needs pose"),
        ("speed = 1\n", "unknown key"),
        (
            "[targets.A]\npose = [0.0, 0.4, 0.0]\nextra = 1\n[targets.B]\npose = [0.1, 0.4, 0]\n",
            "[targets.A]: unknown key(s) extra; known: pose",
        ),
        ("[targets\n", "malformed TOML"),
    ],
)
def test_a_bad_target_file_is_refused_naming_it(tmp_path, text, message):
    path = tmp_path / "t.toml"
    path.write_text(text)
    with pytest.raises(InputError, match=f"t.toml: .*{re.escape(message)}"):
        read_targets(path)


def test_a_result_folder_s_record_gives_the_set_back(lab, tmp_path):
    """``targets.json`` (`TargetSet.to_json`, as a solve writes it): read back by
    `resolve_targets` it is the file's set, with a source naming it."""
    from bimanual.targets import resolve_targets

    record = tmp_path / "targets.json"
    record.write_text(json.dumps(read_targets(lab).to_json()))
    again = resolve_targets(record)
    assert again == read_targets(lab) and again.source == str(record)
    assert again.pose("B").tolist() == list(GOAL) and again.duration_s == 0.9


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('{"targets": {"A": [0, 0.4, 0], "B": [0.1, 0.4, 0]}, "speed": 1}', "unknown key(s) speed"),
        ('{"duration_s": 1.0}', "needs an object targets"),
        ('{"targets": {"A": [0, 0.4, 0], "B": [0.1, 0.4]}}', "target B: pose"),
        ("[1, 2]", "expected a JSON object, got a list"),
        ("{", "malformed JSON"),
    ],
)
def test_a_bad_target_record_is_refused_naming_it(tmp_path, text, message):
    from bimanual.targets import resolve_targets

    path = tmp_path / "targets.json"
    path.write_text(text)
    with pytest.raises(InputError, match=f"targets.json: .*{re.escape(message)}"):
        resolve_targets(path)


def test_motions_are_detected_against_the_given_set(lab, tmp_path):
    (tmp_path / "S1").mkdir()
    trial = write_pose_trial(tmp_path / "S1" / "a.csv", START, GOAL)
    pose = bm.experiment.read_trial(trial).pose
    assert detect_motion(pose, targets=lab).motion == "A-B"
    assert detect_motion(pose).motion is None  # 5.4 cm from target 1: no shipped motion
    session = load_session(tmp_path, targets=lab)
    assert [t.motion for t in session] == ["A-B"] and session.targets.source == str(lab)
    result = bm.experiment.analyze(session)
    assert result.motions == ["A-B"]
    assert result.summary()["options"]["targets"]["targets"]["B"] == list(GOAL)


BAD_TARGETS = {
    "one": (
        "[targets.A]\npose = [0.0, 0.4, 0.0]\n",
        "1 target(s); a motion needs two targets at least",
    ),
    "duplicate": (
        "[targets.A]\npose = [0.0, 0.4, 0.0]\n[targets.B]\npose = [0.0, 0.4, 0.5]\n",
        "targets A and B share the position (0, 0.4); motion detection needs distinct positions",
    ),
}


@pytest.mark.parametrize(
    ("command", "kind"),
    [
        ("solve", "one"),
        ("simulate-trials", "duplicate"),
        ("analyze", "one"),
        ("analyze", "duplicate"),
        ("predict", "one"),
        ("identify", "duplicate"),
    ],
)
def test_a_bad_targets_option_exits_2_before_any_work(tmp_path, command, kind):
    text, message = BAD_TARGETS[kind]
    path = tmp_path / "targets.toml"
    path.write_text(text)
    first = {"analyze": [tmp_path], "predict": ["t.csv"], "identify": ["t.csv"]}.get(
        command, ["A-B"]
    )
    out = tmp_path / "out"
    result = run_subprocess(command, *first, "--targets", path, "--out", out)
    assert result.returncode == 2, result.stderr
    assert result.stderr.strip().splitlines() == [f"bimanual: error: {path}: {message}"]
    assert not out.exists()


def test_simulate_trials_and_analyze_with_own_targets(lab, tmp_path):
    """A prediction between the lab's targets, and its trials detected against them."""
    sim = tmp_path / "sim" / "S1"
    result = run_subprocess(
        *("simulate-trials", "A-B", "--targets", lab, "--trials", "1", "--nodes", "20"),
        *("--no-compile", "--kinematics", "pose", "--out", sim),
    )
    assert result.returncode == 0, result.stderr
    first = np.loadtxt(sim / "trial_001.csv", delimiter=",", skiprows=1, max_rows=1)
    np.testing.assert_allclose(first[1:4], START, atol=1e-3)  # t, x, y, phi: starts at A
    out = tmp_path / "analysis"
    result = run_subprocess("analyze", sim.parent, "--targets", lab, "--out", out)
    assert result.returncode == 0, result.stderr
    assert json.loads((out / "summary.json").read_text())["motions"] == ["A-B"]
    shipped = load_session(sim.parent)  # against targets 1-4: A is 5.4 cm from target 1
    assert len(shipped) == 0 and shipped.rejected[0]["reason"] == "unmatched"
    # predict names the motion between the lab's targets too, and records the set
    trial = sim / "trial_001.csv"
    args = ["predict", trial, "--motion", "A-B", "--nodes", "20", "--no-compile"]
    result = run_subprocess(*args, "--targets", lab, "--out", tmp_path / "p")
    assert result.returncode == 0, result.stderr
    analysis = json.loads((tmp_path / "p" / "fit.json").read_text())["analysis"]
    assert analysis["targets"]["targets"]["B"] == list(GOAL) and analysis["cutoff_hz"] == 7.5
    refused = run_subprocess(*args, "--out", tmp_path / "q")  # A-B is not of the shipped set
    assert refused.returncode == 2 and "between two of the targets 1, 2, 3, 4" in refused.stderr
    assert not (tmp_path / "q").exists()


def test_a_sweep_spec_names_its_target_set_relative_to_itself(lab, tmp_path, monkeypatch):
    from bimanual.sweeps import worker

    (tmp_path / "spec.toml").write_text(f'targets = "{lab.name}"\n[grid]\nmotion = ["all"]\n')
    spec = bm.SweepSpec.from_toml(tmp_path / "spec.toml")
    assert spec.motions == ("A-B", "B-A")
    cases = spec.cases(["default"], 0.85, 1.0)
    assert {case.duration for case in cases} == {0.9}  # the set's duration_s
    (tmp_path / "bad.toml").write_text(f'targets = "{lab.name}"\n[grid]\nmotion = ["1-3"]\n')
    with pytest.raises(InputError, match="motion '1-3' is not START-GOAL between targets A, B"):
        bm.SweepSpec.from_toml(tmp_path / "bad.toml")
    seen = {}

    class Model:  # the worker's task, caught before any solve
        def call(self, name, system, task, **options):
            seen["task"] = task

    monkeypatch.setattr("bimanual.models.model_of", lambda system: Model())
    settings = {**spec.settings(), "compile": False}
    worker.solve_case(None, cases[0], json.loads(json.dumps(settings)))
    assert seen["task"].start == START and seen["task"].goal == GOAL


def test_analyze_manifest_subject_wins_over_the_folder(tmp_path):
    folder = tmp_path / "session" / "S3"
    folder.mkdir(parents=True)
    write_pose_trial(folder / "a.csv", (0.0, 0.35, 0.0), (0.10, 0.45, 0.0))
    write_pose_trial(folder / "b.csv", (0.0, 0.35, 0.0), (0.10, 0.45, 0.0))
    manifest = tmp_path / "manifest.csv"
    manifest.write_text("file,subject\nsession/S3/a.csv,P07\n")
    out = tmp_path / "out"
    result = run_subprocess("analyze", tmp_path / "session", "--manifest", manifest, "--out", out)
    assert result.returncode == 0, result.stderr
    rows = json.loads((out / "trials.json").read_text())
    assert {row["file"].rsplit("/", 1)[-1]: row["subject"] for row in rows} == {
        "a.csv": "P07",  # the manifest's
        "b.csv": "S3",  # not listed: its folder's
    }
