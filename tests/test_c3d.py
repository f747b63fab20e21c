"""C3D trials (bimanual.experiment.c3d): a C3D and its CSV twin give the same analysis.

The oracle is the analysis of the trial CSV; the C3D twin is written by ezc3d in
`c3d_twin` (markers at ``P -+ (w/2) e_x(phi)``, in mm or m; the sensor columns as analog
channels at five times the point rate), without the package's reader.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from c3d_twin import FORCES_TEXT, MAP_TEXT, write_c3d_twin, write_pose_trial
from cli_helpers import run_subprocess

from bimanual.errors import InputError
from bimanual.experiment import analyze, load_trials, read_marker_map

START, GOAL = (0.0, 0.35, 0.0), (0.10, 0.45, 0.0)  # targets 1 and 3 of models/targets.toml


@pytest.fixture
def twin(tmp_path):
    """A pose trial CSV of 1-3, bowed by 1 cm, and the marker map of its C3D twins."""
    folder = tmp_path / "S9"
    folder.mkdir()
    csv_path = write_pose_trial(folder / "trial.csv", START, GOAL, bow=0.01)
    (tmp_path / "map.toml").write_text(MAP_TEXT + FORCES_TEXT)
    return csv_path, tmp_path / "map.toml"


@pytest.mark.parametrize(("unit", "moment_unit", "width"), [("mm", "Nmm", 0.30), ("m", "Nm", 0.24)])
def test_a_c3d_twin_gives_the_analysis_of_its_csv(twin, unit, moment_unit, width):
    csv_path, map_path = twin
    c3d_path = write_c3d_twin(
        csv_path, csv_path.with_suffix(".c3d"), unit=unit, moment_unit=moment_unit, width=width
    )
    expected = analyze(load_trials(csv_path, strict=True), motion="1-3").trials[0]
    got = analyze(load_trials(c3d_path, strict=True, markers=map_path), motion="1-3").trials[0]
    assert expected.radius_of_curvature is not None  # the bowed path has a radius to compare
    # C3D stores float32: 1e-7 of a coordinate of some 500 mm (or 0.5 m)
    assert got.onset == pytest.approx(expected.onset, abs=1e-6)
    assert got.offset == pytest.approx(expected.offset, abs=1e-6)
    assert got.radius_of_curvature == pytest.approx(expected.radius_of_curvature, rel=1e-5)
    assert got.path_deviation_max == pytest.approx(expected.path_deviation_max, abs=1e-7)
    assert got.fint_peak == pytest.approx(expected.fint_peak, rel=1e-6)
    np.testing.assert_allclose(got.normalized_path, expected.normalized_path, atol=1e-6)
    for key, values in expected.normalized_forces.items():
        np.testing.assert_allclose(got.normalized_forces[key], values, atol=1e-5, err_msg=key)


def test_the_heading_is_the_direction_from_the_left_to_the_right_marker(twin):
    """phi = atan2 of right - left: a handle turned by +0.3 rad reads +0.3 rad."""
    csv_path, map_path = twin
    turned = write_pose_trial(csv_path.parent / "turned.csv", (0.0, 0.35, 0.3), (0.1, 0.45, 0.3))
    c3d = write_c3d_twin(turned, turned.with_suffix(".c3d"), forces=False)
    pose_only = map_path.with_name("pose.toml")
    pose_only.write_text(MAP_TEXT)
    trial = load_trials(c3d, strict=True, markers=pose_only)[0]
    np.testing.assert_allclose(trial.pose[0], [0.0, 0.35, 0.3], atol=1e-6)
    np.testing.assert_allclose(trial.pose[-1], [0.1, 0.45, 0.3], atol=1e-6)
    assert trial.sensors is None and trial.t[1] == pytest.approx(1 / 200)


def test_analyze_reads_c3d_files_with_the_map_and_beside_their_csv(twin):
    """As a user runs it: the CSV and its C3D twin in one session give the same rows."""
    csv_path, map_path = twin
    write_c3d_twin(csv_path, csv_path.with_suffix(".c3d"), unit="mm", moment_unit="Nmm")
    out = csv_path.parent.parent / "out"
    result = run_subprocess("analyze", csv_path.parent, "--markers", map_path, "--out", out)
    assert result.returncode == 0, result.stderr
    rows = {row["file"]: row for row in json.loads((out / "trials.json").read_text())}
    by_name = {Path(name).suffix: row for name, row in rows.items()}
    assert set(by_name) == {".csv", ".c3d"}
    for key in ("onset_s", "offset_s", "duration_s", "radius_of_curvature_m", "fint_peak_N"):
        assert by_name[".c3d"][key] == pytest.approx(by_name[".csv"][key], rel=1e-5), key
    assert by_name[".c3d"]["motion"] == by_name[".csv"]["motion"] == "1-3"  # both detected


def _one_error_line(result) -> str:
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    return result.stderr.strip().splitlines()[-1]


def test_a_c3d_without_the_named_markers_exits_2_naming_them(twin, tmp_path):
    csv_path, map_path = twin
    bare = write_c3d_twin(csv_path, tmp_path / "bare.c3d", labels=("LHAND", "RHAND"))
    out = tmp_path / "out"
    result = run_subprocess("analyze", bare, "--markers", map_path, "--out", out)
    assert _one_error_line(result).startswith(f"bimanual: error: {bare}")
    assert f"{bare}: no marker 'LPALM', 'RPALM'" in result.stderr
    assert "its markers: LHAND, RHAND" in result.stderr
    assert json.loads((out / "summary.json").read_text())["trials"] == 0  # the whole summary


def test_a_map_naming_missing_analog_channels_exits_2_naming_them(twin, tmp_path):
    csv_path, _ = twin
    wrong = tmp_path / "wrong.toml"
    wrong.write_text(MAP_TEXT + FORCES_TEXT.replace('"CH_FL_X"', '"Fx1"'))
    c3d = write_c3d_twin(csv_path, tmp_path / "good.c3d")
    result = run_subprocess("analyze", c3d, "--markers", wrong, "--out", tmp_path / "out")
    _one_error_line(result)
    assert f"{c3d}: no analog channel Fx1 (fl_x)" in result.stderr


@pytest.mark.parametrize("case", ["not TOML", "no [pose]", "no map"])
def test_a_bad_map_or_none_exits_2_in_one_line_before_any_work(twin, tmp_path, case):
    csv_path, _ = twin
    c3d = write_c3d_twin(csv_path, tmp_path / "good.c3d")
    bad = tmp_path / "map.toml"
    if case == "not TOML":
        bad.write_text("[pose\nleft = 1\n")
        args, words = ["--markers", bad], f"{bad}: malformed TOML"
    elif case == "no [pose]":
        bad.write_text('[forces]\nfl_x = "LPALM"\n')
        args, words = ["--markers", bad], f"{bad}: needs a table [pose]"
    else:
        args, words = [], f"{c3d}: a C3D file needs a marker map (--markers MAP.toml"
    result = run_subprocess("analyze", c3d, *args, "--out", tmp_path / "never")
    assert words in _one_error_line(result)
    assert len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "never").exists()


def test_a_map_needs_pose_markers_and_all_twelve_channels_or_none(tmp_path):
    path = tmp_path / "map.toml"
    path.write_text('[pose]\nleft = "L"\n')
    with pytest.raises(InputError, match=r"map.toml: \[pose\] needs right = the name of a"):
        read_marker_map(path)
    path.write_text('title = "x"\n')
    with pytest.raises(InputError, match="unknown key"):
        read_marker_map(path)
    path.write_text('[forces]\nfl_x = "a"\n')
    with pytest.raises(InputError, match=r"needs a table \[pose\]"):
        read_marker_map(path)
    path.write_text(MAP_TEXT + '[forces]\nfl_x = "a"\n')
    with pytest.raises(InputError, match=r"\[forces\] lacks fl_y, fl_z"):
        read_marker_map(path)
    path.write_text(MAP_TEXT + FORCES_TEXT)
    assert read_marker_map(path).forces["mr_z"] == "CH_MR_Z"


def test_a_marker_map_beside_the_c3d_files_is_used_when_none_is_given(twin):
    csv_path, map_path = twin
    c3d = write_c3d_twin(csv_path, csv_path.with_suffix(".c3d"))
    (csv_path.parent / "markers.toml").write_text(map_path.read_text())
    trial = load_trials(c3d, strict=True)[0]
    assert trial.sensors is not None and trial.subject == "S9"


def test_a_marker_gap_is_named_with_its_frame(twin, tmp_path):
    import ezc3d

    csv_path, map_path = twin
    c3d_path = write_c3d_twin(csv_path, tmp_path / "gap.c3d")
    c3d = ezc3d.c3d(str(c3d_path))
    points = c3d["data"]["points"]
    points[:3, 1, 40:43] = np.nan  # RPALM lost for three frames
    c3d["data"]["points"] = points
    c3d.write(str(c3d_path))
    with pytest.raises(InputError, match="marker 'RPALM' is missing in 3 frame.*first at frame 40"):
        load_trials(c3d_path, strict=True, markers=map_path)


def test_a_lab_frame_is_brought_into_the_world_frame(twin, tmp_path):
    """C3D X forward, Y to the subject's left, the shoulders' midpoint at (500, 1200, 0) mm:
    a point (x, y, z) of the world frame is (0.5 + y, 1.2 - x, z) m in the lab's."""
    csv_path, _ = twin
    lab = write_c3d_twin(
        csv_path,
        tmp_path / "lab.c3d",
        to_lab=lambda p: np.column_stack([0.5 + p[:, 1], 1.2 - p[:, 0], p[:, 2]]),
    )
    frame = '[frame]\nright = "-Y"\nforward = "+X"\norigin = [500, 1200, 0]\n'
    (tmp_path / "lab.toml").write_text(MAP_TEXT + FORCES_TEXT + frame)
    expected = load_trials(csv_path, strict=True)[0]
    got = load_trials(lab, strict=True, markers=tmp_path / "lab.toml")[0]
    np.testing.assert_allclose(got.pose, expected.pose, atol=1e-6)
    (tmp_path / "bad.toml").write_text(MAP_TEXT + '[frame]\nright = "+Y"\nforward = "-Y"\n')
    with pytest.raises(InputError, match=r"bad.toml: \[frame\] right and forward name one axis"):
        read_marker_map(tmp_path / "bad.toml")


