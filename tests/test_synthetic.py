"""Synthetic trials that depart from the model (timing skew, bowed path, speed- or
acceleration-dependent grip), each checked against an independent oracle: the analysis
pipeline's least-squares circle, the closed-form peak of a skewed minimum-jerk profile, the
grip law evaluated on the analysed kinematics."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from gantry import write_gantry_system

import bimanual as bm
from bimanual.errors import InputError
from bimanual.experiment import Bend, NoiseModel, analyze, load_trials, simulate_trials

QUIET = NoiseModel(  # the model's prediction, sampled, with a 1e-12 rad encoder
    duration_sd=0,
    amplitude_sd=0,
    endpoint_bias_m=(0, 0),
    endpoint_sd_m=0,
    encoder_resolution_rad=1e-12,
    force_noise_N=0,
    moment_noise_Nm=0,
)


@pytest.fixture(scope="module")
def minimum_jerk_solution(tmp_path_factory):
    """Massless gantries: minimum torque change is minimum jerk (a straight path, the
    profile 30 s^2 (1 - s)^2 of peak at s = 1/2)."""
    folder = tmp_path_factory.mktemp("gantry")
    system = bm.BimanualSystem.from_json(write_gantry_system(folder))
    task = bm.Task(start=(-0.10, 0.45, 0.0), goal=(0.10, 0.45, 0.0), duration=1.0)
    solution = bm.solve(system, task, nodes=30, compile=False)
    assert solution.status == "solved", solution.message
    return solution


def _one_trial(solution, folder, bend, motion=None):
    simulate_trials(solution, folder, trials=1, noise=QUIET, bend=bend)
    truth = json.loads((folder / "truth.json").read_text())["trials"][0]
    return analyze(load_trials(folder / "*.csv", strict=True), motion=motion).trials[0], truth


@pytest.mark.parametrize("radius", [0.5, -0.8])
def test_bowed_path_has_the_requested_signed_radius(minimum_jerk_solution, tmp_path, radius):
    trial, _ = _one_trial(minimum_jerk_solution, tmp_path, Bend(radius_m=radius))
    # least-squares circle over onset..offset of the analysis pipeline, CCW positive
    assert trial.radius_of_curvature == pytest.approx(radius, rel=0.01)
    # independent check of the sign: the curvature (x'y'' - y'x'')/|v|^3 mid-movement
    middle = np.argmax(np.hypot(trial.velocity[:, 0], trial.velocity[:, 1]))
    (vx, vy), (ax, ay) = trial.velocity[middle, :2], trial.acceleration[middle, :2]
    kappa = (vx * ay - vy * ax) / math.hypot(vx, vy) ** 3
    assert kappa == pytest.approx(1 / radius, rel=0.05)


@pytest.mark.parametrize("skew", [0.0, 0.3, -0.3])
def test_skewed_profile_peaks_at_the_closed_form_time(minimum_jerk_solution, tmp_path, skew):
    bend = Bend(skew=skew)
    trial, truth = _one_trial(minimum_jerk_solution, tmp_path, bend)
    # closed form on minimum jerk: alpha = 1/(1+skew), u = (3a-1)/(5a-1), s* = u^(1/alpha)
    alpha = 1 / (1 + skew)
    expected = ((3 * alpha - 1) / (5 * alpha - 1)) ** (1 / alpha)
    assert bend.peak_time_minimum_jerk() == pytest.approx(expected)
    speed = np.abs(trial.velocity[:, 0])
    peak_time = (trial.t[np.argmax(speed)] - truth["movement_onset_s"]) / truth["duration_s"]
    assert peak_time == pytest.approx(expected, abs=0.01)  # two samples of a 1 s movement
    if skew > 0:
        assert peak_time < 0.45


def test_speed_dependent_grip_follows_its_law(minimum_jerk_solution, tmp_path):
    bend = Bend(grip_gain=20.0, grip_on="speed", grip_base_N=6.0)
    trial, _ = _one_trial(minimum_jerk_solution, tmp_path, bend)
    t = np.linspace(trial.onset, trial.offset, len(trial.normalized_time))
    speed = np.interp(t, trial.t, np.hypot(trial.velocity[:, 0], trial.velocity[:, 1]))
    fint = trial.normalized_forces["fint"]
    assert np.corrcoef(speed, fint)[0, 1] > 0.99
    # f0 + k |v| at the peak: k * 1.875 * 0.2 m / 1 s of minimum jerk = 7.5 N above f0
    assert trial.fint_peak == pytest.approx(6.0 + 20.0 * 1.875 * 0.2, rel=0.01)


def test_acceleration_dependent_grip_is_f0_at_peak_speed(minimum_jerk_solution, tmp_path):
    bend = Bend(grip_gain=5.0, grip_on="acceleration", grip_base_N=6.0)
    _, truth = _one_trial(minimum_jerk_solution, tmp_path, bend)
    raw = load_trials(tmp_path / "*.csv", strict=True)[0]  # the recorded (unfiltered) samples
    fint = raw.sensors["left"][:, 0] + raw.sensors["right"][:, 0]
    middle = np.argmin(np.abs(raw.t - truth["movement_onset_s"] - truth["duration_s"] / 2))
    # at s = 1/2 minimum jerk has its peak speed and zero acceleration: fint = f0 (+ k jerk dt)
    assert fint[middle] == pytest.approx(6.0, abs=0.1)
    # peak |a| of minimum jerk: 10 sqrt(3)/3 * 0.2 m / (1 s)^2
    assert fint.max() == pytest.approx(6.0 + 5.0 * 10 * math.sqrt(3) / 3 * 0.2, rel=0.01)


@pytest.mark.parametrize(
    "values, message",
    [
        ({"skew": 0.7}, "skew"),
        ({"radius_m": 0.0}, "radius"),
        ({"grip_gain": -1.0}, "grip gain"),
        ({"grip_on": "jerk"}, "grip_on"),
    ],
)
def test_bad_bends_are_refused(values, message):
    with pytest.raises(InputError, match=message):
        Bend(**values)


def test_a_radius_below_half_the_chord_is_refused(minimum_jerk_solution, tmp_path):
    with pytest.raises(InputError, match="half the chord"):
        simulate_trials(minimum_jerk_solution, tmp_path, trials=1, bend=Bend(radius_m=0.05))


def test_simulate_trials_command_bends_the_recordings(tmp_path):
    def run(*args):
        return subprocess.run(
            [sys.executable, "-m", "bimanual.cli", *map(str, args)], capture_output=True, text=True
        )

    for bad, message in (
        (["--grip-speed", "1", "--grip-acceleration", "1"], "not both"),
        (["--skew", "0.9"], "skew"),
        (["--radius", "0.05"], "half the chord"),
    ):
        result = run("simulate-trials", "2-3", *bad, "--out", tmp_path / "bad")
        assert (
            result.returncode == 2 and message in result.stderr and "Traceback" not in result.stderr
        )
    result = run(
        "simulate-trials", "2-3", "--nodes", "30", "--no-compile", "--trials", "2",
        "--radius", "-0.5", "--skew", "0.2", "--grip-speed", "10", "--grip-base", "8",
        "--kinematics", "pose", "--out", tmp_path / "S1",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    truth = json.loads((tmp_path / "S1" / "truth.json").read_text())
    assert truth["bend"]["radius_m"] == -0.5 and truth["bend"]["grip_on"] == "speed"
    res = analyze(load_trials(tmp_path / "S1" / "*.csv"), motion="2-3")
    for trial in res.trials:  # the noise model's amplitude and endpoint draws move the ends
        assert trial.radius_of_curvature == pytest.approx(-0.5, rel=0.1)
        assert trial.fint_peak > 8 + 10 * 0.3  # peak speed of a 0.2 m, ~1 s movement > 0.3 m/s
