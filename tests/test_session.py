"""Sessions of several subjects and motions: grouping, Table 1, motion detection, bad input,
the manipulandum that was given, and the command line as a user runs it. No solves: trials are
exact circular arcs between targets (radius and sign known by construction)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bimanual.errors import InputError
from bimanual.experiment import (
    Manipulandum,
    analyze,
    detect_motion,
    load_session,
    load_trials,
    read_trial,
)
from bimanual.resources import urdf_path
from bimanual.task import target_pose

RATE = 200.0


def minimum_jerk(s):
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def arc_between(motion: str, radius: float, duration=1.0, rest=0.4, end_offset=(0.0, 0.0)):
    """Poses on the circle of signed ``radius`` (CCW positive: centre left of the chord)
    through the motion's targets, minimum-jerk timing, rest before and after."""
    start, goal = (target_pose(k) for k in motion.split("-"))
    goal = goal + np.r_[end_offset, 0.0]
    chord = goal[:2] - start[:2]
    length = np.linalg.norm(chord)
    left = np.array([-chord[1], chord[0]]) / length
    centre = (start[:2] + goal[:2]) / 2 + math.copysign(
        math.sqrt(radius**2 - length**2 / 4), radius
    ) * left
    a0 = math.atan2(*(start[:2] - centre)[::-1])
    a1 = math.atan2(*(goal[:2] - centre)[::-1])
    sweep = (a1 - a0 + math.pi) % (2 * math.pi) - math.pi  # the minor arc
    t = np.arange(0.0, duration + 2 * rest, 1 / RATE)
    angle = a0 + sweep * minimum_jerk(np.clip((t - rest) / duration, 0, 1))
    r = abs(radius)
    pose = np.column_stack(
        [centre[0] + r * np.cos(angle), centre[1] + r * np.sin(angle), np.zeros_like(t)]
    )
    return t, pose


def write(path: Path, t, pose, kinematics="pose", manipulandum=None, labels=None):
    path.parent.mkdir(parents=True, exist_ok=True)
    if kinematics == "pose":
        columns, header = [t, *pose.T], ["t", "x", "y", "phi"]
    else:
        columns, header = (
            [t, *(manipulandum or Manipulandum()).encoders(pose).T],
            ["t", "q1", "q2", "q3"],
        )
    lines = [",".join(header + list(labels or {}))]
    extra = list((labels or {}).values())
    for row in np.column_stack(columns):
        lines.append(",".join([f"{v:.12g}" for v in row] + extra))
    path.write_text("\n".join(lines) + "\n")
    return path


RADII = {  # the radius each subject's paths bow with, per motion
    "S1": {"2-3": -0.50, "4-1": 0.45},
    "S2": {"2-3": -0.60, "4-1": 0.55, "1-4": -0.70},
}


def make_session(root: Path, trials: int = 2) -> Path:
    for subject, motions in RADII.items():
        for motion, radius in motions.items():
            count = 1 if motion == "1-4" else trials  # a group of one trial
            for k in range(count):
                t, pose = arc_between(motion, radius, duration=0.9 + 0.1 * k)
                write(root / subject / f"{motion}_{k + 1}.csv", t, pose)
    return root


def test_a_session_groups_by_subject_and_motion_and_gives_table1(tmp_path):
    result = analyze(load_session(make_session(tmp_path / "data")))
    assert not result.rejected
    assert result.subjects == ["S1", "S2"]
    assert result.motions == ["2-3", "4-1", "1-4"]  # the paper's Table 1 order first
    # every trial's detected motion is the one it was made for
    for row in result.table:
        assert row["motion"] == row["trial"].split("_")[0]
        assert row["subject"] in RADII
    table1 = {row["motion"]: row for row in result.table1}
    for subject, motions in RADII.items():
        for motion, radius in motions.items():
            cell = table1[motion][subject]
            assert cell["mean"] == pytest.approx(radius, rel=0.01)
    assert table1["1-4"]["S2"]["n"] == 1 and table1["1-4"]["S2"]["sd"] is None
    assert table1["1-4"]["S1"] == {"mean": None, "sd": None, "n": 0}
    assert table1["2-3"]["signs"] == "- -" and table1["2-3"]["signs_agree"]
    assert table1["4-1"]["signs"] == "+ +" and table1["1-4"]["signs"] == ". -"
    # grouped averages: never across motions; one group of one trial has no SD band
    group = result.by_motion[("S2", "1-4")]
    assert group.sd_path is None and group.normalized_velocity["y"][1] is None
    two = result.by_motion[("S1", "2-3")]
    assert len(two.trials) == 2 and two.sd_path is not None
    # durations per group: the two trials last 0.9 and 1.0 s between their 5 % points;
    # for minimum jerk the 5 % points lie at s where 30 s^2 (1-s)^2 = 0.05 * 1.875
    s5 = 0.5 - math.sqrt(0.25 - math.sqrt(0.05 * 1.875 / 30))
    rows = {(r["subject"], r["motion"]): r for r in result.by_motion_table}
    expected = (1 - 2 * s5) * np.array([0.9, 1.0])
    assert rows[("S1", "2-3")]["duration_s_mean"] == pytest.approx(expected.mean(), abs=0.01)
    assert rows[("S1", "2-3")]["duration_s_sd"] == pytest.approx(expected.std(ddof=1), abs=0.01)
    assert rows[("S2", "1-4")]["duration_s_sd"] is None


