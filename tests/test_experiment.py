"""The analysis pipeline against exact arcs, closed-form stencil errors and synthetic trials."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

import bimanual as bm
from bimanual.experiment import (
    Manipulandum,
    NoiseModel,
    analyze,
    five_point_derivative,
    load_trials,
    low_pass,
    simulate_trials,
)

RATE = 200.0
QUIET = NoiseModel(  # a synthetic trial that is the model's prediction, sampled
    duration_sd=0,
    amplitude_sd=0,
    endpoint_bias_m=(0, 0),
    endpoint_sd_m=0,
    encoder_resolution_rad=1e-12,
    force_noise_N=0,
    moment_noise_Nm=0,
)


def minimum_jerk(s):
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def arc_trial(radius: float, sweep: float, duration: float = 1.0, rest: float = 0.5):
    """Samples of an exact circular arc traversed with minimum-jerk timing and rest padding.

    The arc runs around ``centre`` from angle ``start``; ``sweep > 0`` turns counter-clockwise.
    Returns t, the poses and the clean speed along x.
    """
    t = np.arange(0.0, duration + 2 * rest, 1 / RATE)
    s = np.clip((t - rest) / duration, 0, 1)
    start = -math.pi / 2 if sweep > 0 else math.pi / 2
    centre = np.array([-0.1 - radius * math.cos(start), 0.45 - radius * math.sin(start)])
    angle = start + sweep * minimum_jerk(s)
    pose = np.column_stack(
        [centre[0] + radius * np.cos(angle), centre[1] + radius * np.sin(angle), np.zeros_like(t)]
    )
    return t, pose


def write_trial(path, t, pose, kinematics="pose"):
    if kinematics == "pose":
        table, header = np.column_stack([t, pose]), "t,x,y,phi"
    else:
        table, header = np.column_stack([t, Manipulandum().encoders(pose)]), "t,q1,q2,q3"
    np.savetxt(path, table, delimiter=",", header=header, comments="", fmt="%.12g")
    return path


@pytest.mark.parametrize("kinematics", ["pose", "encoders"])
@pytest.mark.parametrize("radius, sweep", [(0.5, 0.4), (0.5, -0.4), (0.8, 0.25), (0.3, -0.6)])
def test_exact_arcs_give_their_radius_and_sign(tmp_path, kinematics, radius, sweep):
    t, pose = arc_trial(radius, sweep)
    write_trial(tmp_path / "arc.csv", t, pose, kinematics)
    result = analyze(load_trials(tmp_path / "arc.csv", strict=True))
    measured = result.trials[0].radius_of_curvature
    assert measured == pytest.approx(math.copysign(radius, sweep), rel=0.01)


def test_onset_and_offset_within_one_sample_of_the_clean_five_percent_points(tmp_path):
    """The reference: the exact 5 % points of the arc's component speeds, found by brentq on the
    analytic velocity (not by the analysis' own crossing search)."""
    from scipy.optimize import brentq, minimize_scalar

    t, pose = arc_trial(0.5, 0.4, duration=0.9, rest=0.4)
    write_trial(tmp_path / "arc.csv", t, pose)
    trial = analyze(load_trials(tmp_path / "arc.csv")).trials[0]

    def speed(
        time, j
    ):  # |d/dt| of (cos, sin)(angle), angle = -pi/2 + 0.4 x(s), s = (t - 0.4) / 0.9
        s = (time - 0.4) / 0.9
        angle = -math.pi / 2 + 0.4 * minimum_jerk(s)
        rate = 0.4 * (30 * s**2 - 60 * s**3 + 30 * s**4) / 0.9
        return abs((-math.sin(angle), math.cos(angle))[j] * rate)

    for j, name in enumerate(("x", "y")):
        grid = np.linspace(0.4, 1.3, 901)
        guess = grid[np.argmax([speed(v, j) for v in grid])]
        peak = minimize_scalar(lambda v, j=j: -speed(v, j), bounds=(guess - 0.01, guess + 0.01)).x
        level = 0.05 * speed(peak, j)

        def above(v, j=j, level=level):
            return speed(v, j) - level

        onset = brentq(above, 0.4 + 1e-9, peak)
        offset = brentq(above, peak, 1.3 - 1e-9)
        assert abs(trial.onsets[name] - onset) <= 1 / RATE
        assert abs(trial.offsets[name] - offset) <= 1 / RATE


def test_five_point_stencil_is_fourth_order():
    errors = []
    for h in (0.02, 0.01):
        t = np.arange(0, 1 + h / 2, h)
        derivative = five_point_derivative(np.sin(3 * t), h)
        errors.append(np.abs(derivative - 3 * np.cos(3 * t)))
    interior = errors[0][2:-2].max() / errors[1][4:-4].max()
    ends = errors[0][[0, 1, -2, -1]].max() / errors[1][[0, 1, -2, -1]].max()
    assert 14 < interior < 18 and 13 < ends < 19


def test_filter_leaves_a_slow_clean_signal_unchanged():
    t = np.arange(0, 3, 1 / RATE)
    slow = 0.1 * np.sin(2 * math.pi * 0.5 * t) + 0.05 * t
    error = np.abs(low_pass(slow, RATE) - slow)
    interior = slice(int(0.25 * RATE), -int(0.25 * RATE))
    assert error[interior].max() < 1e-4 * 0.1  # 0.01 % of the amplitude, 0.25 s from the ends
    assert error.max() < 1e-2 * 0.1  # 1 % at the ends (filtfilt's edge transient)


def test_simulate_then_analyze_recovers_the_model_profile(system, tmp_path):
    solution = bm.solve(system, bm.Task.between_targets(1, 3))
    simulate_trials(solution, tmp_path / "clean", trials=1, noise=QUIET)
    simulate_trials(solution, tmp_path / "S1", trials=12, seed=3)
    clean = analyze(load_trials(tmp_path / "clean" / "*.csv"), motion="1-3")
    noisy = analyze(load_trials(tmp_path / "S1" / "*.csv"), motion="1-3")
    assert len(noisy.trials) == 12 and not noisy.rejected
    # the reference: the model's own velocities normalised over the model's own 5 % interval,
    # found here by linear interpolation between its nodes (not by the analysis code)
    significant = [j for j in range(2) if abs(solution.p[-1, j] - solution.p[0, j]) > 1e-3]
    crossings = []
    for j in significant:
        speed = np.abs(solution.pd[:, j])
        above = np.flatnonzero(speed >= 0.05 * speed.max())
        i, k = above[0], above[-1]
        level = 0.05 * speed.max()
        crossings.append(np.interp(level, speed[[i - 1, i]], solution.t[[i - 1, i]]))
        crossings.append(np.interp(-level, -speed[[k, k + 1]], solution.t[[k, k + 1]]))
    t0, tf = min(crossings), max(crossings)
    for j, (mean, _sd) in zip(significant, noisy.normalized_velocity.values()):
        amplitude = np.interp(tf, solution.t, solution.p[:, j]) - np.interp(
            t0, solution.t, solution.p[:, j]
        )
        model_peak = np.abs(solution.pd[:, j]).max() * (tf - t0) / abs(amplitude)
        assert np.abs(mean).max() == pytest.approx(model_peak, rel=0.03)
        assert np.abs(clean.trials[0].normalized_velocity["xy"[j]]).max() == pytest.approx(
            model_peak, rel=0.01
        )
    # the clean synthetic trial reproduces the model's path measures
    model = solution.summary()
    assert clean.trials[0].path_deviation_max == pytest.approx(
        model["path_deviation_max_m"], rel=0.05
    )
    assert np.sign(clean.trials[0].radius_of_curvature) == np.sign(model["radius_of_curvature_m"])
    assert clean.trials[0].fint_peak == pytest.approx(model["fint_N"]["max"], rel=0.01)


def test_force_distribution_on_a_trial_matches_the_one_on_its_model(system, tmp_path):
    """A clean synthetic trial, filtered and differentiated twice, against the model's exact
    kinematics at the same instants; the rest periods (static holds) must solve too."""
    solution = bm.solve(system, bm.Task.between_targets(1, 3))
    simulate_trials(solution, tmp_path, trials=1, noise=QUIET)
    onset = json.loads((tmp_path / "truth.json").read_text())["trials"][0]["movement_onset_s"]
    trial = analyze(load_trials(tmp_path / "*.csv"), motion="1-3").trials[0]
    local = bm.distribute(system, trial)
    assert np.all(local.status_per_instant == "solved")
    s = trial.t - onset
    moving = ((s >= 0) & (s <= solution.t[-1]))[:, None]
    s = np.clip(s, 0, solution.t[-1])
    at = lambda values: np.column_stack([np.interp(s, solution.t, v) for v in values.T])  # noqa: E731
    model = bm.distribute(
        system,
        bm.Trajectory(trial.t, at(solution.p), at(solution.pd) * moving, at(solution.pdd) * moving),
    )
    assert np.abs(local.tau - model.tau).max() <= 0.03 * np.abs(model.tau).max()
    assert np.abs(local.forces.fint - model.forces.fint).max() <= 0.1


def _bad_files(folder):
    t, pose = arc_trial(0.5, 0.4)
    good = write_trial(folder / "good.csv", t, pose)
    (folder / "no_y.csv").write_text(
        "t,x,phi\n" + "\n".join(f"{a},{b},0" for a, b in zip(t, pose[:, 0]))
    )
    back = t.copy()
    back[50] = back[48]
    write_trial(folder / "backwards.csv", back, pose)
    gap = pose.copy()
    gap[70, 1] = np.nan
    write_trial(folder / "gap.csv", t, gap)
    write_trial(folder / "short.csv", t[:12], pose[:12])
    write_trial(folder / "still.csv", t, np.tile(pose[0], (len(t), 1)))
    mixed = np.r_[t[:100], t[100] + np.arange(len(t) - 100) / 100.0]
    write_trial(folder / "mixed.csv", mixed, pose)
    return good


def test_bad_trials_are_listed_and_the_others_analysed(tmp_path):
    _bad_files(tmp_path)
    result = analyze(load_trials(tmp_path / "*.csv"))
    assert [r.file.split("/")[-1] for r in result.trials] == ["good.csv"]
    errors = {item["file"].split("/")[-1]: item["error"] for item in result.rejected}
    assert "missing kinematic columns" in errors["no_y.csv"]
    assert "column 't' is not increasing at row 52" in errors["backwards.csv"]
    assert "column 'y' has a gap (NaN) at row 72" in errors["gap.csv"]
    assert "too short for the filter" in errors["short.csv"]
    assert "no significant motion" in errors["still.csv"]
    assert "changes its sampling rate at row 103" in errors["mixed.csv"]


def test_analyze_and_simulate_commands(tmp_path):
    def run(*args):
        return subprocess.run(
            [sys.executable, "-m", "bimanual.cli", *args], capture_output=True, text=True
        )

    result = run(
        "simulate-trials",
        "4-1",
        "--trials",
        "4",
        "--seed",
        "2",
        "--kinematics",
        "pose",
        "--out",
        str(tmp_path / "S4"),
    )
    assert result.returncode == 0, result.stderr
    _bad_files(tmp_path / "S4")
    result = run(
        "analyze",
        str(tmp_path / "S4" / "*.csv"),
        "--motion",
        "4-1",
        "--out",
        str(tmp_path / "out"),
        "--json",
        str(tmp_path / "a.json"),
    )
    assert result.returncode == 0, result.stderr
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    # good.csv's poses go between other targets than 4 and 1: --motion 4-1 does not hide it
    assert summary["trials"] == 4 and len(summary["rejected"]) == 7
    reasons = {item["file"].split("/")[-1]: item["reason"] for item in summary["rejected"]}
    assert reasons["good.csv"] == "motion mismatch"
    assert summary["radius_of_curvature_m"]["mean"] is not None and "sd" in summary["duration_s"]
    header = (tmp_path / "out" / "trials.csv").read_text().splitlines()[0].split(",")
    for column in (
        "file",
        "onset_s",
        "offset_s",
        "duration_s",
        "significant",
        "radius_of_curvature_m",
        "path_deviation_max_m",
        "normalized_peak_velocity",
        "fint_peak_N",
    ):
        assert column in header
    assert "subject" in header and "motion" in header
    for figure in ("paths-4-1.png", "velocity-4-1.png", "forces-4-1.png"):
        assert (tmp_path / "out" / "figures" / figure).stat().st_size > 1000
    assert run("analyze", str(tmp_path / "none*.csv")).returncode == 2


def test_a_file_given_three_times_counts_once(tmp_path):
    t, pose = arc_trial(0.5, 0.4)
    path = write_trial(tmp_path / "arc.csv", t, pose)
    trials = load_trials(path, str(path), tmp_path / "*.csv")
    assert len(trials) == 1


def test_manipulandum_encoders_build_its_arm_once(monkeypatch):
    import bimanual.arm

    built = []
    original = bimanual.arm.Arm.__init__

    def counting(self, *args, **kwargs):
        built.append(args[0])
        original(self, *args, **kwargs)

    monkeypatch.setattr(bimanual.arm.Arm, "__init__", counting)
    manipulandum = Manipulandum()
    t, pose = arc_trial(0.5, 0.4)
    first = manipulandum.encoders(pose[:50])
    second = manipulandum.encoders(pose[:50])
    assert built == ["manipulandum"] and np.array_equal(first, second)
    assert np.allclose(manipulandum.pose(first), pose[:50], atol=1e-9)


def test_analyze_options_given_twice_is_an_error():
    from bimanual.errors import InputError
    from bimanual.experiment import AnalysisOptions

    with pytest.raises(InputError, match="not both"):
        analyze([], options=AnalysisOptions(), cutoff_hz=5.0)
    with pytest.raises(InputError, match="unknown analysis option"):
        analyze([], cutof_hz=5.0)
