"""A subject's arm URDFs, written without yourdfpy, are the files yourdfpy writes.

Oracle: yourdfpy itself (`write_urdf` of `arm_robot`, which validates the robot, writes it with
lxml and reads it back), byte for byte, for subjects of both sexes and far-apart statures.
"""

from __future__ import annotations

import pytest

import bimanual as bm
from bimanual.errors import ModelError
from bimanual.urdf_writer import arm_robot, write_arm_urdf, write_arm_urdfs, write_urdf

SUBJECTS = [
    bm.Subject(name="short", height_m=1.52, mass_kg=48.0, sex="female"),
    bm.Subject(name="other", height_m=1.62, mass_kg=58.0, sex="female"),
    bm.Subject(name="tall", height_m=1.98, mass_kg=104.0, palm_offset_m=0.02),
]


@pytest.mark.parametrize("subject", SUBJECTS, ids=lambda s: s.name)
def test_arm_files_are_byte_for_byte_those_of_yourdfpy(subject, tmp_path):
    written = write_arm_urdfs(subject, tmp_path / "direct")
    for side, path in written.items():
        comment = path.read_text().splitlines()[1][len("<!-- ") : -len(" -->")]
        oracle = write_urdf(arm_robot(subject, side), tmp_path / f"{side}.urdf", comment)
        assert path.read_bytes() == oracle.read_bytes()


def test_a_file_that_does_not_read_back_is_a_model_error(tmp_path, monkeypatch):
    from bimanual import urdf_writer

    monkeypatch.setattr(urdf_writer, "_with_comment", lambda path, _: path.write_text("<robot"))
    with pytest.raises(ModelError, match="does not read back"):
        write_arm_urdf(SUBJECTS[0], "left", tmp_path / "left.urdf")
