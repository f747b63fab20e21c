"""Result folders: nothing of the user's is replaced, and a failed write leaves the old result."""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest

from bimanual.errors import InputError
from bimanual.json_text import json_text
from bimanual.output import (
    MARKER,
    check_output_dir,
    check_output_file,
    is_toolkit_dir,
    replace_dir,
    write_files,
    write_text,
)


def _leftovers(folder):
    return sorted(p.name for p in folder.iterdir() if ".partial-" in p.name or ".old-" in p.name)


def test_a_folder_the_toolkit_did_not_write_is_never_replaced(tmp_path):
    thesis = tmp_path / "thesis"
    thesis.mkdir()
    (thesis / "chapter1.tex").write_text("years of work")
    with pytest.raises(InputError, match="not written by bimanual"):
        check_output_dir(thesis)
    with pytest.raises(InputError, match="not written by bimanual"):
        with replace_dir(thesis) as folder:
            (folder / "summary.json").write_text("{}")
    assert (thesis / "chapter1.tex").read_text() == "years of work"
    assert _leftovers(tmp_path) == []


def test_the_working_directory_and_its_parents_are_refused(tmp_path, monkeypatch):
    inner = tmp_path / "a" / "b"
    inner.mkdir(parents=True)
    (tmp_path / "a" / MARKER).write_text("")  # even with the marker
    monkeypatch.chdir(inner)
    for path in (".", "..", str(inner)):
        with pytest.raises(InputError, match="working directory"):
            check_output_dir(path)
    assert inner.is_dir()


def test_existing_files_and_read_only_folders_are_refused(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError, match="existing file"):
        check_output_dir(tmp_path / "file")
    with pytest.raises(InputError, match="is a file"):
        check_output_dir(tmp_path / "file" / "sub")
    with pytest.raises(InputError, match="is a folder"):
        check_output_file(tmp_path)
    with pytest.raises(InputError, match="does not exist"):
        check_output_file(tmp_path / "missing" / "s.json")
    assert check_output_file("-") == "-" and check_output_file(None) is None
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        if os.access(locked, os.W_OK):  # pragma: no cover (running as root)
            pytest.skip("root can write into a read-only folder")
        with pytest.raises(InputError, match="not writable"):
            check_output_dir(locked / "out")
        with pytest.raises(InputError, match="not writable"):
            check_output_file(locked / "s.json")
    finally:
        locked.chmod(0o700)


def test_replace_dir_replaces_a_toolkit_folder_and_marks_it(tmp_path):
    out = tmp_path / "run"
    with replace_dir(out) as folder:
        (folder / "summary.json").write_text('{"n": 1}')
    assert is_toolkit_dir(out) and (out / "summary.json").read_text() == '{"n": 1}'
    with replace_dir(out) as folder:
        (folder / "solution.csv").write_text("t\n")
    assert sorted(p.name for p in out.iterdir()) == [MARKER, "solution.csv"]
    assert _leftovers(tmp_path) == []


@pytest.mark.parametrize("failure", [RuntimeError, KeyboardInterrupt])
def test_a_failure_half_way_leaves_the_earlier_result(tmp_path, failure):
    out = tmp_path / "run"
    with replace_dir(out) as folder:
        (folder / "summary.json").write_text("good")
    with pytest.raises(failure):
        with replace_dir(out) as folder:
            (folder / "summary.json").write_text("half")
            raise failure
    assert (out / "summary.json").read_text() == "good"
    assert _leftovers(tmp_path) == []


def test_leftovers_of_a_killed_run_are_removed(tmp_path):
    dead = 2**22 + 12345  # above the usual pid_max of 4194304: no such process
    stale = tmp_path / f".run.partial-{dead}.abc"
    stale.mkdir()
    (tmp_path / f".run.old-{dead}").mkdir()
    with replace_dir(tmp_path / "run") as folder:
        (folder / "a").write_text("")
    assert _leftovers(tmp_path) == []


def test_write_files_writes_all_or_none(tmp_path):
    write_files(tmp_path / "d", {"a.csv": "1", "b.json": "2"})
    with pytest.raises(TypeError):
        write_files(tmp_path / "d", {"a.csv": "new", "b.json": 3})  # the second cannot be written
    assert (tmp_path / "d" / "a.csv").read_text() == "1"
    assert _leftovers(tmp_path / "d") == []
    write_text(tmp_path / "d" / "a.csv", "3")
    assert (tmp_path / "d" / "a.csv").read_text() == "3"


def test_json_text_writes_null_for_nan_and_plain_numbers_for_numpy():
    data = {"a": math.nan, "b": [np.float32(1.5), np.inf], "c": np.int64(3), "d": np.array([1, 2])}
    text = json_text(data)
    assert "NaN" not in text and "Infinity" not in text
    assert json.loads(text) == {"a": None, "b": [1.5, None], "c": 3, "d": [1, 2]}
