"""The examples in the user API's docstrings (docs/reference/api.md) run and print what they
say, in order, in one scratch folder: the trials that `simulate_trials`' example writes are
those the loaders' examples read. Examples marked ``+SKIP`` (sweeps and scorecards on a Dask
cluster, the identification's grid) are not run here."""

from __future__ import annotations

import doctest
import importlib

import pytest

EXAMPLES = (  # (module, function or class), in the order they build on each other
    ("bimanual.task", "Task"),
    ("bimanual.system", "BimanualSystem"),
    ("bimanual.api", "solve"),
    ("bimanual.api", "distribute"),
    ("bimanual.api", "compare"),
    ("bimanual.api", "load_solution"),
    ("bimanual.figures", "plot"),
    ("bimanual.figures", "save"),
    ("bimanual.replays", "replay_html"),
    ("bimanual.replays", "write_replay"),
    ("bimanual.exports", "export_motion"),
    ("bimanual.targets", "read_targets"),
    ("bimanual.api", "from_robot"),
    ("bimanual.api", "from_robots"),
    ("bimanual.experiment.synthetic", "simulate_trials"),
    ("bimanual.experiment.trials", "load_trials"),
    ("bimanual.experiment.session", "load_session"),
    ("bimanual.experiment.session_analysis", "analyze"),
    ("bimanual.fit", "predict_trial"),
    ("bimanual.identification", "identify"),
    ("bimanual.sweeps.figures", "plot_sweep"),
    ("bimanual.sweeps.run", "sweep"),
    ("bimanual.scorecards.run", "scorecard"),
    ("bimanual.scorecards.fit", "fit_scorecard"),
)


def _tests():
    finder = doctest.DocTestFinder(recurse=False)
    for module_name, name in EXAMPLES:
        function = getattr(importlib.import_module(module_name), name)
        (test,) = finder.find(function, f"{module_name}.{name}", globs={})
        yield test


def test_every_user_api_function_has_an_example():
    import bimanual

    functions = {
        name
        for name in bimanual.__all__
        if name[0].islower() and name not in ("experiment", "__version__")
    }
    documented = {name for _, name in EXAMPLES}
    assert functions <= documented, sorted(functions - documented)
    for test in _tests():
        assert test.examples, f"{test.name} has no example"


@pytest.mark.filterwarnings("ignore")
def test_user_api_examples_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    failures = []
    for test in _tests():
        result = runner.run(test, out=failures.append)
        assert result.failed == 0, "".join(failures)
