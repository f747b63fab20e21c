"""Model against recording: predict a trial from its boundary state, and the fit measures.

Oracles: a recorded minimum-jerk movement (written here in closed form) predicted on massless
gantries, where minimum torque change is minimum jerk: by Bellman's principle its stretch from
onset to offset is the minimum-jerk solution with that stretch's end states, so the prediction must
lie on the recording (up to the filter); and a grip written as ``f0 + k |v|``, whose correlation
with the speed is positive by construction.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from gantry import write_gantry_system

import bimanual as bm
from bimanual.errors import InfeasibleProblemError, InputError
from bimanual.experiment import TrialError, analyze, load_trials
from bimanual.targets import shipped_targets

RATE = 200.0
START, GOAL = np.array([-0.10, 0.45]), np.array([0.10, 0.50])


def write_trial(
    path, duration=1.0, rest=0.4, fint=None, moving_at_start=False, grip_gain=0.0, seed=0
):
    """A pose trial: rest, a minimum-jerk movement, rest; sensor columns when ``fint`` is given
    (``fint + grip_gain * speed``, shared equally, weight on the palms)."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 2 * rest + duration, 1 / RATE)
    s = np.clip((t - rest) / duration, 0, 1)
    if moving_at_start:
        s = np.clip((t + 0.3) / duration, 0, 1)
    shape = 10 * s**3 - 15 * s**4 + 6 * s**5
    rate = (30 * s**2 - 60 * s**3 + 30 * s**4) / duration
    xy = START + np.outer(shape, GOAL - START)
    speed = rate * np.linalg.norm(GOAL - START)
    columns = {"t": t, "x": xy[:, 0], "y": xy[:, 1], "phi": 1e-5 * rng.standard_normal(t.size)}
    if fint is not None:
        squeeze = fint + grip_gain * speed
        zero = np.zeros_like(t)
        for side in ("l", "r"):
            values = [squeeze / 2, zero, zero + 0.85 * 9.81 / 2, zero, zero, zero]
            for name, value in zip(("f_x", "f_y", "f_z", "m_x", "m_y", "m_z"), values):
                columns[f"{name[0]}{side}{name[1:]}"] = value
    header = list(columns)
    np.savetxt(
        path,
        np.column_stack([columns[c] for c in header]),
        delimiter=",",
        header=",".join(header),
        comments="",
        fmt="%.12g",
    )
    return path


@pytest.fixture(scope="module")
def gantries(tmp_path_factory):
    folder = tmp_path_factory.mktemp("gantries")
    return folder / "system.json", bm.BimanualSystem.from_json(write_gantry_system(folder))


def test_a_minimum_jerk_recording_is_predicted_on_massless_gantries(gantries, tmp_path):
    _, system = gantries
    files = [
        write_trial(tmp_path / f"t{k}.csv", duration=d, fint=12.0, grip_gain=30.0, seed=k)
        for k, d in enumerate((1.0, 0.9, 1.1))
    ]
    result = analyze(load_trials(*files))
    trial = result.trials[0]
    task = bm.Task.from_trial(trial)
    assert task.duration == pytest.approx(trial.offset - trial.onset)
    assert task.start_velocity[0] > 0 and task.start_acceleration[0] > 0  # caught moving
    fit = bm.predict_trial(
        system, trial, fint=(12.0, 12.0), group=result.trials, nodes=40, compile=False
    )
    assert fit.solution.status == "solved", fit.solution.message
    m = fit.metrics
    assert m["path_rmse_m"] < 2e-4
    assert m["vaf"]["x"] > 0.999 and m["vaf"]["y"] > 0.999
    assert abs(m["peak_speed_error"]) < 0.01 and abs(m["peak_time_error_s"]) <= 0.01
    # the recorded grip rises with speed; the model's (fixed squeeze at both ends) does not
    assert m["fint_speed_correlation"]["trial"] > 0.9
    model = m["fint_speed_correlation"]["model"]
    assert model is None or model < 0.5  # near zero or negative
    assert m["fint_range_ratio"] < 0.2
    assert set(m["relative_to_sd"]) >= {"path_rmse", "velocity_rmse", "peak_speed_error"}
    # eq. 2 on the trial: 0 at onset, 1 at offset
    amplitude = trial.normalized_amplitude["x"]
    assert amplitude[0] == pytest.approx(0.0, abs=1e-12)
    assert amplitude[-1] == pytest.approx(1.0, abs=1e-12)
    out = bm.save(fit, tmp_path / "fit")  # the files and the figures
    saved = json.loads((out / "fit.json").read_text())
    for key in (
        "trial",
        "cost",
        "path_rmse_m",
        "velocity_rmse_mps",
        "vaf",
        "peak_speed_error",
        "peak_time_error_s",
        "fint_rmse_N",
        "fint_range_ratio",
        "fint_speed_correlation",
    ):
        assert key in saved
    assert {"x", "y", "overall"} <= set(saved["velocity_rmse_mps"])
    for name in ("solution.csv", "summary.json", "system.json", "fit.png", "left_arm.urdf"):
        assert (out / name).is_file()


