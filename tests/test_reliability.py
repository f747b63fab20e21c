"""The reliability floor beyond exit codes: no result lost, no input read as something else.

Each test reproduces one defect a hostile user found (issue 22) and checks the answer against
what the files hold: the earlier result byte for byte, the trial that was named, the rows the
user wrote.
"""

from __future__ import annotations

import json
import shutil
import threading
from pathlib import Path

import numpy as np
import pytest

from bimanual.errors import InputError
from bimanual.experiment import analyze, load_session, load_trials
from bimanual.output import MARKER, check_output_dir, holds_success, replace_dir

SOLVE = ["solve", "1-3", "--nodes", "10", "--no-compile", "--no-figures"]


def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def test_a_failed_solve_never_replaces_a_solved_result(tmp_path, cli):
    out = tmp_path / "r"
    assert cli(*SOLVE, "--out", out).returncode == 0
    before = _files(out)
    # a torque bound far below what holding the handle takes: IPOPT ends infeasible
    failed = cli(*SOLVE, "--torque-limit", "0.01", "--out", out)
    assert failed.returncode == 3, failed.stderr
    assert _files(out) == before
    beside = tmp_path / "r.failed"
    assert f"this run's files are in {beside}/" in failed.stderr
    assert json.loads((beside / "summary.json").read_text())["status"] != "solved"
    assert not holds_success(beside) and holds_success(out)
    # a solved run replaces the solved result, as before
    assert cli(*SOLVE, "--duration", "1.2", "--out", out).returncode == 0
    assert json.loads((out / "summary.json").read_text())["task"]["duration"] == 1.2


def test_a_failed_analysis_never_replaces_a_good_one(tmp_path, cli, trials_source):
    out = tmp_path / "analysis"
    assert cli("analyze", trials_source, "--out", out).returncode == 0
    before = _files(out)
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "trial.csv").write_text("t,x,y,phi\n0,0,0,0\n")  # too short to analyse
    failed = cli("analyze", bad, "--out", out)
    assert failed.returncode == 2
    assert _files(out) == before
    assert (tmp_path / "analysis.failed" / "summary.json").is_file()


def test_two_runs_swapping_one_folder_at_once_leave_one_whole_result(tmp_path):
    """Both runs finish at the same instant; each replaces the folder whole, one after the other
    (the lock on the parent), so the folder holds exactly one run's files and no leftovers."""
    out = tmp_path / "r"
    barrier = threading.Barrier(2)
    errors = []

    def run(label: str) -> None:
        try:
            with replace_dir(out) as folder:
                for k in range(20):
                    (folder / f"row{k}.txt").write_text(label)
                barrier.wait()
        except BaseException as error:  # noqa: BLE001 - reported below
            errors.append(error)

    threads = [threading.Thread(target=run, args=(label,)) for label in "ab"]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert errors == []
    labels = {p.read_text() for p in out.glob("row*.txt")}
    assert len(labels) == 1 and len(list(out.glob("row*.txt"))) == 20
    assert (out / MARKER).is_file()
    assert [p.name for p in tmp_path.iterdir()] == ["r"]


def test_an_output_under_a_folder_no_one_can_write_is_refused_before_the_work():
    """/proc refuses a new folder to every user, root included: the check tries, it does not
    read permission bits."""
    with pytest.raises(InputError, match="cannot be created"):
        check_output_dir("/proc/bimanual-test/out")


def test_a_file_name_is_taken_literally_before_it_is_a_pattern(tmp_path, trials_source):
    """``run[1].csv`` is that file, not the pattern that matches ``run1.csv``."""
    trials = sorted(Path(trials_source).glob("trial_*.csv"))
    shutil.copy(trials[0], tmp_path / "run[1].csv")
    shutil.copy(trials[1], tmp_path / "run1.csv")
    read = load_trials(tmp_path / "run[1].csv")
    assert [Path(t.file).name for t in read] == ["run[1].csv"]
    original = load_trials(trials[0])[0]
    np.testing.assert_array_equal(read[0].pose, original.pose)
    # a pattern still matches when no file has that name
    assert [Path(t.file).name for t in load_trials(tmp_path / "run?.csv")] == ["run1.csv"]


