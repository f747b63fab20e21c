"""The sample session shipped with the package (bimanual/data/sessions/S3) and
``bimanual sample-data``: the README's and tutorial 6's data paths exist. The oracle is the
session's own ``truth.json`` (what simulate-trials drew for each trial)."""

from __future__ import annotations

import json

from cli_helpers import run_subprocess

import bimanual as bm
from bimanual.resources import session_path

SHIPPED_LIMIT_BYTES = 1_000_000


def test_the_sample_session_is_small_and_inside_the_package():
    folder = session_path("S3")
    assert folder.is_relative_to(session_path().parents[1])  # bimanual/data/sessions/S3
    names = sorted(p.name for p in folder.iterdir())
    assert names == [
        "left_arm.urdf",
        "markers.toml",
        "right_arm.urdf",
        "system.json",
        "trial_001.csv",
        "trial_002.csv",
        "trial_003.csv",
        "trial_004.c3d",
        "truth.json",
    ]
    assert sum(p.stat().st_size for p in folder.iterdir()) < SHIPPED_LIMIT_BYTES


def test_sample_data_copies_the_session_that_readme_and_tutorial_6_read(tmp_path):
    result = run_subprocess("sample-data", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    data = tmp_path / "data"
    assert (data / "S3" / "system.json").is_file()  # tutorial 6's --system data/S3/system.json
    truth = json.loads((data / "S3" / "truth.json").read_text())
    trials = bm.experiment.load_trials(str(data / "S3" / "*.csv"), strict=True)  # the README's
    assert [t.name for t in trials] == [f"trial_00{k}.csv" for k in (1, 2, 3)]
    session = bm.experiment.load_session(data)  # the C3D read with the markers.toml beside it
    assert sorted(t.name for t in session) == sorted(item["file"] for item in truth["trials"])
    assert {t.motion for t in session} == {truth["motion"]} and session.rejected == []
    result = bm.experiment.analyze(session)
    drawn = {item["file"]: item for item in truth["trials"]}
    for row in result.table:  # onset and offset at 5 % of peak speed, inside the true movement
        true = drawn[row["trial"]]
        assert true["movement_onset_s"] < row["onset_s"] < row["offset_s"]
        assert row["offset_s"] < true["movement_offset_s"]
        assert row["duration_s"] > 0.8 * true["duration_s"]
    again = run_subprocess("sample-data", cwd=tmp_path)  # a copy of its own is replaced
    assert again.returncode == 0, again.stderr
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("x")
    refused = run_subprocess("sample-data", "--out", "mine", cwd=tmp_path)
    assert refused.returncode == 2 and "not written by bimanual" in refused.stderr
