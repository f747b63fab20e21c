"""Movement replays (`bimanual.replays`, ``bimanual animate``, ``solve``'s ``motion.html``).

Oracles: the frames' arm points, palms and handle are Pinocchio's forward kinematics of the
solution's joint angles, computed here with Pinocchio's own algorithms, and the palms sit where
the handle's geometry puts them (``P -+ (w/2) e_x(phi)``); the page references no resource by
``src``/``href`` (parsed as HTML, not searched as text); a headless Chromium draws it (a
screenshot with many colours, not a blank page). The command line runs as a user runs it.
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from cli_helpers import run_subprocess as run
from scipy.spatial import ConvexHull

import bimanual as bm
from bimanual.replays import frame_nodes, replay_figure, replay_html

SIDES = ("left", "right")
CHROMIUM = shutil.which("chromium")


@pytest.fixture(scope="module")
def result_dir(tmp_path_factory) -> Path:
    """``bimanual solve 1-3 --nodes 20 --no-compile`` as a user runs it (writes motion.html)."""
    out = tmp_path_factory.mktemp("replays") / "r13"
    done = run("solve", "1-3", "--nodes", "20", "--no-compile", "--out", out)
    assert done.returncode == 0, done.stderr
    return out


@pytest.fixture(scope="module")
def planar(result_dir):
    return bm.load_solution(result_dir)


def test_frame_nodes_spread_over_the_movement():
    assert list(frame_nodes(20)) == list(range(21))  # fewer nodes than 60: every one
    many = frame_nodes(100)
    assert len(many) == 60 and many[0] == 0 and many[-1] == 100
    assert np.all(np.diff(many) >= 1) and np.all(np.diff(many) <= 2)  # 100 / 59 apart


def _trace(frame_data, name):
    return next(t for t in frame_data if t.get("name") == name)


def test_planar_frames_are_pinocchio_forward_kinematics(planar):
    figure = replay_figure(planar)
    nodes = frame_nodes(planar.nodes)
    assert len(figure["frames"]) == len(nodes) == planar.nodes + 1
    width = planar.system.handle.width
    for frame, k in zip(figure["frames"], nodes):
        palms = {}
        for side in SIDES:
            arm = planar.system.arms[side]
            data = arm.model.createData()
            pin.framesForwardKinematics(arm.model, data, planar.q[side][k])
            expected = [data.oMi[j].translation[:2] for j in range(1, arm.model.njoints)]
            expected.append(data.oMf[arm.model.getFrameId(arm.palm_frame)].translation[:2])
            trace = _trace(frame["data"], f"{side} arm")
            np.testing.assert_allclose(
                np.column_stack([trace["x"], trace["y"]]), expected, atol=1e-12
            )
            palms[side] = np.array(expected[-1])
        # the closure: each palm at P -+ (w/2) e_x(phi), to the IK's precision
        x, y, phi = planar.p[k]
        e_x = np.array([math.cos(phi), math.sin(phi)])
        np.testing.assert_allclose(palms["left"], [x, y] - width / 2 * e_x, atol=1e-7)
        np.testing.assert_allclose(palms["right"], [x, y] + width / 2 * e_x, atol=1e-7)
        handle = _trace(frame["data"], "handle")
        np.testing.assert_allclose(
            np.column_stack([handle["x"], handle["y"]]), [palms[s] for s in SIDES]
        )
        path = _trace(frame["data"], "handle path so far")
        assert len(path["x"]) == k + 1 and path["x"][-1] == pytest.approx(x)


def test_planar_force_arrows_push_along_the_palm_normal(planar):
    """At the start (at rest, ``ft = 0``, ``fn = fint / 2 = 5 N``) each arrow ends on its palm
    and points along the palm's inward normal: +x for the left palm, -x for the right."""
    figure = replay_figure(planar)
    frame = figure["frames"][0]
    assert planar.forces.fn_left[0] == pytest.approx(5.0, abs=1e-6)
    for side, sign in (("left", 1.0), ("right", -1.0)):
        shaft = next(t for t in frame["data"] if t.get("name", "").startswith(f"{side} palm force"))
        direction = np.array([shaft["x"][1] - shaft["x"][0], shaft["y"][1] - shaft["y"][0]])
        assert direction[0] * sign > 0 and abs(direction[1]) < 1e-6 * abs(direction[0])


class _References(HTMLParser):
    """Every ``src``/``href`` attribute of the page's tags (script text is not parsed)."""

    def __init__(self):
        super().__init__()
        self.references: list[tuple[str, str]] = []
        self.tags: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        self.references += [(tag, v or "") for k, v in attrs if k in ("src", "href")]


