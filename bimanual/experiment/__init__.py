"""Experiment analysis as in the paper (section 2), and synthetic trials to exercise it.

trials = bm.experiment.load_trials("data/S3/*.csv")
res = bm.experiment.analyze(trials, motion="1-3")
res.table, res.mean_path, res.sd_path, res.normalized_velocity, res.plot()
"""

from .analysis import AnalysisOptions, AnalysisResult, TrialResult, analyze, analyze_trial
from .signals import five_point_derivative, low_pass
from .synthetic import NoiseModel, simulate_trials
from .trials import Manipulandum, Trial, TrialError, Trials, load_trials, palm_forces, read_trial

__all__ = [
    "AnalysisOptions",
    "AnalysisResult",
    "Manipulandum",
    "NoiseModel",
    "Trial",
    "TrialError",
    "TrialResult",
    "Trials",
    "analyze",
    "analyze_trial",
    "five_point_derivative",
    "load_trials",
    "low_pass",
    "palm_forces",
    "read_trial",
    "simulate_trials",
]