def test_a_byte_order_mark_and_upper_case_names_are_read(tmp_path, trials_source):
    """A spreadsheet's UTF-8 BOM is skipped; ``TRIAL.CSV`` counts as a trial file; a broken
    link is listed as rejected, by name."""
    trial = sorted(Path(trials_source).glob("trial_*.csv"))[0]
    folder = tmp_path / "S1"
    folder.mkdir()
    (folder / "TRIAL.CSV").write_bytes(b"\xef\xbb\xbf" + trial.read_bytes())
    (folder / "gone.csv").symlink_to(tmp_path / "nowhere.csv")
    session = load_session(folder, subject_from="folder")
    assert [Path(t.file).name for t in session] == ["TRIAL.CSV"]
    np.testing.assert_array_equal(session[0].pose, load_trials(trial)[0].pose)
    rejected = {Path(r["file"]).name: r["error"] for r in session.rejected}
    assert "broken link" in rejected["gone.csv"]


def test_a_label_the_poses_contradict_is_rejected(tmp_path, trials_source):
    """A manifest that calls 1->3 recordings 2->4 is checked against where they start and end."""
    folder = tmp_path / "S1"
    shutil.copytree(trials_source, folder)
    names = sorted(p.name for p in folder.glob("trial_*.csv"))
    manifest = "file,motion\n" + "".join(f"{name},2-4\n" for name in names[:2])
    manifest += "".join(f"{name},1-3\n" for name in names[2:])
    (folder / "manifest.csv").write_text(manifest)
    session = load_session(folder)
    assert sorted(Path(t.file).name for t in session) == names[2:]
    mismatched = [r for r in session.rejected if r["reason"] == "motion mismatch"]
    assert sorted(Path(r["file"]).name for r in mismatched) == names[:2]
    assert "labelled 2-4" in mismatched[0]["error"] and "1-3" in mismatched[0]["error"]


def test_a_cutoff_above_the_nyquist_frequency_names_the_rate(trials_source):
    trials = load_trials(*sorted(Path(trials_source).glob("trial_*.csv")))
    rate = trials[0].rate_hz
    from bimanual.experiment import AnalysisOptions

    result = analyze(trials, options=AnalysisOptions(cutoff_hz=rate))
    assert not result.trials
    assert f"Nyquist frequency {rate / 2:g} Hz" in result.rejected[0]["error"]


@pytest.mark.parametrize("delay_s", [0.0, 0.4, 0.9, 1.6])
def test_ctrl_c_at_any_moment_is_one_line_and_exit_130(tmp_path, delay_s):
    """Ctrl-C while the command imports, builds or solves: exit 130, one line, no traceback,
    no hang (a Ctrl-C in the first second deadlocked two importing threads; one inside
    CasADi's C code came out as a SystemError traceback)."""
    import signal
    import subprocess
    import sys
    import time

    args = ["solve", "1-3", "--nodes", "1000", "--no-compile", "--out", str(tmp_path / "r")]
    process = subprocess.Popen(
        [sys.executable, "-m", "bimanual.cli", *args], stderr=subprocess.PIPE, text=True
    )
    assert process.stderr.readline().startswith("solving")
    time.sleep(delay_s)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=120)
    # 130, or (rarely, a Ctrl-C in the first second) the process ends by SIGINT after its one
    # line, which a shell reports as 130 too
    assert process.returncode in (130, -signal.SIGINT), stderr
    assert "Traceback" not in stderr and "Exception ignored" not in stderr, stderr
    assert stderr.strip().splitlines()[-1].startswith("bimanual: interrupted")
    assert not (tmp_path / "r").exists() and list(tmp_path.glob(".*")) == []