@pytest.mark.parametrize("full_html", [True, False])
def test_page_reads_nothing_from_another_host(planar, full_html):
    text = replay_html(planar, full_html=full_html)
    parser = _References()
    parser.feed(text)
    remote = [(t, r) for t, r in parser.references if r.startswith(("http:", "https:", "//"))]
    assert remote == []
    assert "link" not in parser.tags  # no style sheet or font
    assert "Plotly.newPlot" in text and "<script" in text
    assert "cdn.plot.ly" not in text.split("Plotly.newPlot")[-1]  # the call loads nothing


def test_solve_writes_motion_html_beside_its_figures(result_dir, tmp_path):
    assert (result_dir / "motion.html").stat().st_size > 1_000_000  # plotly.js inlined
    assert (result_dir / "path.png").exists()
    bare = tmp_path / "bare"
    done = run("solve", "1-3", "--nodes", "20", "--no-compile", "--no-figures", "--out", bare)
    assert done.returncode == 0, done.stderr
    assert not (bare / "motion.html").exists()


def test_animate_writes_a_page_with_a_trial(result_dir, trials_source, tmp_path):
    out = tmp_path / "replay.html"
    trial = trials_source / "trial_001.csv"
    done = run("animate", result_dir, "--trial", trial, "--out", out)
    assert done.returncode == 0, done.stderr
    assert out.stat().st_size > 1_000_000
    solution = bm.load_solution(result_dir)
    figure = replay_figure(solution, trial)
    recorded = next(t for t in figure["data"] if t.get("name") == "trial trial_001.csv")
    # the synthetic trial goes from target 1 (0, 0.35) to target 3 (0.10, 0.45)
    assert np.hypot(recorded["x"][0] - 0.0, recorded["y"][0] - 0.35) < 0.01
    assert np.hypot(recorded["x"][-1] - 0.10, recorded["y"][-1] - 0.45) < 0.01


def _failed_copy(result_dir: Path, tmp_path: Path) -> Path:
    copy = tmp_path / "failed"
    shutil.copytree(result_dir, copy)
    summary = json.loads((copy / "summary.json").read_text())
    summary["status"] = "failed"
    (copy / "summary.json").write_text(json.dumps(summary))
    return copy


def test_animate_bad_input_is_exit_2_in_one_line(result_dir, tmp_path):
    bad_trial = tmp_path / "bad.csv"
    bad_trial.write_text("t,x\n0,1\n")
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    cases = [
        ((tmp_path / "missing", "--out", tmp_path / "a.html"), "not a folder"),
        ((tmp_path, "--out", tmp_path / "a.html"), "not a result folder"),
        ((_failed_copy(result_dir, tmp_path), "--out", tmp_path / "a.html"), "did not succeed"),
        ((result_dir, "--trial", bad_trial, "--out", tmp_path / "a.html"), "bad.csv"),
        ((result_dir, "--trial", tmp_path / "none.csv", "--out", tmp_path / "a.html"), "--trial"),
        ((result_dir, "--out", tmp_path / "no" / "a.html"), "does not exist"),
        ((result_dir, "--out", tmp_path), "is a folder"),
    ]
    if not _is_root():
        cases.append(((result_dir, "--out", locked / "a.html"), "not writable"))
    try:
        for args, message in cases:
            done = run("animate", *args)
            assert done.returncode == 2, (args, done.stderr)
            lines = done.stderr.strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith("bimanual: error:"), done.stderr
            assert message in lines[0]
    finally:
        locked.chmod(0o700)
    assert not (tmp_path / "a.html").exists()  # nothing written


def _is_root() -> bool:
    import os

    return hasattr(os, "geteuid") and os.geteuid() == 0


def test_spatial_frames_place_the_hulls_by_forward_kinematics(human_solution):
    from bimanual.replays.meshes import system_hulls

    solution = human_solution
    figure = replay_figure(solution)
    hulls = system_hulls(solution.system)
    assert hulls["left"] and hulls["right"] and hulls["world"]
    nodes = frame_nodes(solution.nodes)
    for frame, k in zip(figure["frames"], nodes):
        for side in SIDES:
            arm = solution.system.arms[side]
            data = arm.model.createData()
            pin.framesForwardKinematics(arm.model, data, solution.q[side][k])
            palm = data.oMf[arm.palm_id].translation
            mesh = _trace(frame["data"], f"{side} arm")
            vertices = np.column_stack([mesh["x"], mesh["y"], mesh["z"]])
            first = hulls[side][0]
            m = data.oMi[arm.model.getJointId(first.joint)]
            expected = first.vertices @ m.rotation.T + m.translation
            np.testing.assert_allclose(vertices[: len(expected)], expected, atol=1e-5)  # float32
            # the palm contact centre lies on the hand's hull (within 1 cm of its surface)
            hand = next(link for link in hulls[side] if link.name.startswith(f"{side}_hand"))
            m = data.oMi[arm.model.getJointId(hand.joint)]
            faces = ConvexHull(hand.vertices @ m.rotation.T + m.translation).equations
            distance = np.max(faces[:, :3] @ palm + faces[:, 3])  # > 0 outside [m]
            assert abs(distance) < 0.01, distance
        # the handle box is centred on the handle: P = (x, y) in the plane z = 0
        box = _trace(frame["data"], "handle")
        centre = np.mean(np.column_stack([box["x"], box["y"], box["z"]]), axis=0)
        np.testing.assert_allclose(centre, [*solution.p[k, :2], 0.0], atol=1e-5)