def test_trials_of_different_motions_are_not_averaged_together(tmp_path):
    root = make_session(tmp_path / "data")
    plain = analyze(load_trials(root / "S1" / "*.csv"))  # a batch, not a session
    with pytest.raises(InputError, match="different significant components"):
        _ = plain.normalized_velocity


def test_motion_detection_has_a_stated_tolerance():
    t, pose = arc_between("2-3", -0.5, end_offset=(0.0, 0.03))
    assert detect_motion(pose).motion == "2-3"
    t, pose = arc_between("2-3", -0.5, end_offset=(0.0, 0.05))
    match = detect_motion(pose)
    assert match.motion is None and "0.050 m from the nearest target 3" in match.reason
    assert detect_motion(pose, tolerance_m=0.06).motion == "2-3"


def test_subject_from_column_and_from_pattern(tmp_path):
    for k, subject in enumerate(("S7", "S8")):
        t, pose = arc_between("4-1", 0.5)
        write(tmp_path / "mixed" / f"{subject}-trial{k}.csv", t, pose, labels={"subject": subject})
    by_column = load_session(tmp_path / "mixed", subject_from="column")
    assert sorted(t.subject for t in by_column) == ["S7", "S8"]
    by_pattern = load_session(tmp_path / "mixed" / "*.csv", subject_from="pattern")
    assert sorted(t.subject for t in by_pattern) == ["S7", "S8"]
    by_folder = load_session(tmp_path / "mixed")
    assert {t.subject for t in by_folder} == {"mixed"}


def test_a_motion_column_wins_over_detection(tmp_path):
    t, pose = arc_between("2-3", -0.5, end_offset=(0.0, 0.08))  # too far for detection
    write(tmp_path / "S1" / "a.csv", t, pose, labels={"motion": "2-3"})
    session = load_session(tmp_path)
    assert [trial.motion for trial in session] == ["2-3"] and not session.rejected


def _write_manipulandum(path: Path, first: float, second: float) -> Path:
    text = urdf_path("manipulandum.urdf").read_text()
    text = text.replace('<origin xyz="0.4 0.0 0.0"', f'<origin xyz="{first} 0.0 0.0"', 1)
    text = text.replace('<origin xyz="0.4 0.0 0.0"', f'<origin xyz="{second} 0.0 0.0"', 1)
    path.write_text(text)
    return path


def test_the_analysis_uses_the_manipulandum_it_was_given(tmp_path):
    other = Manipulandum(_write_manipulandum(tmp_path / "long.urdf", 0.45, 0.55))
    t, pose = arc_between("4-1", 0.5)
    write(tmp_path / "S1" / "a.csv", t, pose, kinematics="encoders", manipulandum=other)
    # the same encoder angles through the shipped 0.4/0.4 m links give another path
    shipped = read_trial(tmp_path / "S1" / "a.csv")
    assert np.abs(shipped.pose[:, :2] - pose[:, :2]).max() > 0.05
    result = analyze(load_session(tmp_path, manipulandum=other))
    trial = result.trials[0]
    assert trial.motion == "4-1"
    assert trial.radius_of_curvature == pytest.approx(0.5, rel=0.01)
    inside = slice(40, -40)  # away from the filter's edge transient
    assert np.abs(trial.pose[inside, :2] - pose[inside, :2]).max() < 1e-4
    out = result.save(tmp_path / "out")
    assert (out / "manipulandum.urdf").read_text() == (tmp_path / "long.urdf").read_text()


def run(*args):
    return subprocess.run(
        [sys.executable, "-m", "bimanual.cli", *map(str, args)], capture_output=True, text=True
    )