def test_recordings_without_a_measurable_boundary_state_are_refused(gantries, tmp_path):
    _, system = gantries
    moving = analyze(load_trials(write_trial(tmp_path / "m.csv", moving_at_start=True)))
    with pytest.raises(TrialError, match="m.csv.*first sample"):
        bm.predict_trial(system, moving.trials[0], fint=(10, 10))
    plain = analyze(load_trials(write_trial(tmp_path / "p.csv")))
    with pytest.raises(InputError, match="p.csv.*no force columns"):
        bm.Task.from_trial(plain.trials[0], fint="measured")
    weak = analyze(load_trials(write_trial(tmp_path / "w.csv", fint=2.0)))
    with pytest.raises(InfeasibleProblemError, match="w.csv.*friction.*sample"):
        bm.predict_trial(system, weak.trials[0])


def run(*args):
    return subprocess.run(
        [sys.executable, "-m", "bimanual.cli", *args], capture_output=True, text=True, timeout=600
    )


def test_cli_predict_picks_a_trial_at_random_and_records_it(gantries, tmp_path):
    system_file, _ = gantries
    files = [
        str(write_trial(tmp_path / f"t{k}.csv", duration=1 + 0.05 * k, fint=12.0, seed=k))
        for k in range(3)
    ]
    out = tmp_path / "out"
    result = run(
        "predict",
        *files,
        "--pick",
        "random",
        "--seed",
        "3",
        "--system",
        str(system_file),
        "--fint",
        "12,12",
        "--nodes",
        "30",
        "--no-compile",
        "--cutoff",
        "5",
        "--out",
        str(out),
    )
    assert result.returncode == 0, result.stderr
    fit = json.loads((out / "fit.json").read_text())
    picked = fit["picked"]
    expected = int(np.random.default_rng(3).integers(3))
    assert picked["method"] == "random" and picked["index"] == expected
    assert fit["trial"] == files[expected] and fit["trials_in_group"] == 3
    # the boundary state was measured on the recording filtered at 5 Hz, and the file says so
    assert fit["analysis"]["cutoff_hz"] == 5.0
    assert fit["analysis"]["targets"] == shipped_targets().to_json()
    at_5_hz = analyze(load_trials(files[expected]), cutoff_hz=5.0).trials[0]
    start = bm.Task.from_trial(at_5_hz, fint=(12.0, 12.0)).start_acceleration
    assert np.allclose(fit["task"]["start_acceleration"], start, atol=1e-9)
    at_paper = analyze(load_trials(files[expected])).trials[0]
    paper_start = bm.Task.from_trial(at_paper, fint=(12.0, 12.0)).start_acceleration
    assert not np.allclose(paper_start, start, atol=1e-6)
    assert (out / "system.json").is_file() and (out / "solution.csv").is_file()


def test_cli_bad_trials_exit_2_or_3_naming_the_file(gantries, tmp_path):
    system_file, _ = gantries
    moving = write_trial(tmp_path / "moving.csv", moving_at_start=True)
    plain = write_trial(tmp_path / "plain.csv")
    weak = write_trial(tmp_path / "weak.csv", fint=2.0)
    common = ["--system", str(system_file), "--nodes", "20", "--no-compile"]
    result = run("predict", str(moving), "--fint", "10,10", "--out", str(tmp_path / "a"), *common)
    assert result.returncode == 2 and "moving.csv" in result.stderr
    assert "first sample" in result.stderr and "Traceback" not in result.stderr
    result = run("predict", str(plain), "--fint", "measured", "--out", str(tmp_path / "b"), *common)
    assert result.returncode == 2 and "plain.csv" in result.stderr
    assert "force columns" in result.stderr
    result = run("predict", str(weak), "--out", str(tmp_path / "c"), *common)
    assert result.returncode == 3 and "weak.csv" in result.stderr
    assert "friction" in result.stderr and "sample" in result.stderr
    result = run(
        "identify",
        str(plain),
        "--terms",
        "torque_change,min_jerk",
        "--out",
        str(tmp_path / "d"),
        *common,
    )
    assert result.returncode == 2 and "at least 2 trials" in result.stderr