def _screenshot(html: Path, png: Path, tmp_path: Path) -> None:
    command = [
        CHROMIUM,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--enable-unsafe-swiftshader",
        f"--user-data-dir={tmp_path / 'chromium'}",
        "--window-size=1000,800",
        "--virtual-time-budget=5000",
        f"--screenshot={png}",
        html.resolve().as_uri(),
    ]
    subprocess.run(command, capture_output=True, timeout=120, check=False)
    assert png.exists(), "chromium wrote no screenshot"


def _assert_drawn(png: Path) -> None:
    """Not blank: many distinct colours, and the plot area is not uniform."""
    from PIL import Image

    image = np.asarray(Image.open(png).convert("RGB"), dtype=float)
    colours = len(np.unique(image.reshape(-1, 3), axis=0))
    assert colours > 50, f"{colours} colours"
    plot_area = image[100:600, 100:600]
    assert plot_area.std() > 20
    assert np.mean(plot_area.sum(axis=2) < 600) > 0.02  # > 2 % not white or near white


@pytest.mark.skipif(CHROMIUM is None, reason="no chromium on PATH for the headless-browser test")
def test_a_headless_browser_draws_the_planar_replay(result_dir, tmp_path):
    png = tmp_path / "planar.png"
    _screenshot(result_dir / "motion.html", png, tmp_path)
    _assert_drawn(png)


@pytest.mark.skipif(CHROMIUM is None, reason="no chromium on PATH for the headless-browser test")
def test_a_headless_browser_draws_the_3d_replay(human_solution, tmp_path):
    page = human_solution.animate(tmp_path / "human.html")
    assert page == tmp_path / "human.html"
    png = tmp_path / "human.png"
    _screenshot(page, png, tmp_path)
    _assert_drawn(png)


def _plotlys_own(figure):
    """The oracle of `bimanual.replays.page.packed`: plotly's conversion of a deep copy."""
    import copy

    from _plotly_utils.utils import convert_to_base64

    figure = copy.deepcopy(figure)
    convert_to_base64(figure)
    return figure


def _as_page_writes_it(figure) -> str:
    from plotly.utils import PlotlyJSONEncoder

    return json.dumps(figure, cls=PlotlyJSONEncoder, sort_keys=True)


def test_packed_figures_are_plotlys_own_conversion(planar, trials_source, human_solution):
    import pandas as pd

    from bimanual.replays.page import packed

    odd = {
        "data": [
            {
                "x": np.arange(5),  # int64: narrowed to int8 by plotly
                "y": np.linspace(0.0, 1.0, 7),
                "z": np.ones((2, 3), dtype=np.float32),
                "flags": np.array([True, False]),
                "empty": np.array([]),
                "names": np.array(["a", "b"]),
                "big": np.array([2**40]),
                "unsigned": np.arange(3, dtype=np.uint64),
                "strided": np.arange(10.0)[::2],
                "range": np.array([0.0, 1.0]),  # never typed
                "nested": [np.arange(3.0), {"w": np.arange(2.0)}],  # the list's array stays
                "pair": (np.arange(2.0), {"v": np.arange(2.0)}),
                "scalars": {"f": np.float64(2.0), "i": np.int64(3), "s": "text", "n": None},
                "series": pd.Series([1.0, 2.0]),
            }
        ],
        "layout": {"title": {"text": "odd"}},
    }
    figures = [
        odd,
        replay_figure(planar),
        replay_figure(planar, trials_source / "trial_001.csv"),
        replay_figure(human_solution),
    ]
    for figure in figures:
        before = _as_page_writes_it(figure)
        assert _as_page_writes_it(packed(figure)) == _as_page_writes_it(_plotlys_own(figure))
        assert _as_page_writes_it(figure) == before  # the figure itself is left as it was
