"""Experiment analysis as in the paper (section 2), and synthetic trials to exercise it.

trials = bm.experiment.load_trials("data/S3/*.csv")
res = bm.experiment.analyze(trials, motion="1-3")
res.table, res.mean_path, res.sd_path, res.normalized_velocity; bm.plot(res)

session = bm.experiment.load_session("data/")     # data/S1/*.csv, data/S2/*.csv, ...
res = bm.experiment.analyze(session)               # grouped by subject and motion
res.table, res.by_motion, res.table1, res.save("results/session")

trials = bm.experiment.load_trials("data/S3/*.c3d", markers="data/S3/markers.toml")  # C3D
session = bm.experiment.load_session("lab/", targets="lab/targets.toml")  # a lab's targets
"""

from .analysis import AnalysisOptions, AnalysisResult, TrialResult, analyze_trial
from .c3d import MarkerMap, read_marker_map
from .session import MotionMatch, Session, detect_motion, load_session
from .session_analysis import SessionResult, analyze, analyze_session
from .signals import five_point_derivative, low_pass
from .synthetic import Bend, NoiseModel, bow_path, simulate_trials
from .trials import Manipulandum, Trial, TrialError, Trials, load_trials, palm_forces, read_trial

__all__ = [
    "AnalysisOptions",
    "AnalysisResult",
    "Bend",
    "Manipulandum",
    "MarkerMap",
    "MotionMatch",
    "NoiseModel",
    "Session",
    "SessionResult",
    "Trial",
    "TrialError",
    "TrialResult",
    "Trials",
    "analyze",
    "analyze_session",
    "analyze_trial",
    "bow_path",
    "detect_motion",
    "five_point_derivative",
    "load_session",
    "load_trials",
    "low_pass",
    "palm_forces",
    "read_marker_map",
    "read_trial",
    "simulate_trials",
]