def test_a_mirrored_lab_frame_is_refused_and_a_y_up_lab_is_read(twin, tmp_path):
    """right = +Y, forward = +X in a Z-up lab is left-handed (right x forward = -Z): it would flip
    phi and the curvature's sign, so it is refused naming the file. The same axes with up = -Z
    (the lab's vertical pointing down its Z axis) are a proper frame and read."""
    (tmp_path / "mirror.toml").write_text(MAP_TEXT + '[frame]\nright = "+Y"\nforward = "+X"\n')
    with pytest.raises(InputError, match=r"mirror.toml: \[frame\] .* left-handed frame"):
        read_marker_map(tmp_path / "mirror.toml")
    text = MAP_TEXT + '[frame]\nright = "+Y"\nforward = "+X"\nup = "-Z"\n'
    (tmp_path / "down.toml").write_text(text)
    frame = read_marker_map(tmp_path / "down.toml")
    assert (frame.right_axis, frame.forward_axis) == ("+Y", "+X")


def test_an_unreadable_c3d_in_a_session_is_rejected_and_the_others_load(twin, tmp_path):
    """A broken link named .c3d beside good trials: listed among the rejected files with its
    reason, as an unreadable CSV is (the session goes on)."""
    from bimanual.experiment import load_session

    csv_path, c3d_path = twin
    folder = tmp_path / "session" / "S1"
    folder.mkdir(parents=True)
    (folder / "good.csv").write_bytes(Path(csv_path).read_bytes())
    (folder / "markers.toml").write_text(MAP_TEXT)
    (folder / "bad.c3d").symlink_to(tmp_path / "nowhere.c3d")
    session = load_session(tmp_path / "session")
    assert len(session) == 1
    rejected = [(Path(r["file"]).name, r["reason"], r["error"]) for r in session.rejected]
    assert [r[:2] for r in rejected] == [("bad.c3d", "unreadable")], rejected
    assert "broken link" in rejected[0][2]
