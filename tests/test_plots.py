"""The solution figures show the quantities they name, on axes that do not mislead."""

from __future__ import annotations

import matplotlib
import numpy as np
import pytest

from bimanual import plots
from bimanual.ocp import solve
from bimanual.task import Task, target_pose

matplotlib.use("Agg")


@pytest.fixture(scope="module")
def frontal(system):
    """2→3 on a coarse grid: start and goal share y = 0.45 m, so the chord is the x axis."""
    return solve(system, Task.between_targets(2, 3), nodes=30, compile=False)


def _line(ax, label):
    (line,) = [line for line in ax.get_lines() if line.get_label() == label]
    return line


def test_target_one_is_near_the_body_and_four_far():
    # paper section 4: the interaction force rose "as the object was moved closer" (4→1)
    assert target_pose(1)[1] == pytest.approx(0.35) and target_pose(4)[1] == pytest.approx(0.55)
    assert target_pose(2)[0] < 0 < target_pose(3)[0]


def test_deviation_panel_is_the_offset_from_the_chord_in_mm(frontal):
    fig = plots.path_figure(frontal)
    deviation_axes = fig.axes[1]
    line = _line(deviation_axes, "model")
    x, y = frontal.p[:, 0], frontal.p[:, 1]
    # travel along +x from (-0.10, 0.45) to (0.10, 0.45): left of travel is +y
    assert np.allclose(line.get_xdata(), (x + 0.10) / 0.20, atol=1e-9)
    assert np.allclose(line.get_ydata(), 1000 * (y - 0.45), atol=1e-9)
    low, high = deviation_axes.get_ylim()
    assert low < 1000 * (y - 0.45).min() and high > 1000 * (y - 0.45).max()


SHIFTED = "tests/data/targets-shifted.toml"  # the shipped set, target 3 moved 2 cm right


def drawn_targets(ax) -> dict[str, tuple[float, float]]:
    """The targets a path axes names: ``{id: (x, y)}`` of its annotations."""
    return {text.get_text(): tuple(text.xy) for text in ax.texts}


def test_the_path_figure_draws_the_targets_the_motion_was_named_in(frontal):
    """A lab's own set (``--targets``): its targets on the path figure, not the shipped ones."""
    from bimanual.figure_data import figure_data
    from bimanual.targets import resolve_targets

    shipped = drawn_targets(plots.path_figure(frontal).axes[0])
    assert shipped["3"] == pytest.approx((0.10, 0.45))
    own = drawn_targets(plots.path_figure(figure_data(frontal, SHIFTED)).axes[0])
    expected = {key: tuple(pose[:2]) for key, pose in resolve_targets(SHIFTED).targets.items()}
    assert own.keys() == expected.keys() and own["3"] == pytest.approx((0.12, 0.45))
    assert all(own[key] == pytest.approx(expected[key]) for key in expected)
    (marker,) = [
        line
        for line in plots.path_figure(figure_data(frontal, SHIFTED)).axes[0].get_lines()
        if line.get_marker() == "s" and line.get_xdata()[0] == pytest.approx(0.12)
    ]
    assert marker.get_ydata()[0] == pytest.approx(0.45)


def test_palm_force_figure_draws_each_palms_slip_limit(frontal, system):
    ax = plots.palm_forces_figure(frontal).axes[0]
    f = frontal.forces
    weight_per_palm = 0.85 * 9.81 / 2  # default handle, equal weight share [N]
    assert np.allclose(f.fz_left, weight_per_palm)
    for side in ("left", "right"):
        expected = np.sqrt(getattr(f, f"ft_{side}") ** 2 + weight_per_palm**2) / system.mu
        assert np.allclose(_line(ax, f"slip limit {side}").get_ydata(), expected)
        assert np.all(getattr(f, f"fn_{side}") >= expected - 1e-6)  # no palm slips
    assert ax.get_ylim()[0] == 0.0


def test_interaction_force_axis_starts_at_zero(frontal):
    ax = plots.interaction_force_figure(frontal).axes[0]
    assert ax.get_ylim()[0] == 0.0
    assert ax.get_ylim()[1] > frontal.forces.fint.max()
    assert np.allclose(
        _line(ax, "fint").get_ydata(), frontal.forces.fn_left + frontal.forces.fn_right
    )


def test_figures_are_saved_as_savefig_tight_saves_them(frontal, tmp_path):
    """One draw instead of savefig's two, and the same PNG bytes (oracle: matplotlib's own
    ``bbox_inches="tight"``) for every figure of a solution."""
    import matplotlib.pyplot as plt

    for name, make in plots.SOLUTION_FIGURES.items():
        fig = make(frontal)
        plots.save_tight_png(fig, tmp_path / f"fast_{name}")
        fig.savefig(tmp_path / f"tight_{name}", dpi=plots.FIGURE_DPI, bbox_inches="tight")
        plt.close(fig)
        assert (tmp_path / f"fast_{name}").read_bytes() == (tmp_path / f"tight_{name}").read_bytes()


def test_draw_arms_draws_the_start_and_the_goal_and_refuses_another_node(frontal):
    """The arms are held at the two ends only: node 0 and -1 are drawn (the start pose's
    handle centre is the task's start), any other index is refused by name."""
    import matplotlib.pyplot as plt

    from bimanual.errors import InputError
    from bimanual.plots import draw_arms

    fig, ax = plt.subplots()
    try:
        draw_arms(ax, frontal, 0)
        handle = ax.lines[-1].get_xydata()
        assert np.allclose(handle.mean(axis=0), frontal.p[0, :2])
        with pytest.raises(InputError, match="index"):
            draw_arms(ax, frontal, 5)
    finally:
        plt.close(fig)


def test_the_3d_path_figure_draws_the_targets_it_is_given(human_solution):
    """The 3-D model's path figure (``bimanual solve --robot ... --targets FILE``) likewise."""
    from bimanual.spatial.plots import path_figure

    assert drawn_targets(path_figure(human_solution).axes[0])["3"] == pytest.approx((0.10, 0.45))
    own = drawn_targets(path_figure(human_solution, SHIFTED).axes[0])
    assert own["3"] == pytest.approx((0.12, 0.45)) and own["2"] == pytest.approx((-0.10, 0.45))