def test_analyze_command_on_a_session_with_bad_input(tmp_path):
    root = make_session(tmp_path / "data")
    (root / "S3").mkdir()  # an empty subject folder
    t, pose = arc_between("2-3", -0.5, end_offset=(0.0, 0.09))
    write(root / "S1" / "off_target.csv", t, pose)  # matches no motion
    t, pose = arc_between("4-1", 0.45)
    write(root / "S1" / "day2" / "2-3_1.csv", t, pose)  # the name S1 already has
    (root / "S2" / "garbage.csv").write_bytes(bytes(range(256)) * 4)
    (root / "S2" / "empty.csv").write_text("")
    result = run("analyze", root, "--out", tmp_path / "out")
    assert result.returncode == 0, result.stderr
    assert "Traceback" not in result.stderr + result.stdout
    summary_text = (tmp_path / "out" / "summary.json").read_text()
    summary = json.loads(summary_text, parse_constant=lambda c: pytest.fail(f"{c} in JSON"))
    reasons = {Path(item["file"]).name: item["reason"] for item in summary["rejected"]}
    assert reasons == {
        "S3": "empty folder",
        "off_target.csv": "unmatched",
        "2-3_1.csv": "duplicate",
        "garbage.csv": "unreadable",
        "empty.csv": "unreadable",
    }
    assert [Path(u["file"]).name for u in summary["unmatched"]] == ["off_target.csv"]
    for name in ("off_target.csv", "garbage.csv", "S3"):
        assert name in result.stderr
    assert summary["trials"] == 9 and summary["subjects"] == ["S1", "S2"]
    assert summary["motion_tolerance"]["position_m"] == 0.04
    # the tables, as CSV and JSON, and printed
    header = (tmp_path / "out" / "table1.csv").read_text().splitlines()[0].split(",")
    assert header == [
        "motion",
        "S1_mean_m",
        "S1_sd_m",
        "S1_n",
        "S2_mean_m",
        "S2_sd_m",
        "S2_n",
        "signs",
        "signs_agree",
    ]
    trials_header = (tmp_path / "out" / "trials.csv").read_text().splitlines()[0].split(",")
    assert {"subject", "motion", "radius_of_curvature_m", "fint_peak_N"} <= set(trials_header)
    by_motion = json.loads((tmp_path / "out" / "by_motion.json").read_text())
    assert {(r["subject"], r["motion"]) for r in by_motion} == {
        ("S1", "2-3"),
        ("S1", "4-1"),
        ("S2", "2-3"),
        ("S2", "4-1"),
        ("S2", "1-4"),
    }
    assert "Table 1" in result.stdout and "- - agree" in result.stdout
    # figures per motion, and the index that says which is which
    index = (tmp_path / "out" / "figures" / "index.md").read_text()
    for motion in ("2-3", "4-1", "1-4"):
        for kind in ("paths", "velocity", "forces"):
            assert (tmp_path / "out" / "figures" / f"{kind}-{motion}.png").stat().st_size > 1000
            assert f"{kind}-{motion}.png" in index
    assert len(summary["figures"]) == 9


def test_analyze_exits_2_only_when_nothing_can_be_analysed(tmp_path):
    (tmp_path / "empty").mkdir()
    result = run("analyze", tmp_path / "empty", "--out", tmp_path / "out1")
    assert result.returncode == 2 and "no trial files" in result.stderr
    assert "Traceback" not in result.stderr and len(result.stderr.strip().splitlines()) == 1
    t, pose = arc_between("2-3", -0.5, end_offset=(0.0, 0.09))
    write(tmp_path / "bad" / "S1" / "off.csv", t, pose)
    result = run("analyze", tmp_path / "bad", "--out", tmp_path / "out2")
    assert result.returncode == 2 and "no trial could be analysed" in result.stderr
    assert "Traceback" not in result.stderr
    summary = json.loads((tmp_path / "out2" / "summary.json").read_text())
    assert summary["trials"] == 0 and summary["rejected"][0]["reason"] == "unmatched"
    # a bad option value is one line too
    result = run("analyze", tmp_path / "bad", "--motion", "2-9", "--out", tmp_path / "out3")
    assert result.returncode == 2 and "motion must be START-GOAL" in result.stderr


def test_a_manifest_names_subject_and_motion(tmp_path):
    t, pose = arc_between("2-3", -0.5, end_offset=(0.0, 0.08))  # too far for detection
    write(tmp_path / "raw" / "a.csv", t, pose)
    t, pose = arc_between("4-1", 0.5)
    write(tmp_path / "raw" / "b.csv", t, pose)
    (tmp_path / "manifest.csv").write_text(
        "file,subject,motion\nraw/a.csv,S5,2-3\nraw/b.csv,S6,\nraw/missing.csv,S6,1-4\n"
    )
    session = load_session(tmp_path, subject_from="column")
    labels = {trial.name: (trial.subject, trial.motion) for trial in session}
    assert labels == {"a.csv": ("S5", "2-3"), "b.csv": ("S6", "4-1")}  # b's motion detected
    missing = [r for r in session.rejected if r["reason"] == "missing"]
    assert [Path(r["file"]).name for r in missing] == ["missing.csv"]


def test_analyze_json_to_stdout_is_json_and_a_bad_json_path_is_refused_first(tmp_path, cli):
    """--json -: standard output is the summary alone (the text goes to stderr); a --json path
    in a missing folder exits 2 before the analysis writes anything."""
    root = make_session(tmp_path / "data", trials=1)
    result = cli("analyze", root, "--out", tmp_path / "out", "--json", "-")
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary == json.loads((tmp_path / "out" / "summary.json").read_text())
    assert "trials analysed" in result.stderr
    bad = cli("analyze", root, "--out", tmp_path / "out2", "--json", tmp_path / "no" / "s.json")
    assert bad.returncode == 2 and "--json" in bad.stderr and "does not exist" in bad.stderr
    assert not (tmp_path / "out2").exists()
