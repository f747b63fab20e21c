"""The figures of ``bimanual solve`` drawn by a process of its own (`bimanual.figure_worker`).

Oracles: the PNG files drawn in the test's own process by `bimanual.plots.plot_solution` (the
same bytes), and the file system's own errors (a file where the folder goes).
"""

from __future__ import annotations

import pytest

from bimanual.figure_data import figure_data
from bimanual.figure_worker import FigureProcess, FigureProcessError
from bimanual.ocp import solve
from bimanual.plots import SOLUTION_FIGURES, plot_solution
from bimanual.task import Task


@pytest.fixture(scope="module")
def coarse(system):
    return solve(system, Task.between_targets(1, 3), nodes=20, compile=False)


def test_the_process_draws_the_files_that_this_process_draws(coarse, tmp_path):
    import matplotlib.pyplot as plt

    here, there = tmp_path / "here", tmp_path / "there"
    for fig in plot_solution(coarse, here).values():
        plt.close(fig)
    figures = FigureProcess.start()
    figures.draw(figure_data(coarse), there)
    figures.wait()
    assert figures.process.returncode == 0
    for name in SOLUTION_FIGURES:
        assert (there / name).read_bytes() == (here / name).read_bytes(), name


def test_a_file_in_the_folders_place_is_raised_as_an_os_error(coarse, tmp_path):
    blocker = tmp_path / "blocker"
    blocker.write_text("not a folder")
    figures = FigureProcess.start()
    figures.draw(figure_data(coarse), blocker / "figures")
    with pytest.raises(OSError) as raised:
        figures.wait()
    assert str(blocker) in str(raised.value.filename)
    assert blocker.read_text() == "not a folder"


def test_any_other_failure_carries_the_processs_traceback(tmp_path):
    figures = FigureProcess.start()
    figures.draw({"not": "figure data"}, tmp_path / "figures")
    with pytest.raises(FigureProcessError, match="drawing the figures failed") as raised:
        figures.wait()
    assert "\n" not in str(raised.value) and "Traceback" in raised.value.detail
    assert not (tmp_path / "figures").exists()


def test_stop_ends_a_waiting_process_and_an_unused_one_ends_by_itself():
    waiting = FigureProcess.start()
    waiting.stop()
    assert waiting.process.returncode is not None
    unused = FigureProcess.start()
    unused.process.stdin.close()  # the command ended without figures to draw
    assert unused.process.wait(timeout=120) == 0
    assert unused.process.stdout.read() == b""
    unused.process.stdout.close()
    unused.process.stderr.close()


def test_the_figures_of_the_data_need_no_scipy(coarse, tmp_path):
    """The radius of curvature in the path figure's title comes with the data (its fit runs in
    the solving process): drawing imports no SciPy."""
    import pickle
    import subprocess
    import sys

    message = tmp_path / "data.pickle"
    message.write_bytes(pickle.dumps(figure_data(coarse)))
    code = (
        "import pickle, sys; from bimanual.plots import plot_solution; "
        f"plot_solution(pickle.loads(open({str(message)!r}, 'rb').read()), {str(tmp_path)!r}); "
        "print('scipy' in sys.modules)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.stdout.strip() == "False", done.stderr
    assert figure_data(coarse).radius is None or abs(figure_data(coarse).radius) > 0.1
